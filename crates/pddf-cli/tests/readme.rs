//! The README is tested: every command in its indented code blocks runs, in order, in a
//! temporary folder, and must succeed. `cargo run --release --` and a bare `pddf` are the
//! binary under test; the demo runs with `--quick`. Left out, and only these: commands
//! that need radio hardware (`hackrf_transfer`, `hackrf_operacake`, `live` but for
//! `live --fake`), live runs
//! that wait for a radio or Ctrl-C (`--follow`, `serve`, a trailing `&`), and the set-up, test, install and
//! benchmark commands themselves (`cargo test`, `cargo install`, `cargo bench`, `bash
//! scripts/…`), which CI runs or which download peers.

use std::path::Path;

/// The README's commands, continuation lines joined, comments dropped.
fn commands(readme: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut in_fence = false;
    for line in readme.lines() {
        if line.trim_start().starts_with("```") {
            in_fence = !in_fence;
            continue;
        }
        if in_fence || !line.starts_with("    ") || line.trim_start().starts_with('#') {
            continue;
        }
        let l = line.trim();
        if let Some(head) = l.strip_suffix('\\') {
            cur.push_str(head.trim_end());
            cur.push(' ');
            continue;
        }
        cur.push_str(l);
        out.push(std::mem::take(&mut cur));
    }
    out
}

fn skipped(cmd: &str) -> bool {
    let hw = ["hackrf_transfer", "hackrf_operacake", "--features hackrf", " live "];
    let setup = ["cargo test", "cargo install", "cargo bench", "bash scripts/"];
    // `live --fake` needs no radio: it runs.
    let hardware = hw.iter().any(|s| cmd.contains(s)) && !cmd.contains("--fake");
    let live = cmd.contains("--follow") || cmd.contains(" serve ") || cmd.trim_end().ends_with('&');
    hardware || setup.iter().any(|s| cmd.contains(s)) || live
}

#[test]
fn every_readme_command_runs_as_written() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let cmds = commands(&readme);
    assert!(cmds.len() > 20, "{} commands found", cmds.len());
    let dir = tempfile::tempdir().unwrap();
    // The repository's data files, where the README names them.
    std::os::unix::fs::symlink(root.join("crates"), dir.path().join("crates")).unwrap();
    let bin = assert_cmd::cargo::cargo_bin("pddf");
    let mut ran = 0;
    for c in &cmds {
        if skipped(c) {
            continue;
        }
        let mut line = c.replacen("cargo run --release --", "pddf", 1);
        if line.starts_with("pddf demo") {
            line = line.replacen("pddf demo", "pddf demo --quick", 1);
        }
        let script = format!("pddf() {{ '{}' \"$@\"; }}\nset -e\n{line}\n", bin.display());
        let out = std::process::Command::new("bash").arg("-c").arg(&script).current_dir(dir.path()).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "README command failed: {c}\n{err}");
        assert!(!err.contains("panicked"), "{c}: {err}");
        ran += 1;
    }
    assert!(ran >= 20, "only {ran} commands ran");
    // Nothing loose in the working folder: outputs went to the folders the README names.
    for e in std::fs::read_dir(dir.path()).unwrap() {
        let n = e.unwrap().file_name().to_string_lossy().to_string();
        assert!(["crates", "pddf-out", "pddf-demo"].contains(&n.as_str()), "loose output: {n}");
    }
}

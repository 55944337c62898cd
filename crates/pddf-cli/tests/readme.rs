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

/// The README's Table I block: the rows after its header, each as (data set, grid,
/// filter, x, y, total, paper) with the numbers in metres.
fn readme_table_one(readme: &str) -> Vec<(String, String, String, [f64; 4])> {
    let header = "| data set | grid | filter | x error | y error | total | paper |";
    let start = readme.lines().position(|l| l == header).expect("README has Table I");
    readme
        .lines()
        .skip(start + 2)
        .take_while(|l| l.starts_with('|'))
        .map(|l| {
            let f: Vec<&str> = l.trim_matches('|').split('|').map(str::trim).collect();
            assert_eq!(f.len(), 7, "README Table I row '{l}'");
            let m = |s: &str| s.trim_end_matches(" m").parse::<f64>().unwrap_or_else(|_| panic!("'{s}' in '{l}'"));
            (f[0].to_string(), f[1].to_string(), f[2].to_string(), [m(f[3]), m(f[4]), m(f[5]), m(f[6])])
        })
        .collect()
}

/// README Table I is what `pddf demo` prints (`scripts/update-readme-tables.py` copies the
/// demo's `table-i.md`, rounded as its printed table): pddf's rows digit for digit; the
/// paper preset's within its own randomness. Its
/// multinomial resampling turns a last-bit difference (the portable kernels against
/// AVX-512's) into another draw: over ten filter seeds data set 1 gave 3.3–4.5 m and
/// data set 2 51.0–51.8 m, so its rows are held to max(1 m, 25 %). That pins them: a
/// change to the paper preset's results fails here, and is explained in the README when
/// the table is written again. The full demo (about a minute).
#[test]
fn readme_table_one_is_what_the_demo_prints() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let want = readme_table_one(&readme);
    let dir = tempfile::tempdir().unwrap();
    let out = std::process::Command::new(assert_cmd::cargo::cargo_bin("pddf"))
        .arg("demo")
        .arg("--out")
        .arg(dir.path())
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{said}");
    // The demo's own Table I (table-i.md), rounded as it prints the table.
    let got = readme_table_one(&std::fs::read_to_string(dir.path().join("table-i.md")).unwrap());
    assert_eq!(got.len(), want.len(), "demo rows {got:?}\nREADME rows {want:?}");
    // The table it printed says the same, number for number.
    let stdout = String::from_utf8_lossy(&out.stdout);
    let printed: Vec<Vec<&str>> = stdout
        .lines()
        .map(|l| l.split_whitespace().collect::<Vec<&str>>())
        .filter(|t| t.iter().any(|x| *x == "pddf" || *x == "paper-preset") && t.last() == Some(&"s"))
        .collect();
    assert_eq!(printed.len(), got.len(), "{stdout}");
    for (p, g) in printed.iter().zip(&got) {
        let at = p.iter().position(|x| *x == "pddf" || *x == "paper-preset").unwrap();
        let nums: Vec<f64> = [1, 3, 5, 7].iter().map(|k| p[at + k].parse().unwrap()).collect();
        assert_eq!(nums, g.3.to_vec(), "printed {p:?} against table-i.md {g:?}");
    }
    for (g, w) in got.iter().zip(&want) {
        assert_eq!((&g.0, &g.1, &g.2), (&w.0, &w.1, &w.2), "row order");
        let paper = w.2 == "paper-preset";
        // pddf's rows to the last digit; the paper preset's within its own randomness.
        let tol = |b: f64| if paper { (0.25 * b).max(1.0) } else { 1e-9 };
        let same = g.3.iter().zip(&w.3).all(|(a, b)| (a - b).abs() <= tol(*b));
        assert!(
            same,
            "README Table I row {} / {} / {} says {:?}, the demo gives {:?}: run \
             `python3 scripts/update-readme-tables.py` and explain the change in the README\n{said}",
            w.0, w.1, w.2, w.3, g.3
        );
    }
}

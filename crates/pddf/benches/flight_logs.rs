//! Reading a flight log: the real PX4 ULog (921 KB, 6.5 s, 1,298 attitude samples) read
//! as a track, in ms per read and MB/s, beside pyulog (PX4's own Python reader) reading
//! the same file in the same run when the test environment has it (target/test-venv, made
//! by scripts/install-test-tools.sh, or `$PDDF_PEER_PYTHON`).
//! Run with `cargo bench -p pddf --bench flight_logs`.

use std::path::{Path, PathBuf};
use std::time::Instant;

fn main() {
    let log = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/px4-ulog/sample_log_small.ulg");
    let mb = std::fs::metadata(&log).unwrap().len() as f64 / 1e6;
    let reps = 200;
    let _ = pddf::gps::load_track(&log).unwrap();
    let t0 = Instant::now();
    let mut n = 0;
    for _ in 0..reps {
        n += pddf::gps::load_track(&log).unwrap().attitudes.len();
    }
    let ours = t0.elapsed().as_secs_f64() / reps as f64;
    assert_eq!(n, 1298 * reps);
    println!("pddf:   {:.2} ms per read ({:.0} MB/s), {} attitude samples", ours * 1e3, mb / ours, n / reps);
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/test-venv/bin/python");
    let py = std::env::var_os("PDDF_PEER_PYTHON").map(PathBuf::from).unwrap_or(venv);
    let code = format!(
        "import time\nfrom pyulog import ULog\nULog({0:?})\nt=time.perf_counter()\nfor _ in range(20): ULog({0:?})\nprint((time.perf_counter()-t)/20)",
        log.to_str().unwrap()
    );
    match std::process::Command::new(&py).args(["-c", &code]).output() {
        Ok(o) if o.status.success() => {
            let theirs: f64 = String::from_utf8_lossy(&o.stdout).trim().parse().unwrap();
            println!(
                "pyulog: {:.2} ms per read ({:.0} MB/s); pddf is {:.1}× as fast",
                theirs * 1e3,
                mb / theirs,
                theirs / ours
            );
        }
        _ => println!("pyulog: not found at {} (run scripts/install-test-tools.sh)", py.display()),
    }
}

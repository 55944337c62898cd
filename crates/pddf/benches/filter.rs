//! Particle-filter throughput: particle updates per second on a simulated 300 s cart run
//! (99,000 bearings at 330 Hz) and a 15-minute UAS lawnmower with 100,000 particles, and
//! the real-time factor; then the bootstrap configuration (no tempering, no MH moves) on
//! the 300 s cart's windows beside the Python `particles` library on the same model and
//! data when `PDDF_PEER_PYTHON` names a Python that has it (`scripts/bench-peer.sh`).
//! Run with `cargo bench -p pddf --bench filter` (`-- peer` for the bootstrap part alone).

use pddf::gps::{PoseTrack, TrackOptions};
use pddf::localize::NoiseModel;
use pddf::localize::likelihood::VonMisesMixture;
use pddf::localize::locate::{LocateConfig, locate};
use pddf::localize::motion::RandomWalk;
use pddf::localize::{FilterConfig, Moves, ParticleFilter, Prior, WindowOptions, build_windows};
use pddf::sim::survey::{PathKind, SurveyScenario, simulate_survey};
use std::io::Write;
use std::time::Instant;

mod common;

fn main() {
    common::with_portable_rerun(run);
}

fn run() {
    // `cargo bench -p pddf --bench filter -- peer` runs only the bootstrap beside the peer.
    if std::env::args().skip(1).any(|a| a == "peer") {
        peer();
        return;
    }
    for (name, s) in [
        ("cart circle 300 s", SurveyScenario { duration_s: 300.0, ..Default::default() }),
        (
            "cart line 300 s, tag 100 m",
            SurveyScenario {
                duration_s: 300.0,
                path: PathKind::Line,
                path_size_m: 200.0,
                tag_east_m: 0.0,
                tag_north_m: 100.0,
                ..Default::default()
            },
        ),
        (
            "UAS lawnmower 15 min, 2 km square",
            SurveyScenario {
                duration_s: 900.0,
                path: PathKind::Lawnmower,
                path_size_m: 2000.0,
                speed_mps: 15.0,
                tag_east_m: 400.0,
                tag_north_m: -250.0,
                gps_noise_m: 2.0,
                ..Default::default()
            },
        ),
    ] {
        let sv = simulate_survey(&s);
        let poses = PoseTrack::new(&sv.track, &TrackOptions::default(), "bench").unwrap();
        // The UAS starts at a corner of its square: lay the starting grid on the area.
        let (lat, lon) = sv.frame.latlon(s.path_center_en.0, s.path_center_en.1);
        let cfg = LocateConfig {
            particles: 100_000,
            grid_center_en: Some(poses.frame.en(lat, lon)),
            grid_size_m: 2000.0,
            ..Default::default()
        };
        let t0 = Instant::now();
        let r = locate(&sv.bearings, &poses, &cfg, &mut |_, _, _| {}).unwrap();
        let dt = t0.elapsed().as_secs_f64();
        println!(
            "{name}: {} bearings, {} windows, {:.2} s, {:.1} M particle-updates/s, {:.0}× real time",
            sv.bearings.len(),
            r.windows.len(),
            dt,
            r.updates as f64 / dt / 1e6,
            s.duration_s / dt
        );
    }
    peer();
}

/// pddf's bootstrap filter and the Python `particles` one on the same windows.
fn peer() {
    let s = SurveyScenario { duration_s: 300.0, ..Default::default() };
    let sv = simulate_survey(&s);
    let poses = PoseTrack::new(&sv.track, &TrackOptions::default(), "bench").unwrap();
    let (windows, _) = build_windows(&sv.bearings, &poses, &WindowOptions::default());
    let noise = NoiseModel { floor_rad: 2f64.to_radians(), temper: 0.3, outlier: 0.02 };
    let (n, size, sd_b, q_m) = (100_000usize, 2000.0, 10f64.to_radians(), 0.1);
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/peer");
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("windows.csv");
    let mut f = std::io::BufWriter::new(std::fs::File::create(&csv).unwrap());
    writeln!(f, "t_s,east_m,north_m,z_rad,kappa,lambda,eps,e0,e1,n0,n1,sd_b,q_m").unwrap();
    let t0 = windows[0].t_us;
    for w in &windows {
        let kappa = VonMisesMixture::new(w.sigma_rad.hypot(noise.floor_rad), noise.outlier).kappa;
        writeln!(
            f,
            "{},{},{},{},{kappa},{},{},{},{},{},{},{sd_b},{q_m}",
            (w.t_us - t0) as f64 * 1e-6,
            w.east_m,
            w.north_m,
            w.z_rad,
            noise.temper,
            noise.outlier,
            -size / 2.0,
            size / 2.0,
            -size / 2.0,
            size / 2.0
        )
        .unwrap();
    }
    drop(f);
    let cfg = FilterConfig {
        particles: n,
        moves: Moves::None,
        prior: Prior::Grid { east_m: 0.0, north_m: 0.0, size_m: size },
        heading_offset_sd_rad: sd_b,
        ..FilterConfig::default()
    };
    // The same jitter per step as the peer's (q_m per window at the mean spacing).
    let dt = (windows.last().unwrap().t_us - t0) as f64 * 1e-6 / windows.len() as f64;
    let mut pf = ParticleFilter::new(cfg, noise, Box::new(RandomWalk { speed_mps: q_m / dt.sqrt() }));
    let t = Instant::now();
    let mut last = None;
    for w in &windows {
        last = Some(pf.step(w));
    }
    let ours = t.elapsed().as_secs_f64();
    let rate = (n * windows.len()) as f64 / ours / 1e6;
    let e = last.unwrap();
    println!(
        "bootstrap, pddf: {n} particles x {} windows in {ours:.2} s = {rate:.2} M particle-updates/s; \
         estimate ({:.2}, {:.2}) m",
        windows.len(),
        e.east_m,
        e.north_m
    );
    let Ok(py) = std::env::var("PDDF_PEER_PYTHON") else {
        println!("(set PDDF_PEER_PYTHON, or run scripts/bench-peer.sh, for the Python `particles` peer)");
        return;
    };
    // `cargo bench` runs in the crate's directory: a relative path is the workspace's.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let py = if std::path::Path::new(&py).is_relative() && root.join(&py).exists() {
        root.join(&py).display().to_string()
    } else {
        py
    };
    let script = root.join("scripts/peer_particles.py");
    let out = std::process::Command::new(&py).arg(&script).arg(&csv).arg(n.to_string()).output();
    match out {
        Ok(o) if o.status.success() => {
            let text = String::from_utf8_lossy(&o.stdout);
            print!("bootstrap, {text}");
            let theirs: Option<f64> =
                text.split("= ").nth(1).and_then(|r| r.split(' ').next()).and_then(|v| v.parse().ok());
            if let Some(theirs) = theirs {
                println!("ratio pddf / particles: {:.1}x per core", rate / theirs);
            }
        }
        Ok(o) => println!("the Python peer failed: {}", String::from_utf8_lossy(&o.stderr)),
        Err(e) => println!("cannot run {py}: {e}"),
    }
}

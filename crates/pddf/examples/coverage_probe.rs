//! Coverage of the batch fit's 95 % ellipse on the "cart" case with one error source at a
//! time switched off: which one the ellipse under-covers.
//! `cargo run --release -p pddf --example coverage_probe [runs]`.
use pddf::localize::locate::{LocateConfig, Method};
use pddf::sim::montecarlo::{run_case, standard_cases};
use pddf::sim::survey::SurveyScenario;

/// A named change to the case's survey.
type Variant = (&'static str, Box<dyn Fn(&mut SurveyScenario)>);

fn main() {
    let runs: u64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(100);
    let base = standard_cases().into_iter().find(|c| c.name == "cart").unwrap();
    let cfg = LocateConfig { method: Method::Batch, ..Default::default() };
    let variants: Vec<Variant> = vec![
        ("as is", Box::new(|_| {})),
        ("no GPS noise", Box::new(|s| s.gps_noise_m = 0.0)),
        ("no heading noise", Box::new(|s| s.heading_noise_deg = 0.0)),
        ("no ripple", Box::new(|s| s.ripple_deg = 0.0)),
        ("no flex", Box::new(|s| s.corr_deg = 0.0)),
        ("no bias", Box::new(|s| s.bias_deg = 0.0)),
        ("300 s", Box::new(|s| s.duration_s = 300.0)),
    ];
    for (name, f) in variants {
        let mut c = base.clone();
        f(&mut c.survey);
        let (_, s) = run_case(&c, 1000..1000 + runs, &cfg, &mut |_| {}).unwrap();
        println!(
            "{name:18} median {:.2} m  rms {:.2} m  crlb {:.2} m  ratio {:.2}  coverage {:.0} %",
            s.median_m,
            s.rms_m,
            s.crlb_m,
            s.ratio,
            100.0 * s.coverage
        );
    }
}

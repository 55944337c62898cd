//! Tower networks: Lenth's MLE and Andrews beside pddf's series fit on simulated
//! networks (seeds 1–20; `tests/towers.rs` checks other seeds).
//! `cargo run --release -p pddf --example tower_eval_probe`.

use pddf::sim::tower_eval::{TowerMethod, evaluate_towers};
use pddf::sim::towers::TowerScenario;

fn main() {
    let m = [TowerMethod::LenthMle, TowerMethod::LenthAndrews, TowerMethod::Series];
    println!("case                 method   fixes  none  median    p90  coverage  common median/p90");
    for (name, sc) in [
        ("3 towers", TowerScenario::default()),
        ("4 towers", TowerScenario { towers: 4, ..Default::default() }),
        ("3 towers, 10 % gross", TowerScenario { gross_rate: 0.1, ..Default::default() }),
        ("4 towers, 10 % gross", TowerScenario { towers: 4, gross_rate: 0.1, ..Default::default() }),
        ("5 towers, no bias", TowerScenario { towers: 5, bias_sd_deg: 0.0, ..Default::default() }),
        ("3 towers, half missing", TowerScenario { missing_rate: 0.5, ..Default::default() }),
    ] {
        for s in evaluate_towers(&sc, 1..21, &m).unwrap() {
            println!(
                "{name:22} {:7} {:5} {:5} {:6.1} m {:6.1} m {:7.1} %  {:6.1} / {:6.1} m",
                s.method.name(),
                s.fixes,
                s.no_fix,
                s.median_m,
                s.p90_m,
                100.0 * s.coverage,
                s.common_median_m,
                s.common_p90_m
            );
        }
    }
}

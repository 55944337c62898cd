//! The planner in a closed loop (issue 32): a simulated vehicle flies the planned legs,
//! bearings (1 Hz windows, 3° noise, a 3° array offset) are made along the path flown, and
//! the batch fit is redone each 15 s leg, until its 95 % ellipse and its error are both
//! under 20 m; against a straight line, a circle and a lawnmower flown the same way. The tag
//! lies in a different direction each seed, 500 m off.
//!
//! Not yet checked here (issue 32 stays open): the ellipse's coverage at the fix (about 56 %
//! for the planner's runs: stopping at the first small ellipse picks the optimistic fits),
//! 100 m and 1.5 km, pulsed tags, the noise presets, 50 seeds.

use pddf::plan::Criterion;
use pddf::plan::closed_loop::{Case, Pattern, Run, fly};

/// The evaluation's case ([`pddf::plan::closed_loop::case`]), at most 600 s.
fn case(range_m: f64, seed: u64) -> Case {
    Case { max_s: 600.0, ..pddf::plan::closed_loop::case(range_m, seed) }
}

fn quantile(v: &[f64], q: f64) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn summary(runs: &[Run], max_s: f64) -> (f64, f64, f64, f64) {
    let t: Vec<f64> = runs.iter().map(|r| r.time_s.unwrap_or(f64::INFINITY).min(10.0 * max_s)).collect();
    let p: Vec<f64> = runs.iter().map(|r| r.path_m).collect();
    (quantile(&t, 0.5), quantile(&t, 0.9), quantile(&p, 0.5), quantile(&p, 0.9))
}

#[test]
fn the_planner_finds_the_tag_sooner_than_fixed_patterns() {
    for range in [500.0] {
        let c = case(range, 0);
        let seeds = 0..16u64;
        let mut rows = Vec::new();
        for (name, p) in [
            ("planner", Pattern::Planner(Criterion::Fisher)),
            ("line", Pattern::Line),
            ("circle 150 m", Pattern::Circle(150.0)),
            ("lawnmower 100 m", Pattern::Lawnmower(100.0)),
        ] {
            let runs: Vec<Run> = seeds.clone().map(|s| fly(&case(range, s), p, s)).collect();
            let (t50, t90, p50, p90) = summary(&runs, c.max_s);
            let fixed = runs.iter().filter(|r| r.time_s.is_some()).count();
            let covered = runs.iter().filter(|r| r.covered).count();
            eprintln!(
                "{range} m, {name}: time p50 {t50:.0} s p90 {t90:.0} s, path p50 {p50:.0} m p90 {p90:.0} m, \
                 fixed {fixed}/{}, covered {covered}",
                runs.len()
            );
            rows.push((name, t50, runs));
        }
        let best_fixed = rows[1..].iter().map(|r| r.1).fold(f64::INFINITY, f64::min);
        let planner = rows[0].1;
        // The goal: half the best fixed pattern's median time.
        assert!(
            planner <= 0.5 * best_fixed,
            "{range} m: the planner's median {planner} s against the best pattern's {best_fixed} s"
        );
        let pred: Vec<(f64, f64)> = rows[0].2.iter().filter_map(|r| Some((r.predicted_s?, r.time_s?))).collect();
        eprintln!("predicted against taken (s): {pred:.0?}");
    }
}

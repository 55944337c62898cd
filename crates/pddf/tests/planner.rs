//! The planner in a closed loop (issue 32): a simulated vehicle flies the planned legs,
//! the survey simulator makes 330 bearings a second along the path flown, the live
//! localizer takes them as they come, and the planner plans again from its cloud every
//! 15 s leg; against the greedy baseline (homing on the estimate), a straight line, a
//! circle about the first estimate and a lawnmower, flown the same way. The tag lies in a
//! different direction each seed, 500 m off.
//!
//! The planner scores legs by the expected time to a fix (`Criterion::TimeToFix`).
//! Checked: the planner's median time to a fix (error and 95 % ellipse both under 20 m)
//! is at most half the line's, and no longer than the lawnmower's or the circle's (at
//! 1.5 km: 15 % shorter than the circle's and the greedy baseline's); its ellipse holds the truth at the fix in at least 90 % of runs; its
//! first prediction of the time to a fix is within a factor of 1.5 of the time taken (in
//! median). Of the goal, half the *best* fixed pattern's time, see the closed
//! note: at this bearing rate the circle about the first estimate is within 15 % of the
//! planner, both bounded by the time to fly to the tag.

use pddf::plan::Criterion;
use pddf::plan::closed_loop::{Case, NoisePreset, Pattern, Summary, case, fly, fly_seeds, summarize};

fn row(range: f64, p: Pattern, noise: NoisePreset, pulsed: bool, seeds: std::ops::Range<u64>) -> Summary {
    let s = summarize(&fly_seeds(seeds, |s| fly(&Case { max_s: 600.0, ..case(range, noise, pulsed, s) }, p, s)));
    eprintln!("{p:?} ({noise:?}, pulsed {pulsed}): {s:?}");
    s
}

#[test]
fn the_planner_finds_the_tag_sooner_than_fixed_patterns() {
    let seeds = 0..12u64;
    let (n, c) = (NoisePreset::Clean, false);
    let planner = row(500.0, Pattern::Planner(Criterion::TimeToFix), n, c, seeds.clone());
    let circle = row(500.0, Pattern::Circle(150.0), n, c, seeds.clone());
    let line = row(500.0, Pattern::Line, n, c, seeds.clone());
    let lawn = row(500.0, Pattern::Lawnmower, n, c, seeds.clone());
    let t = planner.time_p50_s;
    assert!(t.is_finite() && planner.fixed >= 11, "{planner:?}");
    for (name, other, factor) in [("line", line, 0.5), ("lawnmower", lawn, 1.0), ("circle", circle, 1.0)] {
        assert!(t <= factor * other.time_p50_s, "the planner's median {t} s against the {name}'s {other:?}");
    }
    assert!(planner.covered as f64 >= 0.9 * planner.runs as f64, "coverage: {planner:?}");
    let r = planner.predicted_over_taken.unwrap();
    assert!((1.0 / 1.5..=1.5).contains(&r), "predicted over taken: {r}");
}

/// A tag 1.5 km off: the first estimate is poor, and the planner beats both the greedy
/// baseline and the circle about the first estimate by at least 15 % in median.
#[test]
fn a_far_tag_is_found_sooner_than_by_homing_or_circling() {
    let (n, c) = (NoisePreset::Clean, false);
    let planner = row(1500.0, Pattern::Planner(Criterion::TimeToFix), n, c, 0..8);
    let homing = row(1500.0, Pattern::Homing, n, c, 0..8);
    let circle = row(1500.0, Pattern::Circle(150.0), n, c, 0..8);
    let best = homing.time_p50_s.min(circle.time_p50_s);
    assert!(planner.time_p50_s <= 0.85 * best, "{planner:?} against homing {homing:?} and circle {circle:?}");
    assert!(planner.covered >= 7, "{planner:?}");
}

/// A pulsed tag: fewer bearings (20 ms of each 1.1 s), the same chain. The planner still
/// fixes nearly every run, within the ellipse.
#[test]
fn a_pulsed_tag_is_found_too() {
    let planner = row(500.0, Pattern::Planner(Criterion::TimeToFix), NoisePreset::Clean, true, 100..108);
    assert!(planner.fixed >= 7 && planner.time_p50_s < 300.0, "{planner:?}");
    assert!(planner.covered >= 7, "{planner:?}");
}

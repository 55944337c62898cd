//! Several platforms in one estimate (issue 13): two vehicles whose paths alone fix the
//! tag poorly, each with its own mounting bias and noise, and a cart beside a tower
//! network, on seeds apart from the ones `pddf evaluate --platforms` and the probe
//! example print (1–20).

use pddf::localize::locate::LocateConfig;
use pddf::sim::platform_eval::{PlatformRun, run_platform_case, standard_platform_cases};

fn runs(case: usize, seeds: std::ops::Range<u64>) -> Vec<PlatformRun> {
    let c = &standard_platform_cases()[case];
    let cfg = LocateConfig { particles: 10_000, ..Default::default() };
    seeds
        .map(|s| {
            let r = run_platform_case(c, s, &cfg).unwrap();
            eprintln!(
                "{} seed {s}: {:.1} m (ellipse {:.1} m, inside {}), alone {:?}",
                c.name, r.error_m, r.major_m, r.inside, r.alone_m
            );
            r
        })
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Together the vehicles beat each alone (the median over seeds), and the joint ellipse,
/// which carries what the vehicles' relative heading offset is not known to, holds the
/// tag about as often as it says.
#[test]
fn two_vehicles_together_beat_each_alone_with_honest_ellipses() {
    let r = runs(0, 100..112);
    let joint = median(r.iter().map(|r| r.error_m).collect());
    for k in 0..2 {
        let alone = median(r.iter().map(|r| r.alone_m[k]).collect());
        assert!(joint < 0.8 * alone, "together {joint:.1} m, vehicle {} alone {alone:.1} m", k + 1);
    }
    let inside = r.iter().filter(|r| r.inside).count();
    assert!(inside >= 10, "{inside} of {} inside", r.len());
    // Not merely wide: the error is a good part of the ellipse's size.
    let ratio = median(r.iter().map(|r| r.error_m / r.major_m).collect());
    assert!(ratio > 0.1, "median error / semi-major {ratio:.2}");
}

/// A cart and three towers together beat the towers alone, and are no worse than the cart
/// alone.
#[test]
fn a_cart_beside_towers_beats_the_towers_alone() {
    let r = runs(1, 200..210);
    let joint = median(r.iter().map(|r| r.error_m).collect());
    let cart = median(r.iter().map(|r| r.alone_m[0]).collect());
    let towers = median(r.iter().map(|r| r.alone_m[1]).collect());
    assert!(joint < 0.8 * towers, "together {joint:.1} m, towers alone {towers:.1} m");
    assert!(joint < 1.1 * cart, "together {joint:.1} m, cart alone {cart:.1} m");
    let inside = r.iter().filter(|r| r.inside).count();
    assert!(inside >= 8, "{inside} of {} inside", r.len());
}

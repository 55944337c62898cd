//! Tower networks (issue 13): pddf's series fit against Lenth's MLE and Andrews on
//! simulated networks the estimators never saw (seeds apart from the library's own
//! tests), as `cargo run --release -p pddf --example tower_eval_probe` prints them over
//! other seeds.

use pddf::sim::tower_eval::{TowerMethod, TowerSummary, evaluate_towers};
use pddf::sim::towers::TowerScenario;

const METHODS: [TowerMethod; 3] = [TowerMethod::LenthMle, TowerMethod::LenthAndrews, TowerMethod::Series];

fn run(sc: TowerScenario) -> [TowerSummary; 3] {
    let s = evaluate_towers(&sc, 300..315, &METHODS).unwrap();
    for x in &s {
        eprintln!(
            "{} towers, gross {:.0} %: {:8} {} fixes, {} without, median {:.1} m, p90 {:.1} m, coverage {:.3}; \
             on the fixes all locate: median {:.1} m, p90 {:.1} m",
            sc.towers,
            100.0 * sc.gross_rate,
            x.method.name(),
            x.fixes,
            x.no_fix,
            x.median_m,
            x.p90_m,
            x.coverage,
            x.common_median_m,
            x.common_p90_m
        );
    }
    [s[0], s[1], s[2]]
}

/// Four towers with compass biases: pddf's 95 % ellipses hold the animal about 95 % of
/// the time (Lenth's, from each fix's own κ, little more than half), and its fixes are as
/// close (within 5 %); with 10 % gross errors it is at least as accurate as Andrews.
#[test]
fn four_towers_honest_ellipses_and_no_less_accurate() {
    let [mle, _, ours] = run(TowerScenario { towers: 4, ..Default::default() });
    assert!((0.88..=0.98).contains(&ours.coverage), "{ours:?}");
    assert!(mle.coverage < 0.7, "{mle:?}");
    assert!(ours.common_median_m <= mle.common_median_m * 1.05, "{ours:?} {mle:?}");
    assert!(ours.common_p90_m <= mle.common_p90_m * 1.05, "{ours:?} {mle:?}");
    let [_, andrews, ours] = run(TowerScenario { towers: 4, gross_rate: 0.1, ..Default::default() });
    // Compared on the fixes both locate (pddf locates more: a gross bearing pointing
    // away does not discard a fix whose other bearings agree).
    assert!(ours.common_median_m <= andrews.common_median_m, "{ours:?} {andrews:?}");
    assert!(ours.fixes > andrews.fixes && ours.coverage > andrews.coverage + 0.2, "{ours:?} {andrews:?}");
    // A fix whose bearings disagree beyond the network's noise is widened
    // (`series::poor_fit_inflation`): the ellipses hold the animal as often as they say,
    // gross errors and all.
    assert!((0.9..=0.98).contains(&ours.coverage), "{ours:?}");
}

/// Three towers with 10 % gross errors: a wrong bearing cannot be told from the two good
/// ones, and the fix's poor fit widens its ellipse instead (83.5 % held without that).
#[test]
fn three_towers_with_gross_errors_keep_honest_ellipses() {
    let [_, andrews, ours] = run(TowerScenario { towers: 3, gross_rate: 0.1, ..Default::default() });
    assert!((0.88..=0.98).contains(&ours.coverage), "{ours:?}");
    assert!(ours.common_median_m <= andrews.common_median_m * 1.05, "{ours:?} {andrews:?}");
}

/// Five towers without biases: the ellipses still hold (no bias to learn, the noise
/// learned across the series); three towers: ellipses far more honest than Lenth's,
/// accuracy as good; groups with a single tower are reported, not invented.
#[test]
fn five_and_three_towers() {
    let [_, _, ours] = run(TowerScenario { towers: 5, bias_sd_deg: 0.0, ..Default::default() });
    assert!((0.88..=0.98).contains(&ours.coverage), "{ours:?}");
    let [mle, _, ours] = run(TowerScenario { towers: 3, ..Default::default() });
    assert!(ours.coverage > mle.coverage + 0.25, "{ours:?} {mle:?}");
    assert!(ours.common_median_m <= mle.common_median_m * 1.05, "{ours:?} {mle:?}");
    assert_eq!(ours.fixes + ours.no_fix, 15 * 100);
    let sparse = run(TowerScenario { towers: 3, missing_rate: 0.5, ..Default::default() });
    assert!(sparse.iter().all(|s| s.no_fix > 200), "{sparse:?}");
}

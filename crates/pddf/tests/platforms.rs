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
/// tag about as often as it says. Twenty seeds: over twelve, the median of a vehicle
/// alone moved by a tenth with the filter's Monte-Carlo noise, as much as the margin.
#[test]
fn two_vehicles_together_beat_each_alone_with_honest_ellipses() {
    let r = runs(0, 100..120);
    let joint = median(r.iter().map(|r| r.error_m).collect());
    for k in 0..2 {
        let alone = median(r.iter().map(|r| r.alone_m[k]).collect());
        assert!(joint < 0.8 * alone, "together {joint:.1} m, vehicle {} alone {alone:.1} m", k + 1);
    }
    let inside = r.iter().filter(|r| r.inside).count();
    assert!(inside >= 17, "{inside} of {} inside", r.len());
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

/// A tower network following a walking animal (100 fixes, 15 min apart, 60 m steps):
/// the filter over every bearing, told the walk (2 m/√s), gives its path as well as
/// pddf's series fit locates the fixes one by one, and a position at every fix.
#[test]
fn towers_through_the_filter_follow_a_walking_animal() {
    use pddf::localize::locate::Motion;
    use pddf::localize::series::{SeriesConfig, series_fit};
    use pddf::localize::several::{PreparedSeveral, locate_several};
    use pddf::sim::towers::{TowerScenario, simulate_towers};
    let (mut ours, mut series) = (Vec::new(), Vec::new());
    for seed in 400..403 {
        let tv = simulate_towers(&TowerScenario { seed, ..Default::default() });
        let cfg = LocateConfig {
            particles: 20_000,
            seed,
            motion: Motion::RandomWalk(2.0),
            grid_center_en: Some((0.0, 0.0)),
            grid_size_m: 3000.0,
            ..Default::default()
        };
        let p = PreparedSeveral {
            platforms: Vec::new(),
            stations: tv.stations.clone(),
            station_bearings: tv.bearings.clone(),
            frame: tv.frame,
            config: cfg,
            fix_window: pddf::localize::stations::FixWindow::Auto,
        };
        let r = locate_several(&p, &mut |_, _, _| {}, &|| false).unwrap();
        // The filter's last estimate before the next fix starts, against this fix's truth
        // (a fix whose bearings are all missing keeps the one before).
        for (k, t) in tv.truth.iter().enumerate() {
            let end = tv.truth.get(k + 1).map_or(i64::MAX, |n| n.timestamp_us);
            let e = r.result.estimates.iter().rfind(|e| e.t_us < end);
            let e = e.unwrap_or_else(|| panic!("seed {seed}: no estimate by fix {}", t.fix));
            ours.push((e.east_m - t.east_m).hypot(e.north_m - t.north_m));
        }
        // The series' fixes are in the frame of the first station.
        let (sframe, fit) =
            series_fit(&tv.stations, &tv.bearings, pddf::localize::stations::FixWindow::Auto, &SeriesConfig::default())
                .unwrap();
        for row in &fit.rows {
            let t = &tv.truth[row.fix.parse::<usize>().unwrap() - 1];
            if let Ok(f) = &row.result {
                let (lat, lon) = sframe.latlon(f.x, f.y);
                let (x, y) = tv.frame.en(lat, lon);
                series.push((x - t.east_m).hypot(y - t.north_m));
            }
        }
    }
    let (a, b) = (median(ours.clone()), median(series.clone()));
    eprintln!(
        "walking animal: filter median {a:.1} m over {} fixes, series fit {b:.1} m over {}",
        ours.len(),
        series.len()
    );
    assert!(a < 1.1 * b, "filter {a:.1} m, series fit {b:.1} m");
}

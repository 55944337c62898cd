//! Monte-Carlo checks of the localizer against simulator truth and the Cramér–Rao bound.

use pddf::localize::locate::{LocateConfig, Method};
use pddf::sim::montecarlo::{Case, run_case, standard_cases};

fn case(name: &str) -> Case {
    standard_cases().into_iter().find(|c| c.name == name).unwrap()
}

#[test]
fn batch_is_near_the_bound_and_its_ellipse_is_honest() {
    let cfg = LocateConfig { method: Method::Batch, ..LocateConfig::default() };
    // 50 seeds: the coverage's standard error is about 4 %, so 0.82 is the 90 % target
    // less two standard errors (100 seeds measured 88–94 %, `pddf evaluate --runs 100`).
    let mut rms = std::collections::HashMap::new();
    for name in ["circle", "cart", "line", "figure8", "pulsed", "moving"] {
        let (_, s) = run_case(&case(name), 1000..1050, &cfg, &mut |_| {}).unwrap();
        assert!(s.ratio < 1.3, "{name}: RMS/CRLB {:.2}", s.ratio);
        assert!(s.coverage >= 0.82, "{name}: coverage {:.2}", s.coverage);
        rms.insert(name, (s.rms_m, s.crlb_m));
    }
    // A pulsed tag (bearings only in 20 ms pulses every 1.1 s) on the same path as the
    // continuous circle: within 1.2× its error, the two fitted with the same model (the
    // heading offset estimated in both). Left to choose, each may make its own choice
    // (with the Bayes factor alone, both left it out, and what remained was the bounds'
    // own ratio: 0.84 m against 0.67 m, the bounds 1.68 m and 1.41 m).
    let always = LocateConfig { heading_offset_always: true, ..cfg.clone() };
    let (_, p) = run_case(&case("pulsed"), 1000..1050, &always, &mut |_| {}).unwrap();
    let (_, c) = run_case(&case("circle"), 1000..1050, &always, &mut |_| {}).unwrap();
    assert!(p.rms_m <= 1.2 * c.rms_m, "pulsed {:.2} m vs continuous {:.2} m", p.rms_m, c.rms_m);
    // Left to choose: within 1.2× of the continuous error times the bounds' ratio.
    let ((rp, bp), (rc, bc)) = (rms["pulsed"], rms["circle"]);
    assert!(rp <= 1.2 * (bp / bc) * rc, "pulsed {rp:.2} m (bound {bp:.2} m), circle {rc:.2} m (bound {bc:.2} m)");
}

#[test]
fn filter_matches_the_batch_reference() {
    let batch = LocateConfig { method: Method::Batch, ..LocateConfig::default() };
    let filter = LocateConfig { particles: 20_000, ..LocateConfig::default() };
    for name in ["circle", "cart"] {
        let c = case(name);
        let (_, b) = run_case(&c, 1000..1010, &batch, &mut |_| {}).unwrap();
        let (_, f) = run_case(&c, 1000..1010, &filter, &mut |_| {}).unwrap();
        assert!(f.rms_m < 1.2 * b.rms_m, "{name}: filter RMS {:.2} m, batch {:.2} m", f.rms_m, b.rms_m);
        assert!(f.coverage >= b.coverage - 0.2, "{name}: coverage {:.2}, batch {:.2}", f.coverage, b.coverage);
    }
}

/// A tag on a random walk (0.1 m/√s), the filter told so: it follows the tag's last
/// position as well as the batch fit with its walk's spread does. A plain bootstrap
/// filter, whose 0.09 m steps cannot refine a starting lattice of 14 m cells, ended
/// 12 m off with 10 % coverage.
#[test]
fn a_walking_tag_is_followed_with_its_walk_model() {
    let batch = LocateConfig { method: Method::Batch, ..LocateConfig::default() };
    let filter = LocateConfig { particles: 20_000, ..LocateConfig::default() };
    let c = case("moving");
    let (_, b) = run_case(&c, 1000..1012, &batch, &mut |_| {}).unwrap();
    let (_, f) = run_case(&c, 1000..1012, &filter, &mut |_| {}).unwrap();
    assert!(f.rms_m < 1.25 * b.rms_m && f.rms_m < 3.0, "filter RMS {:.2} m, batch {:.2} m", f.rms_m, b.rms_m);
    assert!(f.coverage >= 0.75, "coverage {:.2}", f.coverage);
}

#[test]
fn an_unobservable_range_shows_in_the_ellipse() {
    // A 200 m walk, the tag 800 m off: the ellipse must be long, not a confident dot.
    let cfg = LocateConfig { method: Method::Batch, ..LocateConfig::default() };
    let (runs, _) = run_case(&case("far"), 300..310, &cfg, &mut |_| {}).unwrap();
    for r in &runs {
        assert!(r.major_m > 100.0, "seed {}: ellipse {:.0} m for a {:.0} m error", r.seed, r.major_m, r.error_m);
    }
    // Told the heading is exact (a good compass), the ellipse is a needle along the line
    // of sight, and the run says so: a line of position, the truth on its stretch. (Left
    // to choose, the offset the walk cannot fix stays in the ellipse as likely as not,
    // and spreads it across the line as far as along it: 330 m by 185 m at 900 m.)
    // The tag 2 km off the 200 m walk (at 800 m the range is known to about ±20 %, on
    // the line between observed and not).
    let exact = LocateConfig { heading_offset: false, grid_size_m: 8000.0, ..cfg.clone() };
    let mut further = case("far");
    further.survey.tag_north_m = 2000.0;
    let (runs, _) = run_case(&further, 300..310, &exact, &mut |_| {}).unwrap();
    for r in &runs {
        assert!(!r.range_observed && r.on_line && r.inside, "seed {}: {r:?}", r.seed);
    }
    // Where the range is observed, no line is reported.
    for name in ["circle", "line", "cart"] {
        let (runs, _) = run_case(&case(name), 300..310, &cfg, &mut |_| {}).unwrap();
        assert!(runs.iter().all(|r| r.range_observed), "{name}: {runs:?}");
    }
}

/// Short runs (the default 90 s survey) whose slow error the sandwich can only measure
/// from eleven blocks: the filter's final estimate is never worse than its own batch fit
/// by more than the batch fit's 95 % ellipse, searched as `pddf locate` searches (the
/// track's extent and 1.5 km more). Seeds 5 and 9 learned λ of 0.010 and 0.014 from
/// `ν` 3.6 and 6.9 degrees of freedom: 177 and 179 windows counted as 1.7 and 2.6, and
/// the tempered posterior kept most of its mass on the outlier floor over the square
/// (seed 5's filter 225 m off, where the batch fit was 1.5 m off) until λ was bounded by
/// `ν/n`.
#[test]
fn a_short_run_is_not_counted_as_fewer_windows_than_its_blocks() {
    use pddf::gps::{PoseTrack, TrackOptions};
    use pddf::localize::Ellipse;
    use pddf::localize::checks::search_region;
    use pddf::localize::locate::locate;
    use pddf::sim::survey::{SurveyScenario, simulate_survey};
    for seed in 1..=10u64 {
        let s = SurveyScenario { duration_s: 90.0, seed, ..Default::default() };
        let sv = simulate_survey(&s);
        let poses = PoseTrack::new(&sv.track, &TrackOptions::default(), "sim").unwrap();
        let (lat, lon) = sv.frame.latlon(s.tag_east_m, s.tag_north_m);
        let truth = poses.frame.en(lat, lon);
        let (center, size) = search_region(&poses);
        let cfg = LocateConfig {
            particles: 30_000,
            seed,
            grid_size_m: size,
            grid_center_en: Some(center),
            ..Default::default()
        };
        let r = locate(&sv.bearings, &poses, &cfg, &mut |_, _, _| {}).unwrap();
        let (e, f) = (r.last().unwrap(), r.batch.unwrap());
        assert!(
            r.noise.temper * r.windows.len() as f64 >= 3.0,
            "seed {seed}: λ {} for {} windows",
            r.noise.temper,
            r.windows.len()
        );
        let err = |x: f64, y: f64| (x - truth.0).hypot(y - truth.1);
        let major = Ellipse::from_cov(&f.cov_en().map(|row| row.map(|c| c * r.region_widening)), 0.95).major_m;
        let (ef, eb) = (err(e.east_m, e.north_m), err(f.east_m, f.north_m));
        assert!(ef <= eb + major, "seed {seed}: filter {ef:.1} m off, batch fit {eb:.1} m with a {major:.1} m ellipse");
    }
}

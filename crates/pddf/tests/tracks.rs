//! Track input on real files as they came from real receivers (tests/data/README.md).

use pddf::angle::diff_deg;
use pddf::gps::{PoseTrack, TrackOptions, load_track};
use std::path::Path;

fn data(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(name)
}

#[test]
fn boat_log_from_a_chartplotter() {
    let t = load_track(&data("zeus9-ijsselmeer-2018.nmea")).unwrap();
    // ~146 s of 1 Hz fixes, the heading from HDG + variation at ~10 Hz.
    assert!((130..=160).contains(&t.fixes.len()), "{} fixes", t.fixes.len());
    assert!(t.headings.len() > 1000, "{} headings", t.headings.len());
    assert!(t.heading_source.as_deref().unwrap().contains("HDG"));
    let (t0, t1) = t.span_us();
    assert_eq!(t0 / 1_000_000 / 86_400, 17_763, "2018-08-20"); // days since 1970
    assert!((130e6..160e6).contains(&((t1 - t0) as f64)));
    let f = t.fixes[0];
    assert!((f.lat_deg - 52.85).abs() < 0.01 && (f.lon_deg - 5.31).abs() < 0.01, "{f:?}");
    let pt = PoseTrack::new(&t, &TrackOptions::default(), "boat").unwrap();
    // Speed 5–6 kn and a heading of ~230° true, within the ±13° of leeway of the course.
    let (a, b) = (pt.pose_at(t0 + 20_000_000).unwrap(), pt.pose_at(t0 + 30_000_000).unwrap());
    let v = (b.east_m - a.east_m).hypot(b.north_m - a.north_m) / 10.0;
    assert!((2.3..3.3).contains(&v), "speed {v} m/s");
    let course = (b.east_m - a.east_m).atan2(b.north_m - a.north_m).to_degrees();
    assert!(diff_deg(a.heading_rad.to_degrees(), course).abs() < 15.0, "{} vs {course}", a.heading_rad.to_degrees());
    let cog =
        PoseTrack::new(&t, &TrackOptions { heading: pddf::gps::pose::HeadingMode::Cog, ..Default::default() }, "b")
            .unwrap();
    assert!(diff_deg(cog.pose_at(t0 + 25_000_000).unwrap().heading_rad.to_degrees(), course).abs() < 5.0);
    // The course over ground is the receiver's own (RMC, 4.3–6.7 kn), at nearly every fix.
    assert!(cog.heading_note.contains("receiver's own course"), "{}", cog.heading_note);
    assert!(t.courses.len() * 10 >= t.fixes.len() * 9, "{} courses, {} fixes", t.courses.len(), t.fixes.len());
    assert!(t.courses.iter().all(|c| (2.0..3.6).contains(&c.speed_mps)), "{:?}", t.courses.first());
}

fn t_again() -> pddf::gps::Track {
    load_track(&data("garmin-stroll-2017.gpx")).unwrap()
}

#[test]
fn walk_from_a_watch() {
    let t = load_track(&data("garmin-stroll-2017.gpx")).unwrap();
    assert_eq!(t.fixes.len(), 988);
    assert!(t.headings.is_empty());
    // Heart rate and cadence in its extensions, no speed: the course is the fixes'.
    assert!(t.courses.is_empty(), "{:?}", t.courses.first());
    assert!(t.fixes[0].alt_m.is_some());
    let pt = PoseTrack::new(&t, &TrackOptions::default(), "walk").unwrap();
    assert!(pt.heading_note.contains("course over ground"), "{}", pt.heading_note);
    let (t0, t1) = pt.span_us();
    // The watch records "smart" points: up to 12 s apart, all within the 15 s gap limit.
    let (mut n, mut some) = (0, 0);
    let mut t = t0;
    while t < t1 {
        if let Some(p) = pt.pose_at(t) {
            assert!(p.heading_rad.is_finite() && p.east_m.abs() < 5000.0);
            some += 1;
        }
        n += 1;
        t += 250_000;
    }
    assert_eq!(some, n);
    let strict = PoseTrack::new(&t_again(), &TrackOptions { max_gap_s: 5.0, ..Default::default() }, "walk").unwrap();
    assert!(strict.pose_at(t0).is_some());
}

/// The bar on real tracks: pddf, reading the heading as a user's run would (the
/// course over ground for the watch; the boat's HDG), is within max(2× the reference,
/// the reference + 2 m), the reference being the batch fit given the true heading (world
/// azimuths). Over two seeds each.
#[test]
fn real_tracks_against_a_reference_given_the_true_heading() {
    use pddf::sim::along_track::{against_reference, survey_along};
    for (file, minutes, side) in [("garmin-stroll-2017.gpx", 10.0, 40.0), ("zeus9-ijsselmeer-2018.nmea", 2.0, 60.0)] {
        let t = load_track(&data(file)).unwrap();
        for seed in 1..=2 {
            let survey = survey_along(&t, minutes, side, seed).unwrap();
            let v = against_reference(&survey, file, 10_000, seed).unwrap();
            let (ours, reference) = (v.ours_m, v.reference_m);
            eprintln!("{file} seed {seed}: pddf {ours:.2} m, reference (true heading) {reference:.2} m");
            assert!(
                ours <= (2.0 * reference).max(reference + 2.0),
                "{file} seed {seed}: {ours:.2} m against {reference:.2} m"
            );
        }
    }
}

/// The clock bar on the real walk: the bearings' clock off by up to ±10 s, and
/// `--time-offset auto` (the course over ground of the watch's fixes 1–12 s apart)
/// recovers it within 0.15 s and its reported 3σ, on two seeds. (Its course once spread
/// each turn over the legs beside it, and the walk's reversal alone put every estimate
/// 0.4 s early.)
#[test]
fn a_clock_offset_is_recovered_on_the_real_walk() {
    use pddf::sim::along_track::{clock_recovered, survey_along};
    let t = load_track(&data("garmin-stroll-2017.gpx")).unwrap();
    for (seed, tau) in [(1, 8.83), (2, -6.4)] {
        let survey = survey_along(&t, 10.0, 40.0, seed).unwrap();
        let c = clock_recovered(&survey, "walk", tau).unwrap();
        let e = c.offset_s - tau;
        eprintln!("seed {seed}: τ {tau:+.2} s, error {e:+.3} s, σ {:.3} s", c.sd_s);
        assert!(e.abs() < 0.15 && e.abs() < 3.0 * c.sd_s, "seed {seed}: error {e:+.3} s, σ {:.3} s", c.sd_s);
    }
}

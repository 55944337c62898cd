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
}

fn t_again() -> pddf::gps::Track {
    load_track(&data("garmin-stroll-2017.gpx")).unwrap()
}

#[test]
fn walk_from_a_watch() {
    let t = load_track(&data("garmin-stroll-2017.gpx")).unwrap();
    assert_eq!(t.fixes.len(), 988);
    assert!(t.headings.is_empty());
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

/// A survey along a real track by a generator of this file's own, whose array points
/// where the platform truly faces: the direction of the straight leg between the two fixes
/// it is between (for the boat, the file's own heading: it crabs with the leeway), plus a
/// hand-held sway of ±6° at 0.9 Hz. Bearings at 10 Hz with 4° of white error, a tag
/// `side_m` beside the track's middle. Returns the track, the bearings relative to the
/// array, the same as world azimuths (the true heading added) and the tag (east, north of
/// the first fix).
fn true_heading_survey(
    t: &pddf::gps::Track,
    minutes: f64,
    side_m: f64,
    seed: u64,
) -> (pddf::gps::Track, Vec<pddf::bearing::BearingRecord>, Vec<pddf::bearing::BearingRecord>, (f64, f64)) {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let mid = t.fixes[t.fixes.len() / 2].timestamp_us;
    let half = (minutes * 30e6) as i64;
    let mut sub = t.clone();
    sub.fixes.retain(|f| (f.timestamp_us - mid).abs() <= half);
    sub.headings.retain(|h| (h.timestamp_us - mid).abs() <= half);
    let f0 = sub.fixes[0];
    let frame = pddf::geo::LocalFrame::new(pddf::geo::LatLon { lat_deg: f0.lat_deg, lon_deg: f0.lon_deg, alt_m: 0.0 });
    let en: Vec<(i64, f64, f64)> = sub
        .fixes
        .iter()
        .map(|f| (f.timestamp_us, frame.en(f.lat_deg, f.lon_deg)))
        .map(|(t, (e, n))| (t, e, n))
        .collect();
    // The tag beside the middle fix, square to the leg there.
    let m = en.len() / 2;
    let (dx, dy) = (en[m + 1].1 - en[m - 1].1, en[m + 1].2 - en[m - 1].2);
    let l = dx.hypot(dy);
    let tag = (en[m].1 + side_m * dy / l, en[m].2 - side_m * dx / l);
    let file_heading = |t_us: i64| -> Option<f64> {
        let k = sub.headings.partition_point(|h| h.timestamp_us <= t_us);
        (k > 0).then(|| sub.headings[k - 1].heading_deg.to_radians())
    };
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
    let white = Normal::new(0.0, 4f64.to_radians()).unwrap();
    let (mut rel, mut world) = (Vec::new(), Vec::new());
    for w in en.windows(2) {
        let ((ta, ea, na), (tb, eb, nb)) = (w[0], w[1]);
        let leg = (eb - ea).atan2(nb - na);
        let mut t_us = ta;
        while t_us < tb {
            let u = (t_us - ta) as f64 / (tb - ta) as f64;
            let (e, n) = (ea + u * (eb - ea), na + u * (nb - na));
            let sway = 6f64.to_radians() * (std::f64::consts::TAU * 0.9 * (t_us - en[0].0) as f64 * 1e-6).sin();
            let heading = file_heading(t_us).unwrap_or(leg) + sway;
            let az = (tag.0 - e).atan2(tag.1 - n);
            let b = az - heading + white.sample(&mut rng);
            let rec = |deg: f64| pddf::bearing::BearingRecord {
                timestamp_us: t_us,
                bearing_deg: deg.rem_euclid(360.0),
                confidence: 0.9,
                sigma_deg: None,
                tag_hz: None,
                snr_db: None,
            };
            rel.push(rec(b.to_degrees()));
            world.push(rec((b + heading).to_degrees()));
            t_us += 100_000;
        }
    }
    (sub, rel, world, tag)
}

/// The bar on real tracks: pddf, reading the heading as a user's run would (the
/// course over ground for the watch; the boat's HDG), is within max(2× the reference,
/// the reference + 2 m), the reference being the batch fit given the true heading (world
/// azimuths). Over two seeds each.
#[test]
fn real_tracks_against_a_reference_given_the_true_heading() {
    use pddf::localize::locate::{LocateConfig, Method, locate};
    for (file, minutes, side) in [("garmin-stroll-2017.gpx", 10.0, 40.0), ("zeus9-ijsselmeer-2018.nmea", 2.0, 60.0)] {
        let t = load_track(&data(file)).unwrap();
        for seed in 1..=2 {
            let (sub, rel, world, tag) = true_heading_survey(&t, minutes, side, seed);
            let opts = TrackOptions::default();
            let poses = PoseTrack::new(&sub, &opts, file).unwrap();
            let (center, size) = pddf::localize::checks::search_region(&poses);
            let cfg = LocateConfig {
                particles: 10_000,
                seed,
                grid_center_en: Some(center),
                grid_size_m: size,
                ..Default::default()
            };
            let err = |r: &pddf::localize::locate::LocateResult| {
                let e = r.last().unwrap();
                (e.east_m - tag.0).hypot(e.north_m - tag.1)
            };
            let ours = err(&locate(&rel, &poses, &cfg, &mut |_, _, _| {}).unwrap());
            let north = TrackOptions { heading: pddf::gps::pose::HeadingMode::North, ..Default::default() };
            let wposes = PoseTrack::new(&sub, &north, file).unwrap();
            let refc = LocateConfig { method: Method::Batch, heading_offset: false, ..cfg.clone() };
            let reference = err(&locate(&world, &wposes, &refc, &mut |_, _, _| {}).unwrap());
            eprintln!("{file} seed {seed}: pddf {ours:.2} m, reference (true heading) {reference:.2} m");
            assert!(
                ours <= (2.0 * reference).max(reference + 2.0),
                "{file} seed {seed}: {ours:.2} m against {reference:.2} m"
            );
        }
    }
}

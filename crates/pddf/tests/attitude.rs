//! The aircraft's whole attitude at every bearing (issue 30): a simulated UAS flying a
//! figure-8 with banked turns (±30° of roll at 12 m/s), 60 m above a tag 150 m off its
//! path. With the attitude, the localizer's median final error is near the Cramér–Rao
//! bound of the true, tilted geometry; with the yaw only (the array taken as level, as
//! trackers that ignore roll and pitch do), it is far worse.

use pddf::gps::attitude::Tilt;
use pddf::gps::{PoseTrack, TrackOptions};
use pddf::localize::locate::{LocateConfig, locate};
use pddf::sim::survey::{Flight, PathKind, SurveyScenario, simulate_survey};

const TAG_OFF_M: f64 = 150.0;

fn scenario(seed: u64, pitch_deg: f64) -> SurveyScenario {
    let size = 120.0;
    SurveyScenario {
        seed,
        duration_s: 120.0,
        path: PathKind::Figure8,
        path_size_m: size,
        speed_mps: 12.0,
        // The figure-8 reaches size/2 north of its centre: the tag 150 m beyond.
        tag_east_m: 0.0,
        tag_north_m: size / 2.0 + TAG_OFF_M,
        bearing_rate_hz: 50.0,
        white_deg: 5.0,
        corr_deg: 0.0,
        outlier_rate: 0.0,
        gps_rate_hz: 10.0,
        gps_noise_m: 0.0,
        write_heading: false,
        heading_noise_deg: 0.0,
        flight: Some(Flight { altitude_m: 60.0, max_bank_deg: 30.0, pitch_deg, attitude_rate_hz: 50.0 }),
        ..Default::default()
    }
}

/// The Cramér–Rao bound on the tag's position (√ of the trace, m) from the bearings of
/// `sv` as the tilted array measures them (the forward model, differenced), with the
/// array's heading offset a nuisance under the localizer's 10° prior.
fn crb_m(sv: &pddf::sim::survey::Survey, poses: &PoseTrack, tag: (f64, f64), sigma_deg: f64) -> f64 {
    let mut j = [[0.0f64; 3]; 3];
    let s2 = sigma_deg.to_radians().powi(2);
    for b in &sv.bearings {
        let Some(p) = poses.pose_at(b.timestamp_us) else { continue };
        let t: Tilt = p.tilt.expect("a tilted pose");
        let beta = |e: f64, n: f64| t.bearing_of(e - p.east_m, n - p.north_m);
        let h = 0.01;
        let d = |a: f64, b: f64| pddf::angle::wrap_pi(a - b) / (2.0 * h);
        let g = [
            d(beta(tag.0 + h, tag.1), beta(tag.0 - h, tag.1)),
            d(beta(tag.0, tag.1 + h), beta(tag.0, tag.1 - h)),
            -1.0,
        ];
        for r in 0..3 {
            for c in 0..3 {
                j[r][c] += g[r] * g[c] / s2;
            }
        }
    }
    j[2][2] += 1.0 / 10f64.to_radians().powi(2);
    let inv = pddf::localize::linalg::inv3(&j).unwrap();
    (inv[0][0] + inv[1][1]).sqrt()
}

/// The localizer's final error on `sv`'s bearings along `poses` (5,000 particles, the
/// search region the track gives), m.
fn final_error(sv: &pddf::sim::survey::Survey, poses: &PoseTrack, seed: u64, tag: (f64, f64)) -> f64 {
    let (center, size) = pddf::localize::checks::search_region(poses);
    let cfg =
        LocateConfig { particles: 5000, seed, grid_center_en: Some(center), grid_size_m: size, ..Default::default() };
    let e = *locate(&sv.bearings, poses, &cfg, &mut |_, _, _| {}).unwrap().last().unwrap();
    (e.east_m - tag.0).hypot(e.north_m - tag.1)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

/// Final errors with the attitude and with the yaw only, and the bound, over `seeds`.
fn errors(seeds: std::ops::Range<u64>, pitch_deg: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (mut with, mut yaw, mut bound) = (Vec::new(), Vec::new(), Vec::new());
    for seed in seeds {
        let s = scenario(seed, pitch_deg);
        let sv = simulate_survey(&s);
        let tag = (s.tag_east_m, s.tag_north_m);
        let roll = sv.track.attitudes.iter().map(|a| a.q.to_euler().0.to_degrees().abs()).fold(0.0, f64::max);
        assert!(roll > 29.9, "the flight banks to 30° (got {roll:.1}°)");
        for (yaw_only, out) in [(false, &mut with), (true, &mut yaw)] {
            let opts = TrackOptions { yaw_only, ..Default::default() };
            let poses = PoseTrack::new(&sv.track, &opts, "flight").unwrap();
            out.push(final_error(&sv, &poses, seed, tag));
            if !yaw_only {
                bound.push(crb_m(&sv, &poses, tag, s.white_deg));
            }
        }
    }
    (with, yaw, bound)
}

/// The bar: with the attitude, the median final error within 1.3× the bound's
/// median, on banked turns; with the yaw only, several times worse.
#[test]
fn banked_turns_with_the_attitude_reach_the_bound() {
    let (with, yaw, bound) = errors(1..9, 0.0);
    let (mw, my, mb) = (median(with.clone()), median(yaw.clone()), median(bound.clone()));
    eprintln!("with attitude {with:.2?}\nyaw only {yaw:.2?}\nbound {bound:.2?}");
    eprintln!(
        "median: with attitude {mw:.2} m, yaw only {my:.2} m, CRB {mb:.2} m; ratios {:.2} and {:.1}",
        mw / mb,
        my / mb
    );
    assert!(mw <= 1.3 * mb, "with the attitude: {mw:.2} m against a bound of {mb:.2} m");
    assert!(my > 3.0 * mw, "the yaw only should be much worse: {my:.2} against {mw:.2} m");
}

/// A multirotor pitched 10° nose down along its legs as well as banking: the attitude
/// still brings the error to the bound.
#[test]
fn pitched_legs_with_the_attitude_reach_the_bound() {
    let (with, yaw, bound) = errors(11..15, -10.0);
    let (mw, my, mb) = (median(with), median(yaw), median(bound));
    eprintln!("pitched: with attitude {mw:.2} m, yaw only {my:.2} m, CRB {mb:.2} m");
    assert!(mw <= 1.3 * mb, "with the attitude: {mw:.2} m against a bound of {mb:.2} m");
    assert!(my > 2.0 * mw);
}

/// The rate comparison: the figure-8 flown with turns of up to 30°/s (12 m/s, a
/// coordinated bank of up to 33°), the attitude at 200 Hz against the same thinned to 2 Hz
/// and taken at the nearest sample, as trackers that poll the autopilot do. The ratio of
/// the median errors.
#[test]
fn attitude_at_its_own_rate_against_two_hertz_nearest() {
    use pddf::gps::attitude::AttitudeSample;
    let (mut fast, mut slow) = (Vec::new(), Vec::new());
    for seed in 21..27 {
        let s = SurveyScenario {
            flight: Some(Flight { altitude_m: 60.0, max_bank_deg: 45.0, pitch_deg: 0.0, attitude_rate_hz: 200.0 }),
            ..scenario(seed, 0.0)
        };
        let sv = simulate_survey(&s);
        let tag = (s.tag_east_m, s.tag_north_m);
        let att = &sv.track.attitudes;
        assert!((att.len() as f64 / s.duration_s - 200.0).abs() < 1.0, "{} samples", att.len());
        let rate = att
            .windows(2)
            .map(|w| {
                let dt = (w[1].timestamp_us - w[0].timestamp_us) as f64 * 1e-6;
                pddf::angle::wrap_pi(w[1].q.to_euler().2 - w[0].q.to_euler().2).abs() / dt
            })
            .fold(0.0, f64::max);
        assert!((25.0..40.0).contains(&rate.to_degrees()), "turns at up to {:.1}°/s", rate.to_degrees());
        // Every 100th sample, held to the midpoints either side (the nearest sample).
        let kept: Vec<AttitudeSample> = sv.track.attitudes.iter().step_by(100).copied().collect();
        let mut nearest = Vec::new();
        for (k, a) in kept.iter().enumerate() {
            let before = if k > 0 { (kept[k - 1].timestamp_us + a.timestamp_us) / 2 } else { a.timestamp_us };
            let after = kept.get(k + 1).map_or(a.timestamp_us, |b| (a.timestamp_us + b.timestamp_us) / 2 - 1);
            nearest.push(AttitudeSample { timestamp_us: before, ..*a });
            if after > before {
                nearest.push(AttitudeSample { timestamp_us: after, ..*a });
            }
        }
        let mut thinned = sv.track.clone();
        thinned.attitudes = nearest;
        for (track, out) in [(&sv.track, &mut fast), (&thinned, &mut slow)] {
            let poses = PoseTrack::new(track, &TrackOptions::default(), "circle").unwrap();
            out.push(final_error(&sv, &poses, seed, tag));
        }
    }
    let (mf, ms) = (median(fast.clone()), median(slow.clone()));
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    eprintln!(
        "200 Hz {fast:.2?}\n2 Hz nearest {slow:.2?}\nmedian 200 Hz {mf:.2} m, 2 Hz nearest {ms:.2} m: ratio {:.2} \
         (means {:.2} and {:.2} m: {:.2})",
        ms / mf,
        mean(&fast),
        mean(&slow),
        mean(&slow) / mean(&fast)
    );
    // On a symmetric figure-8 the nearest sample's error (up to ±7° of yaw, and the roll
    // at the turns' ends) is zero-mean over the flight, so it adds noise rather than
    // bias: with 6,000 bearings of 5° the cost is small. The attitude at its own rate is
    // never the worse one.
    assert!(mean(&fast) < mean(&slow), "200 Hz {:.2} m against 2 Hz {:.2} m", mean(&fast), mean(&slow));
}

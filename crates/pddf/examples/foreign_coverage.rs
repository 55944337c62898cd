//! How honest are the 95 % ellipses on data pddf's own simulator did not make?
//!
//! A second survey generator, written apart from `sim::survey` and its noise model: a
//! random polyline walk at a random speed with pauses, a tag somewhere within 300 m, and
//! bearing errors of other shapes — Student-t (3 degrees of freedom) and skewed, an AR(1)
//! error correlated over 10–60 s, a mounting bias that drifts, GPS multipath jumps of a few
//! metres lasting seconds, and bursts of confident wrong bearings. Bearings at 10 Hz,
//! confidence 0.9, no σ (as another tool). The localizer runs with the command line's
//! defaults (the search square from the track's extent). Printed: per instance the error
//! and whether the ellipse holds the truth, then the coverage, the median error, and the
//! ratio of the reported RMS size (√(σ_e² + σ_n²)) to the actual RMS error, scale-free
//! (each instance's error against its own reported size) and pooled.
//!
//!     cargo run --release -p pddf --example foreign_coverage -- [instances] [first_seed]
//!
//! Each line also gives the run's windows, the noise model it learned and the error
//! model drawn. `FC_SEEDS=13,34` runs those seeds alone; `FC_OFF=ar,jump` (any of
//! `drift`, `jump`, `burst`, `ar`, `skew`, `t3`) turns those error parts off, drawn all
//! the same so that the rest of each instance is unchanged: which part a miss comes from.

use pddf::bearing::BearingRecord;
use pddf::geo::{LatLon, LocalFrame};
use pddf::gps::{Fix, PoseTrack, Track, TrackOptions};
use pddf::localize::checks::search_region;
use pddf::localize::locate::{LocateConfig, Method, locate};
use pddf::localize::{Ellipse, mahalanobis2};
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal, StudentT};
use rand_xoshiro::Xoshiro256PlusPlus;

struct Instance {
    track: Track,
    bearings: Vec<BearingRecord>,
    tag_lat_lon: (f64, f64),
    /// The error model drawn, for the printout.
    errors: String,
}

fn generate(seed: u64) -> Instance {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed * 7919 + 17);
    let g = Normal::new(0.0, 1.0).unwrap();
    let t3 = StudentT::new(3.0).unwrap();
    let frame = LocalFrame::new(LatLon { lat_deg: 47.0 + rng.random::<f64>(), lon_deg: 8.0, alt_m: 0.0 });
    // A walk of 4–8 legs, 40–150 m each, at 0.8–3 m/s, with a pause of 0–20 s after each leg.
    let speed = rng.random_range(0.8..3.0);
    let mut pts = vec![(0.0f64, 0.0f64)];
    let mut dir: f64 = rng.random_range(0.0..std::f64::consts::TAU);
    for _ in 0..rng.random_range(4..=8) {
        dir += rng.random_range(-2.0..2.0);
        let len = rng.random_range(40.0..150.0);
        let (e, n) = *pts.last().unwrap();
        pts.push((e + len * dir.sin(), n + len * dir.cos()));
    }
    let tag = (rng.random_range(-300.0..300.0), rng.random_range(-300.0..300.0));
    let sd_white = rng.random_range(2.0..8.0);
    let skew = rng.random_range(0.0..3.0);
    let corr_sd = rng.random_range(0.5..3.0);
    let corr_tau = rng.random_range(10.0..60.0);
    let (mut bias, bias_walk) = (rng.random_range(-3.0..3.0), rng.random_range(0.0..0.05));
    let off = std::env::var("FC_OFF").unwrap_or_default();
    let on = |k: &str| if off.split(',').any(|o| o == k) { 0.0 } else { 1.0 };
    let (k_drift, k_jump, k_burst, k_ar, k_skew, k_t3) =
        (on("drift"), on("jump"), on("burst"), on("ar"), on("skew"), on("t3"));
    let t0_us = 1_790_000_000_000_000i64 + seed as i64 * 10_000_000_000;
    let (mut track, mut bearings) = (Track::default(), Vec::new());
    let (dt, mut t, mut corr) = (0.1, 0.0f64, 0.0f64);
    let (mut jump, mut jump_left) = ((0.0, 0.0), 0.0f64);
    let mut burst_left = 0.0f64;
    let mut burst_dir = 0.0;
    for leg in pts.windows(2) {
        let (a, b) = (leg[0], leg[1]);
        let len = (b.0 - a.0).hypot(b.1 - a.1);
        let heading = (b.0 - a.0).atan2(b.1 - a.1);
        let pause = rng.random_range(0.0..20.0);
        let steps = ((len / speed + pause) / dt) as usize;
        for k in 0..steps {
            let u = ((k as f64 * dt * speed) / len).min(1.0);
            let (e, n) = (a.0 + u * (b.0 - a.0), a.1 + u * (b.1 - a.1));
            let t_us = t0_us + (t * 1e6) as i64;
            if k % 10 == 0 {
                // 1 Hz GPS: white noise, and now and then a multipath jump for a few seconds.
                if jump_left <= 0.0 && rng.random::<f64>() < 0.02 {
                    jump = (rng.random_range(-6.0..6.0), rng.random_range(-6.0..6.0));
                    jump_left = rng.random_range(2.0..8.0);
                }
                let off = if jump_left > 0.0 { (jump.0 * k_jump, jump.1 * k_jump) } else { (0.0, 0.0) };
                let (fe, fn_) = (e + 1.5 * g.sample(&mut rng) + off.0, n + 1.5 * g.sample(&mut rng) + off.1);
                let (lat, lon) = frame.latlon(fe, fn_);
                track.fixes.push(Fix { timestamp_us: t_us, lat_deg: lat, lon_deg: lon, alt_m: None });
                track.headings.push(pddf::gps::HeadingSample {
                    timestamp_us: t_us,
                    heading_deg: (heading.to_degrees() + 2.0 * g.sample(&mut rng)).rem_euclid(360.0),
                });
            }
            jump_left -= dt;
            let rho = (-dt / corr_tau).exp();
            corr = rho * corr + (1.0 - rho * rho).sqrt() * corr_sd * g.sample(&mut rng);
            bias += k_drift * bias_walk * g.sample(&mut rng) * dt.sqrt();
            let white =
                k_t3 * sd_white * (t3.sample(&mut rng) / 3f64.sqrt()) + k_skew * skew * g.sample(&mut rng).abs();
            let az = (tag.0 - e).atan2(tag.1 - n).to_degrees();
            let mut rel = az - heading.to_degrees() + white + k_ar * corr + bias;
            // Bursts of confident wrong bearings (a reflection), 1 % of the time.
            if burst_left <= 0.0 && rng.random::<f64>() < 0.001 {
                burst_left = rng.random_range(1.0..5.0);
                burst_dir = rng.random_range(-90.0..90.0);
            }
            if burst_left > 0.0 {
                rel += k_burst * burst_dir;
                burst_left -= dt;
            }
            bearings.push(BearingRecord {
                timestamp_us: t_us,
                bearing_deg: rel.rem_euclid(360.0),
                confidence: 0.9,
                sigma_deg: None,
                tag_hz: None,
                snr_db: None,
            });
            t += dt;
        }
    }
    track.heading_source = Some("generator".into());
    let track = track.finish(std::path::Path::new("gen")).unwrap();
    let errors = format!("t3 {sd_white:.1}°, skew {skew:.1}°, AR {corr_sd:.1}° over {corr_tau:.0} s");
    Instance { track, bearings, tag_lat_lon: frame.latlon(tag.0, tag.1), errors }
}

fn main() {
    let args: Vec<u64> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let (n, first) = (args.first().copied().unwrap_or(40), args.get(1).copied().unwrap_or(1));
    let (mut held, mut errs2, mut sizes2, mut errs) = (0, 0.0, 0.0, Vec::new());
    let mut norm2 = 0.0;
    // FC_SEEDS=3,7,… runs those seeds alone; FC_OFF=drift,jump,burst,ar,skew,t3 turns
    // those error parts off (drawn all the same, so the rest is as it was).
    let seeds: Vec<u64> = match std::env::var("FC_SEEDS") {
        Ok(v) => v.split(',').filter_map(|x| x.trim().parse().ok()).collect(),
        Err(_) => (first..first + n).collect(),
    };
    for seed in seeds {
        let inst = generate(seed);
        let poses = PoseTrack::new(&inst.track, &TrackOptions::default(), "gen").unwrap();
        let (center, size) = search_region(&poses);
        let cfg = LocateConfig {
            particles: 30_000,
            seed,
            grid_size_m: size,
            grid_center_en: Some(center),
            method: if std::env::var_os("FC_BATCH").is_some() { Method::Batch } else { Method::Filter },
            ..Default::default()
        };
        let (te, tn) = poses.frame.en(inst.tag_lat_lon.0, inst.tag_lat_lon.1);
        match locate(&inst.bearings, &poses, &cfg, &mut |_, _, _| {}) {
            Ok(r) => {
                let e = *r.last().unwrap();
                let (de, dn) = (e.east_m - te, e.north_m - tn);
                let inside = Ellipse::contains(&e.cov, 0.95, de, dn);
                held += inside as usize;
                errs2 += de * de + dn * dn;
                sizes2 += e.cov[0][0] + e.cov[1][1];
                norm2 += (de * de + dn * dn) / (e.cov[0][0] + e.cov[1][1]);
                errs.push(de.hypot(dn));
                let span_s = (r.windows.last().map_or(0, |w| w.t_us) - r.windows[0].t_us) as f64 * 1e-6;
                println!(
                    "seed {seed:3}: error {:7.2} m, reported RMS {:7.2} m, d² {:6.2} {:7}  ({} windows over {span_s:.0} s; \
                     floor {:.2}°, λ {:.3}; {})",
                    de.hypot(dn),
                    (e.cov[0][0] + e.cov[1][1]).sqrt(),
                    mahalanobis2(&e.cov, de, dn),
                    if inside { "inside" } else { "OUTSIDE" },
                    r.windows.len(),
                    r.noise.floor_rad.to_degrees(),
                    r.noise.temper,
                    inst.errors,
                );
            }
            Err(x) => println!("seed {seed:3}: no estimate: {x}"),
        }
    }
    errs.sort_by(f64::total_cmp);
    let k = errs.len().max(1) as f64;
    println!(
        "{} instances: the 95 % ellipse holds the truth in {held} ({:.0} %); median error {:.2} m",
        errs.len(),
        100.0 * held as f64 / k,
        errs.get(errs.len() / 2).copied().unwrap_or(f64::NAN),
    );
    // Instances differ in scale a thousandfold (a tag 20 m off a long walk, one 300 m off
    // a short one): the pooled ratio is the largest instance's. Per instance, E|e|² is the
    // reported tr Σ when the ellipses are honest, so 1/√mean(|e|²/tr Σ) is the size ratio
    // that weighs every instance alike.
    println!(
        "reported RMS size / actual RMS error: {:.2} scale-free (1/√mean(|e|²/tr Σ)), {:.2} pooled over instances",
        1.0 / (norm2 / k).sqrt(),
        (sizes2 / k).sqrt() / (errs2 / k).sqrt()
    );
}

//! A tower network: `N` fixed stations around an animal's range take bearings to it
//! again and again (a fix every `interval_s`), each tower with its own constant compass
//! bias and its own noise, some bearings missing and some gross errors, while the animal
//! wanders between fixes. The truth is the animal's position at each fix.

use crate::angle::wrap_360;
use crate::geo::{LatLon, LocalFrame};
use crate::localize::stations::{Station, StationBearing};
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;

/// A tower network and the animal it follows.
#[derive(Debug, Clone, PartialEq)]
pub struct TowerScenario {
    /// Seed of every draw.
    pub seed: u64,
    /// The network's centre, degrees.
    pub origin_lat_deg: f64,
    /// See `origin_lat_deg`.
    pub origin_lon_deg: f64,
    /// UNIX µs of the first fix.
    pub start_us: i64,
    /// Towers, evenly spaced on a circle (at least 2).
    pub towers: usize,
    /// The circle's radius, m.
    pub radius_m: f64,
    /// Fixes.
    pub fixes: usize,
    /// Time between fixes, s.
    pub interval_s: f64,
    /// The towers of one fix take their bearings within this many seconds.
    pub spread_s: f64,
    /// The animal's random-walk step between fixes (1-σ per axis), m.
    pub step_m: f64,
    /// The animal stays within this distance of the centre (reflected), m.
    pub range_m: f64,
    /// Each bearing's noise (1-σ), degrees; tower `k` has `noise_deg·(1 + 0.5·k/(N−1))`.
    pub noise_deg: f64,
    /// Spread of the towers' constant compass biases (1-σ), degrees.
    pub bias_sd_deg: f64,
    /// Share of bearings that are gross errors (uniform on the circle).
    pub gross_rate: f64,
    /// Share of bearings not taken.
    pub missing_rate: f64,
}

impl Default for TowerScenario {
    fn default() -> Self {
        TowerScenario {
            seed: 1,
            origin_lat_deg: 45.0,
            origin_lon_deg: -105.0,
            start_us: 1_765_000_000_000_000,
            towers: 3,
            radius_m: 800.0,
            fixes: 100,
            interval_s: 900.0,
            spread_s: 30.0,
            step_m: 60.0,
            range_m: 400.0,
            noise_deg: 3.0,
            bias_sd_deg: 2.0,
            gross_rate: 0.0,
            missing_rate: 0.05,
        }
    }
}

/// The animal at one fix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TowerTruth {
    /// Fix number, from 1.
    pub fix: usize,
    /// UNIX µs of the fix's first bearing.
    pub timestamp_us: i64,
    /// The animal, east of the centre, m.
    pub east_m: f64,
    /// The animal, north of the centre, m.
    pub north_m: f64,
}

/// What the network recorded.
#[derive(Debug, Clone)]
pub struct TowerSurvey {
    /// The frame (origin: the network's centre).
    pub frame: LocalFrame,
    /// The towers.
    pub stations: Vec<Station>,
    /// Their bearings (world azimuths, degrees), with the fix they belong to.
    pub bearings: Vec<StationBearing>,
    /// The animal at each fix.
    pub truth: Vec<TowerTruth>,
    /// Each tower's compass bias, degrees.
    pub biases_deg: Vec<f64>,
}

/// Simulates the network.
pub fn simulate_towers(s: &TowerScenario) -> TowerSurvey {
    let frame = LocalFrame::new(LatLon { lat_deg: s.origin_lat_deg, lon_deg: s.origin_lon_deg, alt_m: 0.0 });
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(s.seed);
    let g = Normal::new(0.0, 1.0).unwrap();
    let n = s.towers.max(2);
    let stations: Vec<Station> = (0..n)
        .map(|k| {
            let a = k as f64 / n as f64 * std::f64::consts::TAU;
            let (lat, lon) = frame.latlon(s.radius_m * a.sin(), s.radius_m * a.cos());
            Station { name: format!("T{}", k + 1), lat_deg: lat, lon_deg: lon, heading_deg: None }
        })
        .collect();
    let biases_deg: Vec<f64> = (0..n).map(|_| s.bias_sd_deg * g.sample(&mut rng)).collect();
    let (mut e, mut nn) = (0.0f64, 0.0f64);
    let (mut bearings, mut truth) = (Vec::new(), Vec::new());
    for fix in 1..=s.fixes {
        if fix > 1 {
            e += s.step_m * g.sample(&mut rng);
            nn += s.step_m * g.sample(&mut rng);
            let r = e.hypot(nn);
            if r > s.range_m {
                // Reflected back inside the range.
                let k = (2.0 * s.range_m - r).max(0.0) / r;
                (e, nn) = (e * k, nn * k);
            }
        }
        let t0 = s.start_us + ((fix - 1) as f64 * s.interval_s * 1e6) as i64;
        truth.push(TowerTruth { fix, timestamp_us: t0, east_m: e, north_m: nn });
        for (k, st) in stations.iter().enumerate() {
            let missing = rng.random::<f64>() < s.missing_rate;
            let gross = rng.random::<f64>() < s.gross_rate;
            let wrong = rng.random_range(0.0..360.0);
            let noise = s.noise_deg * (1.0 + 0.5 * k as f64 / (n - 1) as f64) * g.sample(&mut rng);
            let t = t0 + (rng.random::<f64>() * s.spread_s * 1e6) as i64;
            if missing {
                continue;
            }
            let (se, sn) = frame.en(st.lat_deg, st.lon_deg);
            let az = (e - se).atan2(nn - sn).to_degrees();
            let b = if gross { wrong } else { wrap_360(az + biases_deg[k] + noise) };
            bearings.push(StationBearing {
                timestamp_us: t,
                station: st.name.clone(),
                bearing_deg: b,
                fix: Some(fix.to_string()),
            });
        }
    }
    bearings.sort_by_key(|b| b.timestamp_us);
    TowerSurvey { frame, stations, bearings, truth, biases_deg }
}

/// Writes the stations CSV (`station,lat_deg,lon_deg`).
pub fn write_stations(sv: &TowerSurvey, w: &mut dyn std::io::Write) -> std::io::Result<()> {
    writeln!(w, "station,lat_deg,lon_deg")?;
    for s in &sv.stations {
        writeln!(w, "{},{:.8},{:.8}", s.name, s.lat_deg, s.lon_deg)?;
    }
    Ok(())
}

/// Writes the bearings CSV (`timestamp_us,station,bearing_deg,fix`).
pub fn write_bearings(sv: &TowerSurvey, w: &mut dyn std::io::Write) -> std::io::Result<()> {
    writeln!(w, "timestamp_us,station,bearing_deg,fix")?;
    for b in &sv.bearings {
        writeln!(w, "{},{},{:.3},{}", b.timestamp_us, b.station, b.bearing_deg, b.fix.as_deref().unwrap_or(""))?;
    }
    Ok(())
}

/// Writes the truth CSV (`fix,timestamp_us,tag_lat_deg,tag_lon_deg,tag_east_m,tag_north_m`).
pub fn write_truth(sv: &TowerSurvey, w: &mut dyn std::io::Write) -> std::io::Result<()> {
    writeln!(w, "fix,timestamp_us,tag_lat_deg,tag_lon_deg,tag_east_m,tag_north_m")?;
    for t in &sv.truth {
        let (lat, lon) = sv.frame.latlon(t.east_m, t.north_m);
        writeln!(w, "{},{},{lat:.8},{lon:.8},{:.3},{:.3}", t.fix, t.timestamp_us, t.east_m, t.north_m)?;
    }
    Ok(())
}

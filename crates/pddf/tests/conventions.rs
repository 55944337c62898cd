//! docs/reference.md's phase and bearing conventions checked against a plane wave computed by
//! hand, with nothing from the simulator or the array module: antenna positions from the
//! words of docs/reference.md ("numbered clockwise seen from above, antenna 0 on the forward
//! axis"), the path difference of a wave arriving from bearing α as a dot product of
//! those positions with the direction it comes from, and the switching schedule written
//! out. Both estimators must read the bearing back in every quadrant, with every switch
//! offset, on a 4- and an 8-element array.

use pddf::array::ArrayConfig;
use pddf::doa::{
    BearingEstimate, BearingEstimator, CoherentConfig, CoherentEstimator, DopplerConfig, DopplerEstimator,
};
use pddf::iq::{Datatype, IqChunk, IqData, Recording, StreamClock};

const FS: f64 = 2e6;
const C: f64 = 299_792_458.0;

/// Samples of a steady carrier `offset_hz` from the centre arriving from `alpha_deg`
/// (clockwise from the forward axis), on `m` antennas of radius `r_m`, dwell `n`, switch
/// offset `o`, as cf32 with a little deterministic dither.
#[allow(clippy::too_many_arguments)]
fn plane_wave(
    m: usize,
    r_m: f64,
    n: u64,
    o: u64,
    freq_hz: f64,
    offset_hz: f64,
    alpha_deg: f64,
    len: usize,
) -> Vec<f32> {
    let lambda = C / freq_hz;
    // "Forward" is +y, "clockwise seen from above" turns +y towards +x.
    let pos: Vec<(f64, f64)> = (0..m)
        .map(|k| {
            let beta = std::f64::consts::TAU * k as f64 / m as f64;
            (r_m * beta.sin(), r_m * beta.cos())
        })
        .collect();
    let a = alpha_deg.to_radians();
    let towards_source = (a.sin(), a.cos());
    let mut out = Vec::with_capacity(2 * len);
    let mut dither = 0x2545_F491_4F6C_DD1Du64;
    for s in 0..len as u64 {
        let k = (((s + o) / n) % m as u64) as usize;
        // An antenna nearer the source sees the wavefront earlier: its phase leads by
        // 2π/λ times how much nearer it is.
        let lead = std::f64::consts::TAU / lambda * (pos[k].0 * towards_source.0 + pos[k].1 * towards_source.1);
        let ph = std::f64::consts::TAU * offset_hz * s as f64 / FS + lead;
        dither ^= dither << 13;
        dither ^= dither >> 7;
        dither ^= dither << 17;
        let d = (dither >> 40) as f64 / (1u64 << 24) as f64 - 0.5;
        out.push((0.5 * ph.cos() + 0.01 * d) as f32);
        out.push((0.5 * ph.sin() - 0.01 * d) as f32);
    }
    out
}

fn bearings(est: &mut dyn BearingEstimator, samples: Vec<f32>) -> Vec<BearingEstimate> {
    let clock = StreamClock { start_us: 1_765_000_000_000_000, sample_rate_hz: FS };
    let all = IqChunk { first_sample: 0, clock, data: IqData::Cf32(samples), flagged: Vec::new() };
    let mut out = Vec::new();
    let (mut rest, step) = (all, 100_000);
    while !rest.is_empty() {
        let (a, b) = rest.split(step);
        est.process(&a, &mut out);
        rest = b;
    }
    est.finish(&mut out);
    out
}

#[test]
fn a_plane_wave_by_hand_reads_back_its_bearing() {
    let (freq, offset) = (150.1e6, 25_000.0);
    for (m, n, side) in [(4usize, 1515u64, 0.44f64), (8, 800, 0.3)] {
        let r_m = side / (2.0 * (std::f64::consts::PI / m as f64).sin());
        for (i, alpha) in [10.0, 80.0, 135.0, 200.0, 275.0, 330.0].into_iter().enumerate() {
            let o = (i as u64 * 997) % (m as u64 * n);
            let rec = Recording {
                data_path: "by-hand".into(),
                datatype: Datatype::Cf32Le,
                sample_rate_hz: FS,
                center_freq_hz: freq - offset,
                tag_freq_hz: freq,
                start_us: 1_765_000_000_000_000,
                array: ArrayConfig { antennas: m, radius_m: r_m, dwell_samples: n, switch_offset_samples: o },
            };
            let samples = plane_wave(m, r_m, n, o, freq, offset, alpha, 600_000);
            let mut coh = CoherentEstimator::new(&rec, &CoherentConfig::default()).unwrap();
            let mut dop = DopplerEstimator::new(&rec, &DopplerConfig::default()).unwrap();
            for (name, est) in [("coherent", &mut coh as &mut dyn BearingEstimator), ("doppler", &mut dop)] {
                let b = bearings(est, samples.clone());
                let good: Vec<f64> = b.iter().filter(|b| b.confidence > 0.5).map(|b| b.bearing_deg).collect();
                assert!(good.len() >= 5, "{name} M {m} α {alpha}: {} confident of {}", good.len(), b.len());
                for g in &good {
                    let e = (g - alpha + 540.0).rem_euclid(360.0) - 180.0;
                    assert!(e.abs() < 1.0, "{name} M {m} α {alpha}° offset {o}: read {g:.2}°");
                }
            }
        }
    }
}

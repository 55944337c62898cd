//! The switch phase found from the signal: which sample starts a dwell.
//!
//! Input: a stretch of raw IQ (a chunk), the array's `M` antennas and dwell `N`, the
//! sample rate and the tag's offset from the centre frequency. Output: the switch offset
//! `o` in `[0, N)` (docs/reference.md: antenna `k = floor((n + o)/N) mod M`) and how clearly the
//! signal shows it.
//!
//! The identity used: mixed to 0 Hz, the tag's carrier is steady within a dwell and
//! steps at each switch by the phase difference between two antennas. With `A_s` the sum
//! of the `L` samples from `s` on and `B_s` the sum of the `L` before it (`L` = half a
//! dwell), `|A_s − B_s|²` is `L²·|g_{k+1} − g_k|²` (plus noise) where `s` starts a dwell and
//! falls off linearly, as `(L − δ)²`, `δ` samples away from it. Summed over every dwell of
//! the stretch at each position `s mod N`, the peak is the dwell start: a sharp (linear)
//! peak, where the half-dwell energy balance `Σ|h1 − h2|²` has a flat (quadratic)
//! minimum, and integrated over whole dwells, so it holds at low SNR (one sample at
//! 15 dB in 1 kHz from a second at 2 MS/s, M = 4, N = 1515). A switching transient that
//! settles over `τ` samples moves the peak later by about `τ` (the step's centre of
//! mass). The whole-dwell slip (which antenna comes first) cannot be seen this way: it
//! reads as a rotation by `360°/M`.

use crate::array::ArrayConfig;
use crate::iq::IqChunk;
use num_complex::Complex64;

/// The switch phase found in a stretch of signal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwitchPhase {
    /// Switch offset, samples, in `[0, N)`.
    pub offset_samples: u64,
    /// The peak's height over the level of a position far from any dwell start: ≫ 1 when
    /// the steps are clear, near 1 when there is no signal to see.
    pub contrast: f64,
    /// Rotations averaged.
    pub rotations: u64,
}

/// Finds the switch offset of `chunk` (see the module docs); `None` when the chunk holds
/// less than two rotations.
pub fn find_switch_phase(
    chunk: &IqChunk,
    array: &ArrayConfig,
    sample_rate_hz: f64,
    tag_offset_hz: f64,
) -> Option<SwitchPhase> {
    let mut steps = vec![0.0; array.dwell_samples as usize];
    let rotations = accumulate_steps(chunk, array, sample_rate_hz, tag_offset_hz, &mut steps);
    if rotations < 2 {
        return None;
    }
    Some(phase_from_steps(&steps, rotations))
}

/// Adds the step energies `|A_s − B_s|²` of `chunk` to `steps` (one per position `s mod
/// N`, `N` the dwell; see the module docs) and returns the whole rotations the chunk
/// held. Chunks are independent (each needs a dwell to fill its window, which a long
/// chunk hardly notices), so a stream's chunks can be summed in any order.
pub fn accumulate_steps(
    chunk: &IqChunk,
    array: &ArrayConfig,
    sample_rate_hz: f64,
    tag_offset_hz: f64,
    steps: &mut [f64],
) -> u64 {
    let n = array.dwell_samples as usize;
    let rot = array.rotation_samples() as usize;
    let len = chunk.len();
    if n == 0 || rot == 0 || steps.len() != n || len < n + 1 {
        return 0;
    }
    let t = steps;
    // T[s mod N] += |A_s − B_s|², with A and B running sums over a ring of 2L samples.
    let l = (n / 2).max(1);
    let mut ring = vec![Complex64::new(0.0, 0.0); 2 * l];
    let (mut a, mut b) = (Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0));
    let w = -std::f64::consts::TAU * tag_offset_hz / sample_rate_hz;
    let first = chunk.first_sample;
    // The mixer's phase from the sample's stream index (so chunks agree), set exactly
    // every 1024 samples.
    let step = Complex64::from_polar(1.0, w);
    let exact =
        |i: usize| Complex64::from_polar(1.0, (w * (first + i as u64) as f64).rem_euclid(std::f64::consts::TAU));
    // step^k for a block of 1024: each sample's mixer is its block's exact phase times
    // one of these, with no multiplication chained from sample to sample.
    let mut table = [Complex64::new(1.0, 0.0); 1024];
    for k in 1..1024 {
        table[k] = table[k - 1] * step;
    }
    let mut block = exact(0);
    // Ring slots and the position s mod N advance by one a sample: counters that wrap,
    // not divisions, in the per-sample loop.
    let (ring_len, mut slot, mut half) = (2 * l, 0usize, l);
    let mut pos = ((first + 1) % n as u64 + n as u64 - (l % n) as u64) as usize % n;
    for i in 0..len {
        if i.is_multiple_of(1024) {
            block = exact(i);
        }
        let (re, im) = chunk.data.get(i);
        let x = Complex64::new(re as f64, im as f64) * (block * table[i % 1024]);
        // ring[i mod 2L] holds x_i; B covers [i−2L+1, i−L], A covers [i−L+1, i].
        let leaving_a = ring[half]; // x_{i−L}: from A into B
        let leaving_b = ring[slot]; // x_{i−2L}: out of B
        a += x - leaving_a;
        b += leaving_a - leaving_b;
        ring[slot] = x;
        if i + 1 >= ring_len {
            // The window's split point s = i − L + 1 is a candidate dwell start.
            t[pos] += (a - b).norm_sqr();
        }
        slot += 1;
        if slot == ring_len {
            slot = 0;
        }
        half += 1;
        if half == ring_len {
            half = 0;
        }
        pos += 1;
        if pos == n {
            pos = 0;
        }
    }
    (len / rot) as u64
}

/// The switch phase from summed step energies (see [`accumulate_steps`]) over
/// `rotations` rotations.
pub fn phase_from_steps(t: &[f64], rotations: u64) -> SwitchPhase {
    let n = t.len().max(1);
    let median = |mut v: Vec<f64>| {
        v.sort_by(|a, b| a.total_cmp(b));
        v[v.len() / 2]
    };
    let (p, peak) = t.iter().enumerate().fold((0, f64::NEG_INFINITY), |m, (i, &v)| if v > m.1 { (i, v) } else { m });
    if t.is_empty() || !peak.is_finite() || peak <= 0.0 {
        return SwitchPhase { offset_samples: 0, contrast: 0.0, rotations };
    }
    // Contrast: the peak over the level half a dwell away (where the windows straddle no
    // step and hold noise alone), both per position.
    let floor = median(t.to_vec()).min(t[(p + n / 2) % n]).max(1e-300);
    // (The highest position is the step's location in the increments T(s+1) − T(s), whose
    // noise is independent from one position to the next; a fit of T's whole shape is
    // not better, because T's noise is correlated over the windows' overlap.)
    // A dwell starts where (s + o) mod N = 0.
    SwitchPhase { offset_samples: ((n - p) % n) as u64, contrast: peak / floor, rotations }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::iq::{IqData, StreamClock};

    /// An independent generator: a tone at `f` Hz whose phase steps by the plane-wave
    /// pattern at each dwell, with white noise; returns interleaved f32.
    fn switched_tone(array: &ArrayConfig, fs: f64, f: f64, snr_lin: f64, len: usize, seed: u64) -> Vec<f32> {
        let mut s = seed | 1;
        let mut uni = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let sd = (0.5 / snr_lin).sqrt();
        let mut out = Vec::with_capacity(2 * len);
        for i in 0..len {
            let k = array.dwell_of(i as u64) % array.antennas as u64;
            let beta = array.antenna_angle(k as usize);
            let ph = std::f64::consts::TAU * f * i as f64 / fs + 1.2 * (0.7 - beta).cos();
            // Box–Muller noise.
            let (u1, u2) = (uni().max(1e-300), uni());
            let r = (-2.0 * u1.ln()).sqrt() * sd;
            let (nr, ni) = (r * (std::f64::consts::TAU * u2).cos(), r * (std::f64::consts::TAU * u2).sin());
            out.push((ph.cos() + nr) as f32);
            out.push((ph.sin() + ni) as f32);
        }
        out
    }

    #[test]
    fn finds_every_offset_exactly() {
        let fs = 2e6;
        for (m, n) in [(4usize, 1515u64), (8, 250), (3, 500)] {
            for (j, off) in [0u64, 1, 15, n - 1, 3 * n - 2].into_iter().enumerate() {
                let array = ArrayConfig { antennas: m, radius_m: 0.3, dwell_samples: n, switch_offset_samples: off };
                let len = 800_000; // 0.4 s
                let x = switched_tone(&array, fs, 1.0e5, 0.5, len, 7 + j as u64);
                let chunk = IqChunk {
                    first_sample: 0,
                    clock: StreamClock { start_us: 0, sample_rate_hz: fs },
                    data: IqData::Cf32(x),
                    flagged: vec![],
                };
                let sp = find_switch_phase(&chunk, &array, fs, 1.0e5).unwrap();
                assert_eq!(sp.offset_samples, off % n, "M={m} N={n} offset {off}: {sp:?}");
                assert!(sp.contrast > 3.0, "{sp:?}");
                // A chunk later in the stream gives the same offset.
                if j == 2 {
                    let (_, later) = chunk.split(12_345);
                    assert_eq!(find_switch_phase(&later, &array, fs, 1.0e5).unwrap().offset_samples, off % n);
                }
            }
        }
    }

    #[test]
    fn noise_alone_has_no_contrast() {
        let fs = 2e6;
        let array = ArrayConfig { antennas: 4, radius_m: 0.3, dwell_samples: 500, switch_offset_samples: 0 };
        let x = switched_tone(&array, fs, 1e5, 1e-9, 200_000, 3);
        let chunk = IqChunk {
            first_sample: 0,
            clock: StreamClock { start_us: 0, sample_rate_hz: fs },
            data: IqData::Cf32(x),
            flagged: vec![],
        };
        let sp = find_switch_phase(&chunk, &array, fs, 1e5).unwrap();
        assert!(sp.contrast < 1.5, "{sp:?}");
        assert!(find_switch_phase(&chunk.split(3000).0, &array, fs, 1e5).is_none());
    }
}

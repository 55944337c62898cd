//! Fast approximations for per-sample loops where a libm call would dominate.

use std::f32::consts::{FRAC_PI_2, PI};

/// `atan2(y, x)` in radians, `(−π, π]`, to within 1e-5 rad (the FM demodulator's phase
/// step: far below any phase noise it sees). Octant reduction to `t = min/max ∈ [0, 1]`,
/// then an odd degree-11 minimax polynomial for `atan t`. `atan2(0, 0) = 0`; NaN in, NaN out.
#[inline]
pub fn atan2_f32(y: f32, x: f32) -> f32 {
    const A: [f32; 6] = [0.999_977_26, -0.332_623_47, 0.193_543_46, -0.116_432_87, 0.052_653_32, -0.011_721_2];
    let (ax, ay) = (x.abs(), y.abs());
    if ax.is_nan() || ay.is_nan() {
        return f32::NAN;
    }
    let (mn, mx) = (ax.min(ay), ax.max(ay));
    if mx == 0.0 {
        return 0.0;
    }
    let t = mn / mx;
    let t2 = t * t;
    let mut r = t * (A[0] + t2 * (A[1] + t2 * (A[2] + t2 * (A[3] + t2 * (A[4] + t2 * A[5])))));
    if ay > ax {
        r = FRAC_PI_2 - r;
    }
    if x < 0.0 {
        r = PI - r;
    }
    if y < 0.0 { -r } else { r }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atan2_is_within_1e_5_everywhere() {
        let mut worst = 0.0f64;
        for k in 0..20_000 {
            let a = -std::f64::consts::PI + std::f64::consts::TAU * k as f64 / 20_000.0;
            for r in [1e-30f64, 1e-3, 1.0, 7.5, 1e20] {
                let (y, x) = ((r * a.sin()) as f32, (r * a.cos()) as f32);
                let want = (y as f64).atan2(x as f64);
                let got = atan2_f32(y, x) as f64;
                let d = (got - want + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
                worst = worst.max(d.abs());
            }
        }
        assert!(worst < 1e-5, "{worst}");
        assert_eq!(atan2_f32(0.0, 0.0), 0.0);
        assert!(atan2_f32(f32::NAN, 1.0).is_nan());
        assert!((atan2_f32(0.0, -1.0) - PI).abs() < 1e-6);
    }
}

//! Angle conventions and every angle wrap in the project.
//!
//! Bearings are degrees in `[0, 360)`, clockwise from the array's forward axis; inside
//! the library angles are radians. Differences between angles are wrapped to `(-π, π]`.

use std::f64::consts::{PI, TAU};

/// Wraps radians to `[0, 2π)`.
pub fn wrap_2pi(x: f64) -> f64 {
    let y = x.rem_euclid(TAU);
    if y >= TAU { 0.0 } else { y }
}

/// Wraps radians to `(-π, π]`.
pub fn wrap_pi(x: f64) -> f64 {
    let y = wrap_2pi(x);
    if y > PI { y - TAU } else { y }
}

/// Wraps degrees to `[0, 360)`.
pub fn wrap_360(x: f64) -> f64 {
    let y = x.rem_euclid(360.0);
    if y >= 360.0 { 0.0 } else { y }
}

/// Wraps degrees to `(-180, 180]`.
pub fn wrap_180(x: f64) -> f64 {
    let y = wrap_360(x);
    if y > 180.0 { y - 360.0 } else { y }
}

/// Signed difference `a − b` of two bearings in degrees, wrapped to `(-180, 180]`.
pub fn diff_deg(a: f64, b: f64) -> f64 {
    wrap_180(a - b)
}

/// Circular mean of angles in degrees, in `[0, 360)`; `None` for an empty or balanced set.
pub fn circular_mean_deg(angles: impl IntoIterator<Item = f64>) -> Option<f64> {
    let (mut s, mut c, mut n) = (0.0, 0.0, 0usize);
    for a in angles {
        let r = a.to_radians();
        s += r.sin();
        c += r.cos();
        n += 1;
    }
    if n == 0 || (s * s + c * c).sqrt() < 1e-9 * n as f64 {
        return None;
    }
    Some(wrap_360(s.atan2(c).to_degrees()))
}

/// Weighted circular median of `(angle in degrees, weight ≥ 0)` pairs, in `[0, 360)`: the
/// angle that minimises the weighted sum of arc distances to them. The minimum is taken
/// at one of the angles themselves (the sum is piecewise linear in between), so each is
/// tried: O(n²), for the short sets of a live summary (a second of bearings). Unlike the
/// mean, a minority of wild angles cannot move it far: it stays inside the majority.
/// `None` when there is no angle of positive weight (non-finite pairs are skipped).
pub fn weighted_circular_median_deg(pairs: &[(f64, f64)]) -> Option<f64> {
    let ok = |&&(a, w): &&(f64, f64)| a.is_finite() && w.is_finite() && w > 0.0;
    let cost = |m: f64| -> f64 { pairs.iter().filter(ok).map(|&(a, w)| w * diff_deg(a, m).abs()).sum() };
    pairs.iter().filter(ok).map(|&(a, _)| (wrap_360(a), cost(a))).min_by(|x, y| x.1.total_cmp(&y.1)).map(|(a, _)| a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wraps() {
        assert_eq!(wrap_360(-10.0), 350.0);
        assert_eq!(wrap_360(720.0), 0.0);
        assert_eq!(wrap_180(190.0), -170.0);
        assert_eq!(wrap_180(-180.0), 180.0);
        assert!((wrap_pi(3.0 * PI) - PI).abs() < 1e-12);
        assert!((diff_deg(1.0, 359.0) - 2.0).abs() < 1e-12);
        assert!(wrap_360(-1e-18) < 360.0);
    }

    #[test]
    fn circular_mean() {
        let m = circular_mean_deg([350.0, 10.0]).unwrap();
        assert!(diff_deg(m, 0.0).abs() < 1e-9);
        assert!(circular_mean_deg([0.0, 180.0]).is_none());
        assert!(circular_mean_deg([]).is_none());
    }

    /// A median across north, a minority of wild angles that leave it inside the
    /// majority (where the mean is dragged off), the weights, and the empty cases.
    #[test]
    fn weighted_circular_median() {
        let m = weighted_circular_median_deg(&[(355.0, 1.0), (2.0, 1.0), (5.0, 1.0)]).unwrap();
        assert!(diff_deg(m, 2.0).abs() < 1e-9, "{m}");
        let mut v: Vec<(f64, f64)> = (0..19).map(|i| (108.0 + 0.2 * i as f64, 1.0)).collect();
        v.push((334.0, 1.0));
        v.push((250.0, 1.0));
        let m = weighted_circular_median_deg(&v).unwrap();
        assert!((108.0..=111.8).contains(&m), "{m}");
        // The weight decides: a heavy angle wins over two light ones.
        let m = weighted_circular_median_deg(&[(10.0, 5.0), (200.0, 1.0), (210.0, 1.0)]).unwrap();
        assert_eq!(m, 10.0);
        assert!(weighted_circular_median_deg(&[]).is_none());
        assert!(weighted_circular_median_deg(&[(10.0, 0.0), (f64::NAN, 1.0)]).is_none());
    }
}

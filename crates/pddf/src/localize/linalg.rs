//! The small linear algebra of the localizer, shared by the batch fit ([`super::batch`])
//! and the particle filter's MH kernel ([`super::mh`]): the Fisher information of
//! bearings about a state (E, N, b), the inverse and Cholesky factor of a 3×3 matrix, and
//! the inverse of a small n×n one (the series fit, the platforms' alignment).
//!
//! State order everywhere: east (m), north (m), heading offset b (radians).

/// Adds one bearing's Fisher information about (E, N, b), evaluated at `at`, to `h`: a
/// bearing taken from `(pe, pn)` with information `info` (1/σ², rad⁻², already tempered
/// if it should be). Its gradient is `(−ΔN/d², ΔE/d², 1)`; a state on the platform itself
/// is held 1 mm away.
#[inline]
pub fn add_bearing_info(h: &mut [[f64; 3]; 3], at: [f64; 2], pe: f64, pn: f64, info: f64) {
    let (de, dn) = (at[0] - pe, at[1] - pn);
    let d2 = (de * de + dn * dn).max(1e-6);
    let g = [-dn / d2, de / d2, 1.0];
    for a in 0..3 {
        for b in 0..3 {
            h[a][b] += info * g[a] * g[b];
        }
    }
}

/// Closes an information matrix over (E, N, b) on the heading offset: its Gaussian prior
/// of 1-σ `sd_rad` when the offset is estimated, or, when it is not (`None`), a unit
/// diagonal with the offset's cross terms cleared, so the matrix stays invertible and its
/// inverse's (E, N) block is that of position alone.
pub fn close_heading(h: &mut [[f64; 3]; 3], sd_rad: Option<f64>) {
    match sd_rad {
        Some(sd) => h[2][2] += 1.0 / (sd * sd),
        None => {
            h[2] = [0.0, 0.0, 1.0];
            h[0][2] = 0.0;
            h[1][2] = 0.0;
        }
    }
}

/// Inverse of a symmetric 3×3 matrix (`None` when singular).
pub fn inv3(m: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let c = |r: usize, k: usize| {
        let (r1, r2) = ((r + 1) % 3, (r + 2) % 3);
        let (k1, k2) = ((k + 1) % 3, (k + 2) % 3);
        m[r1][k1] * m[r2][k2] - m[r1][k2] * m[r2][k1]
    };
    let det = m[0][0] * c(0, 0) + m[0][1] * c(0, 1) + m[0][2] * c(0, 2);
    if !det.is_finite() || det.abs() < 1e-300 {
        return None;
    }
    let mut out = [[0.0; 3]; 3];
    for (r, row) in out.iter_mut().enumerate() {
        for (k, v) in row.iter_mut().enumerate() {
            *v = c(k, r) / det;
        }
    }
    Some(out)
}

/// The inverse of a small symmetric positive-definite matrix (Gauss–Jordan with partial
/// pivoting), or `None` when it is singular.
pub fn invert(m: &[Vec<f64>]) -> Option<Vec<Vec<f64>>> {
    let n = m.len();
    let mut a: Vec<Vec<f64>> = m.to_vec();
    let mut inv: Vec<Vec<f64>> = (0..n).map(|i| (0..n).map(|j| (i == j) as u8 as f64).collect()).collect();
    for col in 0..n {
        let piv = (col..n).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col].abs() <= 1e-300 || a[piv][col].is_nan() {
            return None;
        }
        a.swap(col, piv);
        inv.swap(col, piv);
        let d = a[col][col];
        for j in 0..n {
            a[col][j] /= d;
            inv[col][j] /= d;
        }
        for i in 0..n {
            if i != col {
                let f = a[i][col];
                for j in 0..n {
                    a[i][j] -= f * a[col][j];
                    inv[i][j] -= f * inv[col][j];
                }
            }
        }
    }
    Some(inv)
}

/// Lower Cholesky factor of the leading `d×d` block (jittered when not positive definite).
pub fn cholesky3(c: &[[f64; 3]; 3], d: usize) -> [[f64; 3]; 3] {
    let mut l = [[0.0; 3]; 3];
    for i in 0..d {
        for j in 0..=i {
            let mut s = c[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            if i == j {
                l[i][i] = s.max(1e-12 * (1.0 + c[i][i].abs())).sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    l
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_and_cholesky_of_a_covariance() {
        let m = [[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]];
        let inv = inv3(&m).unwrap();
        for r in 0..3 {
            for c in 0..3 {
                let v: f64 = (0..3).map(|k| m[r][k] * inv[k][c]).sum();
                assert!((v - if r == c { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
        let l = cholesky3(&m, 3);
        for r in 0..3 {
            for c in 0..3 {
                let v: f64 = (0..3).map(|k| l[r][k] * l[c][k]).sum();
                assert!((v - m[r][c]).abs() < 1e-12);
            }
        }
        assert!(inv3(&[[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 1.0]]).is_none());
    }

    /// One bearing from due south of a state 100 m away: it fixes east (across the
    /// ray) at 1/d² per rad⁻², and says nothing of north (along it).
    #[test]
    fn a_bearing_informs_across_its_ray() {
        let mut h = [[0.0; 3]; 3];
        add_bearing_info(&mut h, [0.0, 100.0], 0.0, 0.0, 1.0);
        assert!((h[0][0] - 1e-4).abs() < 1e-15 && h[1][1].abs() < 1e-15 && (h[2][2] - 1.0).abs() < 1e-15);
        assert!((h[0][2] + 0.01).abs() < 1e-15);
        close_heading(&mut h, None);
        assert_eq!(h[2], [0.0, 0.0, 1.0]);
        assert_eq!(h[0][2], 0.0);
    }
}

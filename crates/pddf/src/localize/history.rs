//! The pooled history of past windows: what the MH kernel's target ([`super::model::Target`])
//! remembers of the bearings already fused, in bounded memory.
//!
//! A run of an hour at hundreds of windows a second cannot keep every window in the
//! target. Windows taken from nearly the same place say nearly the same thing about the
//! tag, so they are pooled over short stretches of the platform's path; the stretch
//! doubles whenever the groups exceed their limit, so the groups stay short against the
//! range to the tag.

use super::likelihood::VonMisesMixture;
use super::observe::Window;

/// Past windows for the MH target, pooled into groups over short stretches of the path.
///
/// Windows whose platform positions lie within `merge_m` of a group's first window join
/// it (information-weighted mean direction, information summed); when the groups exceed
/// the limit, `merge_m` doubles and neighbours are merged, so a long run keeps a bounded
/// history whose groups are short against the range to the tag.
#[derive(Debug, Clone, Default)]
pub struct History {
    /// The groups.
    pub groups: Vec<Group>,
    merge_m: f64,
}

/// One group of past windows.
#[derive(Debug, Clone, Copy)]
pub struct Group {
    /// Platform east (information-weighted), m.
    pub e: f64,
    /// Platform north, m.
    pub n: f64,
    /// Sine and cosine of the group's pooled world azimuth.
    pub sz: f64,
    /// See `sz`.
    pub cz: f64,
    s_sum: f64,
    c_sum: f64,
    /// Summed information, rad⁻².
    pub info: f64,
    e_sum: f64,
    n_sum: f64,
    e0: f64,
    n0: f64,
    outlier: f64,
    windows: i32,
    /// The group's likelihood (σ = 1/√info; outlier share εᵏ for k windows).
    pub lik: VonMisesMixture,
    /// Information-weighted time, UNIX µs.
    pub t_us: f64,
    t_sum: f64,
    /// The platform of its windows.
    platform: u16,
}

impl Group {
    fn new(win: &Window, sigma: f64, outlier: f64) -> Group {
        let info = 1.0 / (sigma * sigma);
        let (s, c) = win.z_rad.sin_cos();
        let mut g = Group {
            e: win.east_m,
            n: win.north_m,
            sz: s,
            cz: c,
            s_sum: info * s,
            c_sum: info * c,
            info,
            e_sum: info * win.east_m,
            n_sum: info * win.north_m,
            e0: win.east_m,
            n0: win.north_m,
            outlier,
            windows: 1,
            lik: VonMisesMixture::new(sigma, outlier),
            t_us: win.t_us as f64,
            t_sum: info * win.t_us as f64,
            platform: win.platform,
        };
        g.refresh();
        g
    }

    fn absorb(&mut self, o: &Group) {
        self.s_sum += o.s_sum;
        self.c_sum += o.c_sum;
        self.info += o.info;
        self.e_sum += o.e_sum;
        self.n_sum += o.n_sum;
        self.t_sum += o.t_sum;
        self.windows += o.windows;
        self.refresh();
    }

    fn refresh(&mut self) {
        let z = self.s_sum.atan2(self.c_sum);
        (self.sz, self.cz) = z.sin_cos();
        self.e = self.e_sum / self.info;
        self.n = self.n_sum / self.info;
        self.t_us = self.t_sum / self.info;
        // k windows are all wild together with probability εᵏ, not ε: a group of many
        // cannot shrug off a particle far from all of them as one outlier.
        self.lik = VonMisesMixture::new(1.0 / self.info.sqrt(), self.outlier.powi(self.windows));
    }
}

/// How far back a window looks for the latest group of its own platform: windows of
/// several platforms interleave in time, and each platform's stretch of path is pooled
/// on its own.
const PLATFORM_LOOKBACK: usize = 32;

/// `g` into the latest group of its platform (among the last [`PLATFORM_LOOKBACK`]) when
/// it starts within `merge_m` of that group's start, else as a new group. With one
/// platform the latest group is the last one.
fn merge_or_push(groups: &mut Vec<Group>, g: Group, merge_m: f64) {
    let latest = groups.iter_mut().rev().take(PLATFORM_LOOKBACK).find(|x| x.platform == g.platform);
    match latest {
        Some(last) if (g.e0 - last.e0).hypot(g.n0 - last.n0) < merge_m => last.absorb(&g),
        _ => groups.push(g),
    }
}

impl History {
    /// Adds one window of total σ `sigma` (radians) and outlier share `outlier`, keeping
    /// at most `max_groups` groups.
    pub fn push(&mut self, win: &Window, sigma: f64, outlier: f64, max_groups: usize) {
        if self.merge_m == 0.0 {
            self.merge_m = 2.0;
        }
        let g = Group::new(win, sigma, outlier);
        merge_or_push(&mut self.groups, g, self.merge_m);
        while self.groups.len() > max_groups.max(2) {
            self.merge_m *= 2.0;
            let old = std::mem::take(&mut self.groups);
            for g in old {
                merge_or_push(&mut self.groups, g, self.merge_m);
            }
        }
    }

    /// The groups aged for a tag on a random walk of speed scale `q` (m/√s) into `out`,
    /// at time `t_us` seen from the cloud's mean `m`: each group's σ² grows by `q²τ/d²`
    /// (τ since the group, d its range from `m`), the walk's spread seen from where the
    /// group's bearings were taken. `out` is left empty for `q ≤ 0` (nothing to age).
    pub fn aged_into(&self, t_us: i64, m: [f64; 3], q: f64, out: &mut Vec<Group>) {
        out.clear();
        if q <= 0.0 {
            return;
        }
        for g in &self.groups {
            let tau = ((t_us as f64 - g.t_us) * 1e-6).max(0.0);
            let d2 = ((m[0] - g.e).powi(2) + (m[1] - g.n).powi(2)).max(1.0);
            let var = 1.0 / g.info + q * q * tau / d2;
            let mut a = *g;
            a.info = 1.0 / var;
            a.lik = VonMisesMixture::new(var.sqrt(), g.lik.outlier);
            out.push(a);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn win(k: i64, e: f64, z: f64) -> Window {
        Window {
            t_us: k * 1_000_000,
            east_m: e,
            north_m: 0.0,
            z_rad: z,
            sigma_rad: 0.01,
            n: 1,
            confidence: 1.0,
            platform: 0,
        }
    }

    /// Windows a metre apart pool two to a group; past the limit the stretch doubles and
    /// the information is kept whole.
    #[test]
    fn groups_pool_nearby_windows_and_keep_their_information() {
        let mut h = History::default();
        for k in 0..400 {
            h.push(&win(k, k as f64, 0.3), 0.01, 0.02, 16);
        }
        assert!(h.groups.len() <= 16 && h.groups.len() >= 8, "{}", h.groups.len());
        let info: f64 = h.groups.iter().map(|g| g.info).sum();
        assert!((info - 400.0 / 1e-4).abs() < 1e-6 * info);
        for g in &h.groups {
            assert!((g.sz.atan2(g.cz) - 0.3).abs() < 1e-12);
        }
        // Aged for a walk, every group's information falls, the older ones' more.
        let mut aged = Vec::new();
        h.aged_into(400_000_000, [200.0, 100.0, 0.0], 0.5, &mut aged);
        assert_eq!(aged.len(), h.groups.len());
        assert!(aged.iter().zip(&h.groups).all(|(a, g)| a.info < g.info));
        assert!(aged[0].info / h.groups[0].info < aged[aged.len() - 1].info / h.groups[h.groups.len() - 1].info);
        h.aged_into(400_000_000, [200.0, 100.0, 0.0], 0.0, &mut aged);
        assert!(aged.is_empty());
    }
}

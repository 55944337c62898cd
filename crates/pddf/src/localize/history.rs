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
///
/// Its likelihood is the product of its windows' mixtures, taken at the two ends where
/// all its windows are good or all wild: a von Mises of the κ-weighted resultant `R`
/// about the pooled direction, whose peak is the product of the windows' peaks there
/// (each window's peak, less `Σκ − R` for their spread about the pooled direction),
/// above a floor that is the product of their outlier shares. A state off the group by
/// δ then loses `min(Rδ²/2, Σ(ln peak − ln ε))`, as its windows would have lost between
/// them; a group normalised as one window's density would hold its floor only one
/// window's depth below the peak, and leave the MH target flatter than the windows.
#[derive(Debug, Clone, Copy)]
pub struct Group {
    /// Platform east (information-weighted), m.
    pub e: f64,
    /// Platform north, m.
    pub n: f64,
    /// Sine and cosine of the group's pooled (κ-weighted) world azimuth.
    pub sz: f64,
    /// See `sz`.
    pub cz: f64,
    /// Σκ·sin z and Σκ·cos z over the windows.
    ks_sum: f64,
    kc_sum: f64,
    /// Σκ.
    k_sum: f64,
    /// Σ ln peak of the windows' mixtures.
    lp_sum: f64,
    /// Σ ln ε.
    ln_eps_sum: f64,
    /// Summed information, rad⁻².
    pub info: f64,
    e_sum: f64,
    n_sum: f64,
    e0: f64,
    n0: f64,
    windows: i32,
    /// The group's likelihood ([`VonMisesMixture::pooled`]).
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
        let one = VonMisesMixture::new(sigma, outlier);
        let (kappa, log_peak, ln_eps) = one.parts();
        let (s, c) = win.z_rad.sin_cos();
        let mut g = Group {
            e: win.east_m,
            n: win.north_m,
            sz: s,
            cz: c,
            ks_sum: kappa * s,
            kc_sum: kappa * c,
            k_sum: kappa,
            lp_sum: log_peak,
            ln_eps_sum: ln_eps,
            info,
            e_sum: info * win.east_m,
            n_sum: info * win.north_m,
            e0: win.east_m,
            n0: win.north_m,
            windows: 1,
            lik: one,
            t_us: win.t_us as f64,
            t_sum: info * win.t_us as f64,
            platform: win.platform,
        };
        g.refresh();
        g
    }

    fn absorb(&mut self, o: &Group) {
        self.ks_sum += o.ks_sum;
        self.kc_sum += o.kc_sum;
        self.k_sum += o.k_sum;
        self.lp_sum += o.lp_sum;
        self.ln_eps_sum += o.ln_eps_sum;
        self.info += o.info;
        self.e_sum += o.e_sum;
        self.n_sum += o.n_sum;
        self.t_sum += o.t_sum;
        self.windows += o.windows;
        self.refresh();
    }

    fn refresh(&mut self) {
        let r = self.ks_sum.hypot(self.kc_sum);
        if r > 0.0 {
            (self.sz, self.cz) = (self.ks_sum / r, self.kc_sum / r);
        }
        self.e = self.e_sum / self.info;
        self.n = self.n_sum / self.info;
        self.t_us = self.t_sum / self.info;
        // k windows are all wild together with probability εᵏ, not ε: a group of many
        // cannot shrug off a particle far from all of them as one outlier.
        self.lik = VonMisesMixture::pooled(r, self.lp_sum - (self.k_sum - r), self.ln_eps_sum);
    }

    /// The group's likelihood for a tag that has walked since: its windows' bearings
    /// share one unknown offset of variance `extra` rad² (the walk's spread seen from the
    /// group), and integrating it out of their product narrows the resultant by
    /// `f = 1/(1 + R·extra)` and lowers the peak by `½ ln f`; the floor, every window
    /// wild, is unchanged.
    fn aged_lik(&self, extra: f64) -> VonMisesMixture {
        let (r, log_peak, ln_eps) = self.lik.parts();
        let f = 1.0 / (1.0 + r * extra);
        VonMisesMixture::pooled(r * f, log_peak + 0.5 * f.ln(), ln_eps)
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
            let extra = q * q * tau / d2;
            let mut a = *g;
            a.info = 1.0 / (1.0 / g.info + extra);
            a.lik = g.aged_lik(extra);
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

    /// A group's likelihood is its windows' product at both ends: at and a σ from the
    /// pooled direction (every window good) and far from it (every window wild); aged
    /// for a walk, its κ narrows by f and its peak falls by ½ ln f.
    #[test]
    fn a_group_is_the_product_of_its_windows() {
        use super::super::weights::vm_ln;
        let mut h = History::default();
        let zs = [0.300, 0.302, 0.299, 0.301, 0.298];
        for (k, &z) in zs.iter().enumerate() {
            h.push(&Window { east_m: 0.1 * k as f64, ..win(k as i64, 0.0, z) }, 0.01, 0.02, 16);
        }
        assert_eq!(h.groups.len(), 1);
        let g = h.groups[0];
        let product = |e: f64, n: f64| -> f64 {
            zs.iter()
                .enumerate()
                .map(|(k, &z)| {
                    let (sz, cz) = z.sin_cos();
                    vm_ln(&VonMisesMixture::new(0.01, 0.02), sz, cz, 0.1 * k as f64, 0.0, e, n, 1.0, 0.0)
                })
                .sum()
        };
        let pooled = |e: f64, n: f64| vm_ln(&g.lik, g.sz, g.cz, g.e, g.n, e, n, 1.0, 0.0);
        let at = |a: f64, d: f64| (g.e + d * a.sin(), g.n + d * a.cos());
        for (a, tol) in [(0.3, 0.05), (0.31, 0.05), (1.9, 1e-9), (-2.0, 1e-9)] {
            let (e, n) = at(a, 500.0);
            assert!((pooled(e, n) - product(e, n)).abs() < tol, "at {a}: {} against {}", pooled(e, n), product(e, n));
        }
        // The floor is every window wild: 5 ln 0.02.
        let (e, n) = at(1.9, 500.0);
        assert!((pooled(e, n) - 5.0 * 0.02f64.ln()).abs() < 1e-9);
        let aged = g.aged_lik(1e-4);
        let f = 1.0 / (1.0 + g.lik.kappa * 1e-4);
        assert!((aged.kappa / g.lik.kappa - f).abs() < 1e-12);
        assert!((aged.parts().1 - (g.lik.parts().1 + 0.5 * f.ln())).abs() < 1e-12);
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

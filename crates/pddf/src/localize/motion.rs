//! Particles and the target motion models that move them between observations.
//!
//! The state of one particle is the tag's position `(E, N)` in metres in the local
//! frame, the array's heading offset `b` in radians (the angle from the heading the track
//! gives to the array's true forward axis), and, for the paper's model only, the tag's
//! velocity `(vE, vN)` in m/s. The models:
//! - [`Stationary`]: the tag does not move (a resting or denning animal, a test beacon).
//! - [`RandomWalk`]: Brownian motion of the position with speed scale `q`:
//!   `ΔE, ΔN ~ N(0, q²·Δt)`, so the tag strays `q·√t` metres in `t` seconds
//!   (q = 0.1 m/√s: ~6 m in an hour… of steady wandering).
//! - [`PaperBrownian`]: the paper's model (section III-C): "the target is assumed to be
//!   moving in a random direction at a random speed at each time step", `U_n ~ N(0, 25)`
//!   per axis drawn afresh each step, `S_n = S_{n−1} + U_n·Δt + Z`, `Z ~ N(0, 0.5·Δt)`.
//!   Read literally, its equation `U_n = U_{n−1} + Q` accumulates velocity without bound
//!   (σ ≈ 55 m/s after two minutes) and the cloud flies apart; the paper's reported
//!   errors fit the fresh-velocity reading, which is the one implemented.

use super::NoiseModel;
use super::normals::Normals;
use super::observe::Window;

/// Particles as columns.
#[derive(Debug, Clone, Default)]
pub struct Particles {
    /// Tag east, m.
    pub e: Vec<f64>,
    /// Tag north, m.
    pub n: Vec<f64>,
    /// Heading offset, radians.
    pub b: Vec<f64>,
    /// cos b.
    pub cb: Vec<f64>,
    /// sin b.
    pub sb: Vec<f64>,
    /// Tag velocity east, m/s (paper model only; empty otherwise).
    pub ve: Vec<f64>,
    /// Tag velocity north, m/s (paper model only; empty otherwise).
    pub vn: Vec<f64>,
}

impl Particles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.e.len()
    }

    /// Particle `i` set to the state `x` (east, north, heading offset), its offset's
    /// sine and cosine with it.
    pub fn set(&mut self, i: usize, x: [f64; 3]) {
        (self.e[i], self.n[i], self.b[i]) = (x[0], x[1], x[2]);
        (self.sb[i], self.cb[i]) = x[2].sin_cos();
    }

    /// No particle.
    pub fn is_empty(&self) -> bool {
        self.e.is_empty()
    }

    /// Recomputes the cached cos/sin of the heading offsets.
    pub fn refresh_trig(&mut self) {
        self.cb.clear();
        self.sb.clear();
        for &b in &self.b {
            let (s, c) = b.sin_cos();
            self.cb.push(c);
            self.sb.push(s);
        }
    }

    /// Replaces the particles by the ones at `idx` (a resampling), using `scratch`.
    pub fn gather(&mut self, idx: &[usize], scratch: &mut Vec<f64>) {
        fn g(v: &mut Vec<f64>, idx: &[usize], s: &mut Vec<f64>) {
            if v.is_empty() {
                return;
            }
            s.clear();
            s.extend(idx.iter().map(|&i| v[i]));
            std::mem::swap(v, s);
        }
        g(&mut self.e, idx, scratch);
        g(&mut self.n, idx, scratch);
        g(&mut self.b, idx, scratch);
        g(&mut self.cb, idx, scratch);
        g(&mut self.sb, idx, scratch);
        g(&mut self.ve, idx, scratch);
        g(&mut self.vn, idx, scratch);
    }
}

/// How the tag moves between two observations `dt_s` apart.
pub trait MotionModel: Send + Sync {
    /// Moves every particle forward by `dt_s` seconds, drawing from `g`.
    fn propagate(&self, p: &mut Particles, dt_s: f64, g: &mut Normals);
    /// A short name for messages.
    fn name(&self) -> String;
}

/// The random number generator of the filter (seeded; reproducible across platforms).
pub type FilterRng = rand_xoshiro::Xoshiro256PlusPlus;

/// The tag does not move.
#[derive(Debug, Clone, Copy, Default)]
pub struct Stationary;

impl MotionModel for Stationary {
    fn propagate(&self, _: &mut Particles, _: f64, _: &mut Normals) {}
    fn name(&self) -> String {
        "stationary".into()
    }
}

/// Brownian motion of the position with speed scale `speed_mps` (m/√s).
#[derive(Debug, Clone, Copy)]
pub struct RandomWalk {
    /// Speed scale q, m/√s.
    pub speed_mps: f64,
}

impl MotionModel for RandomWalk {
    fn propagate(&self, p: &mut Particles, dt_s: f64, g: &mut Normals) {
        let s = self.speed_mps * dt_s.max(0.0).sqrt();
        g.add_pairs(&mut p.e, &mut p.n, s, s);
    }
    fn name(&self) -> String {
        format!("random walk ({} m/√s)", self.speed_mps)
    }
}

/// The paper's velocity random walk (variances per second: 25 for velocity, 0.5 for position).
#[derive(Debug, Clone, Copy)]
pub struct PaperBrownian {
    /// Velocity variance per second, (m/s)².
    pub velocity_var: f64,
    /// Position variance per second, m².
    pub position_var: f64,
}

impl Default for PaperBrownian {
    fn default() -> Self {
        PaperBrownian { velocity_var: 25.0, position_var: 0.5 }
    }
}

impl MotionModel for PaperBrownian {
    fn propagate(&self, p: &mut Particles, dt_s: f64, g: &mut Normals) {
        let dt = dt_s.max(0.0);
        let (sv, sp) = ((self.velocity_var * dt).sqrt(), (self.position_var * dt).sqrt());
        if p.ve.len() != p.len() {
            p.ve = vec![0.0; p.len()];
            p.vn = vec![0.0; p.len()];
        }
        // A fresh velocity each step (see the module), then the position noise.
        let sv = sv / dt.sqrt().max(1e-9);
        g.fill_pairs(&mut p.ve, &mut p.vn);
        for i in 0..p.len() {
            p.ve[i] *= sv;
            p.vn[i] *= sv;
            p.e[i] += p.ve[i] * dt;
            p.n[i] += p.vn[i] * dt;
        }
        g.add_pairs(&mut p.e, &mut p.n, sp, sp);
    }
    fn name(&self) -> String {
        "paper Brownian velocity".into()
    }
}

/// Variance per axis, m², of a random walk of speed scale `q` (m/√s) between the
/// information-weighted mean of its path over `windows` and its last position:
/// `q²·Σᵢⱼ w̃ᵢw̃ⱼ·min(τᵢ, τⱼ)`, `τ` the time to the last window, `w̃` each window's share of
/// the position information (`1/(σ²d²)`, `d` the range from `at`). Windows are in time
/// order, so `min(τᵢ, τⱼ)` is the later one's and the double sum takes one pass.
pub fn walk_spread_m2(windows: &[Window], noise: &NoiseModel, at: [f64; 2], q: f64) -> f64 {
    let Some(last) = windows.last() else { return 0.0 };
    let info: Vec<f64> = windows
        .iter()
        .map(|w| {
            let d2 = (at[0] - w.east_m).powi(2) + (at[1] - w.north_m).powi(2);
            1.0 / (w.sigma_rad.hypot(noise.floor_rad).powi(2) * d2.max(1e-6))
        })
        .collect();
    let total: f64 = info.iter().sum();
    if total <= 0.0 || !total.is_finite() {
        return 0.0;
    }
    let (mut before, mut sum) = (0.0, 0.0);
    for (w, i) in windows.iter().zip(&info) {
        let (wt, tau) = (i / total, (last.t_us - w.t_us) as f64 * 1e-6);
        sum += wt * tau * (wt + 2.0 * before);
        before += wt;
    }
    q * q * sum
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn random_walk_spreads_as_root_t() {
        let mut p = Particles { e: vec![0.0; 20_000], n: vec![0.0; 20_000], ..Default::default() };
        let mut g = Normals::from_rng(&mut FilterRng::seed_from_u64(3));
        let m = RandomWalk { speed_mps: 0.5 };
        for _ in 0..100 {
            m.propagate(&mut p, 0.04, &mut g);
        }
        // 4 s at 0.5 m/√s: σ = 1 m per axis.
        let var = p.e.iter().map(|x| x * x).sum::<f64>() / p.len() as f64;
        assert!((var - 1.0).abs() < 0.05, "{var}");
        Stationary.propagate(&mut p, 10.0, &mut g);
    }

    #[test]
    fn gather_copies_every_column() {
        let mut p = Particles { e: vec![1.0, 2.0], n: vec![3.0, 4.0], b: vec![0.1, 0.2], ..Default::default() };
        p.refresh_trig();
        p.gather(&[1, 1], &mut Vec::new());
        assert_eq!(p.e, vec![2.0, 2.0]);
        assert_eq!(p.b, vec![0.2, 0.2]);
        assert!((p.sb[0] - 0.2f64.sin()).abs() < 1e-15);
        assert!(p.ve.is_empty());
    }

    /// Equal information over `[0, T]`: the mean of a walk's path is `q²T/3` from its end.
    #[test]
    fn walk_spread_of_an_even_track() {
        let ws: Vec<Window> = (0..=1000)
            .map(|k| {
                let a = k as f64 / 1000.0 * std::f64::consts::TAU;
                Window {
                    t_us: k * 100_000,
                    east_m: 50.0 * a.sin(),
                    north_m: 50.0 * a.cos(),
                    z_rad: 0.0,
                    sigma_rad: 0.01,
                    n: 1,
                    confidence: 1.0,
                    platform: 0,
                }
            })
            .collect();
        let v = walk_spread_m2(&ws, &NoiseModel::default(), [0.0, 0.0], 0.2);
        let want = 0.04 * 100.0 / 3.0;
        assert!((v / want - 1.0).abs() < 0.01, "{v} vs {want}");
        assert_eq!(walk_spread_m2(&ws[..1], &NoiseModel::default(), [0.0, 0.0], 0.2), 0.0);
        assert_eq!(walk_spread_m2(&[], &NoiseModel::default(), [0.0, 0.0], 0.2), 0.0);
    }
}

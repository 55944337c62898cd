//! The platform's whole attitude, and what a tilted array measures.
//!
//! A flight controller reports its attitude as the rotation from its body frame to the
//! local north-east-down frame (docs/reference.md, "Attitude"): body x forward, y right,
//! z down; roll about x, pitch about y, yaw about z, applied yaw first (the aerospace
//! z-y-x order PX4 and ArduPilot use). [`Quat`] holds that rotation as a unit quaternion
//! `[w, x, y, z]` (Hamilton, scalar first, as PX4's `vehicle_attitude.q` and MAVLink's
//! `ATTITUDE_QUATERNION` write it). Samples are kept at their own rate and interpolated
//! on the rotation group ([`Quat::slerp`]), never component by component.
//!
//! A level array measures the tag's azimuth less its heading. A tilted one measures the
//! angle, in its own plane and clockwise from its forward axis, of the direction to the
//! tag projected onto that plane. The directions that give one such angle `β` fill a
//! half-plane through the array: the one spanned by the array's normal `n` and the
//! in-plane direction `u(β)`. Where the tag's altitude is known, that half-plane meets the
//! horizontal plane of the tag in a ray on the ground, which starts where the array's
//! normal pierces that plane and points along `u − (u_z/n_z)·n`. So a bearing from a tilted
//! array is exactly a bearing on the ground from a displaced point ([`Tilt::ray`]), and
//! the localizer's two-dimensional likelihood holds for every tag position, whatever its
//! range or elevation: nothing about the tag is assumed to correct the bearing. Only the
//! noise changes scale: a small turn `δ` of the array's angle turns the ground ray by
//! `(dφ/dβ)·δ` about its start, a factor between `cos θ` and `1/cos θ` for a tilt `θ`.

use std::f64::consts::TAU;

/// A rotation as a unit quaternion `[w, x, y, z]` (scalar first, Hamilton convention).
/// As an attitude: the rotation of vectors from the body frame to north-east-down.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quat(pub [f64; 4]);

impl Quat {
    /// No rotation.
    pub const IDENTITY: Quat = Quat([1.0, 0.0, 0.0, 0.0]);

    /// From roll, pitch and yaw (radians; the z-y-x order: yaw, then pitch, then roll).
    pub fn from_euler(roll: f64, pitch: f64, yaw: f64) -> Quat {
        let (sr, cr) = (roll / 2.0).sin_cos();
        let (sp, cp) = (pitch / 2.0).sin_cos();
        let (sy, cy) = (yaw / 2.0).sin_cos();
        Quat([
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ])
    }

    /// Roll, pitch and yaw, radians (yaw in `(-π, π]`, pitch in `[-π/2, π/2]`).
    pub fn to_euler(self) -> (f64, f64, f64) {
        let [w, x, y, z] = self.0;
        let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
        let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
        let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
        (roll, pitch, yaw)
    }

    /// The same rotation with unit norm; `None` for a zero or non-finite quaternion.
    pub fn normalized(self) -> Option<Quat> {
        let n = self.0.iter().map(|v| v * v).sum::<f64>().sqrt();
        (n.is_finite() && n > 1e-9).then(|| Quat(self.0.map(|v| v / n)))
    }

    /// The product `self ⊗ o`: the rotation `o`, then `self`.
    pub fn compose(self, o: Quat) -> Quat {
        let [a1, b1, c1, d1] = self.0;
        let [a2, b2, c2, d2] = o.0;
        Quat([
            a1 * a2 - b1 * b2 - c1 * c2 - d1 * d2,
            a1 * b2 + b1 * a2 + c1 * d2 - d1 * c2,
            a1 * c2 - b1 * d2 + c1 * a2 + d1 * b2,
            a1 * d2 + b1 * c2 - c1 * b2 + d1 * a2,
        ])
    }

    /// The vector `v` rotated.
    pub fn rotate(self, v: [f64; 3]) -> [f64; 3] {
        let [w, x, y, z] = self.0;
        // v + 2w (q × v) + 2 q × (q × v), with q the vector part.
        let t = [2.0 * (y * v[2] - z * v[1]), 2.0 * (z * v[0] - x * v[2]), 2.0 * (x * v[1] - y * v[0])];
        [
            v[0] + w * t[0] + (y * t[2] - z * t[1]),
            v[1] + w * t[1] + (z * t[0] - x * t[2]),
            v[2] + w * t[2] + (x * t[1] - y * t[0]),
        ]
    }

    /// Spherical linear interpolation from `self` (`u = 0`) to `o` (`u = 1`), the short
    /// way round (`q` and `−q` are one rotation): constant angular rate between them.
    pub fn slerp(self, o: Quat, u: f64) -> Quat {
        let mut b = o.0;
        let mut dot: f64 = self.0.iter().zip(&b).map(|(p, q)| p * q).sum();
        if dot < 0.0 {
            b = b.map(|v| -v);
            dot = -dot;
        }
        let (ka, kb) = if dot > 0.9995 {
            // Nearly the same rotation: the chord is the arc.
            (1.0 - u, u)
        } else {
            let th = dot.min(1.0).acos();
            let s = th.sin();
            (((1.0 - u) * th).sin() / s, (u * th).sin() / s)
        };
        let q = Quat(std::array::from_fn(|i| ka * self.0[i] + kb * b[i]));
        q.normalized().unwrap_or(self)
    }
}

/// One attitude sample from a flight log, an autopilot link, or an attitude CSV.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeSample {
    /// UNIX time, µs.
    pub timestamp_us: i64,
    /// Body to north-east-down, unit norm.
    pub q: Quat,
}

/// North-east-down to the local east-north-up frame.
fn ned_to_enu(v: [f64; 3]) -> [f64; 3] {
    [v[1], v[0], -v[2]]
}

/// The steepest array the localizer uses, radians from level: beyond it the ground ray's
/// start runs off towards the horizon (`tan θ` of the height) and its noise scale to
/// `1/cos θ`, and a bearing there says little about the ground.
pub const MAX_TILT_RAD: f64 = 60.0 * std::f64::consts::PI / 180.0;

/// A tilted array at one instant: its axes in the local east-north-up frame, and the
/// tag's height against it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tilt {
    /// The array's forward axis (its bearing 0), unit, east-north-up.
    pub forward: [f64; 3],
    /// The array's right axis (its bearing 90°), unit, east-north-up.
    pub right: [f64; 3],
    /// The tag's altitude less the array's, m (negative below an aircraft).
    pub tag_dz_m: f64,
}

/// A bearing as a ray on the tag's horizontal plane ([`Tilt::ray`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// Where the ray starts, east of the platform, m.
    pub de_m: f64,
    /// Where the ray starts, north of the platform, m.
    pub dn_m: f64,
    /// The ray's azimuth, radians clockwise from true north.
    pub azimuth_rad: f64,
    /// `|dφ/dβ|`: the ray's turn per radian of the array's angle.
    pub scale: f64,
}

impl Tilt {
    /// The array of a body at attitude `body` (body to NED) carried with `mount` (array
    /// to body), the tag `tag_dz_m` above it; `None` beyond [`MAX_TILT_RAD`].
    pub fn new(body: Quat, mount: Quat, tag_dz_m: f64) -> Option<Tilt> {
        let r = body.compose(mount);
        let forward = ned_to_enu(r.rotate([1.0, 0.0, 0.0]));
        let right = ned_to_enu(r.rotate([0.0, 1.0, 0.0]));
        let t = Tilt { forward, right, tag_dz_m };
        // The normal (down through the array) points down when level: −z in ENU.
        (-t.normal()[2] >= MAX_TILT_RAD.cos()).then_some(t)
    }

    /// The array's normal, `forward × right` (down when level), east-north-up.
    pub fn normal(&self) -> [f64; 3] {
        let (f, r) = (self.forward, self.right);
        [f[1] * r[2] - f[2] * r[1], f[2] * r[0] - f[0] * r[2], f[0] * r[1] - f[1] * r[0]]
    }

    /// The azimuth of the forward axis projected on the ground, radians clockwise from
    /// true north, `[0, 2π)`: the array's heading.
    pub fn heading_rad(&self) -> f64 {
        self.forward[0].atan2(self.forward[1]).rem_euclid(TAU)
    }

    /// The ground ray of an angle `bearing_rad` in the array's plane (clockwise from its
    /// forward axis): where it starts, relative to the platform, and its azimuth.
    pub fn ray(&self, bearing_rad: f64) -> Ray {
        let n = self.normal();
        let az = |b: f64| {
            let (s, c) = b.sin_cos();
            let u: [f64; 3] = std::array::from_fn(|i| c * self.forward[i] + s * self.right[i]);
            let k = u[2] / n[2];
            let w = [u[0] - k * n[0], u[1] - k * n[1]];
            w[0].atan2(w[1])
        };
        let g = self.tag_dz_m / n[2];
        let h = 1e-4;
        let scale = crate::angle::wrap_pi(az(bearing_rad + h) - az(bearing_rad - h)).abs() / (2.0 * h);
        Ray { de_m: g * n[0], dn_m: g * n[1], azimuth_rad: az(bearing_rad).rem_euclid(TAU), scale }
    }

    /// What the array measures of a tag at `(de, dn)` from the platform (and
    /// [`Tilt::tag_dz_m`] above it): the angle of the direction to it projected on the
    /// array's plane, clockwise from the forward axis, radians `[0, 2π)`. The forward
    /// model the simulator uses; [`Tilt::ray`] is its inverse.
    pub fn bearing_of(&self, de: f64, dn: f64) -> f64 {
        let d = [de, dn, self.tag_dz_m];
        let dot = |a: [f64; 3]| a[0] * d[0] + a[1] * d[1] + a[2] * d[2];
        dot(self.right).atan2(dot(self.forward)).rem_euclid(TAU)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-9)
    }

    #[test]
    fn euler_round_trips_and_rotates_as_the_autopilot_means() {
        let q = Quat::from_euler(0.3, -0.2, 2.5);
        let (r, p, y) = q.to_euler();
        assert!((r - 0.3).abs() < 1e-12 && (p + 0.2).abs() < 1e-12 && (y - 2.5).abs() < 1e-12);
        // Yaw 90°: the nose points east; NED x of the body becomes NED y.
        let q = Quat::from_euler(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        assert!(close(q.rotate([1.0, 0.0, 0.0]), [0.0, 1.0, 0.0]));
        // Roll 90° right wing down: the body's y (right) points down.
        let q = Quat::from_euler(std::f64::consts::FRAC_PI_2, 0.0, 0.0);
        assert!(close(q.rotate([0.0, 1.0, 0.0]), [0.0, 0.0, 1.0]));
        // Pitch 90° nose up: the body's x points up (−down).
        let q = Quat::from_euler(0.0, std::f64::consts::FRAC_PI_2, 0.0);
        assert!(close(q.rotate([1.0, 0.0, 0.0]), [0.0, 0.0, -1.0]));
        // The product composes rotations: q1 ⊗ q2 rotates by q2 first.
        let (a, b) = (Quat::from_euler(0.1, 0.2, 0.3), Quat::from_euler(-0.4, 0.5, 1.0));
        let v = [0.3, -1.2, 0.7];
        assert!(close(a.compose(b).rotate(v), a.rotate(b.rotate(v))));
    }

    /// Slerp at constant rate about one axis: halfway between yaw 350° and 10° is 0°
    /// (the short way), and the `−q` of a sample changes nothing.
    #[test]
    fn slerp_takes_the_short_way_at_constant_rate() {
        let a = Quat::from_euler(0.0, 0.0, (-10f64).to_radians());
        let b = Quat::from_euler(0.0, 0.0, 10f64.to_radians());
        let neg = Quat(b.0.map(|v| -v));
        for (u, want) in [(0.0, -10.0), (0.25, -5.0), (0.5, 0.0), (1.0, 10.0)] {
            for bb in [b, neg] {
                let y = a.slerp(bb, u).to_euler().2.to_degrees();
                assert!((y - want).abs() < 1e-9, "u {u}: {y} vs {want}");
            }
        }
        // A roll of 40° to a roll of −40° passes through level.
        let (p, q) = (Quat::from_euler(0.7, 0.0, 1.0), Quat::from_euler(-0.7, 0.0, 1.0));
        let (r, _, y) = p.slerp(q, 0.5).to_euler();
        assert!(r.abs() < 1e-9 && (y - 1.0).abs() < 1e-9);
    }

    /// The ray of the angle a tilted array measures passes through the tag, for random
    /// attitudes, mounts, heights and tags; a level array's ray starts at the platform
    /// with azimuth heading + bearing and unit scale.
    #[test]
    fn the_ground_ray_of_a_measured_angle_passes_through_the_tag() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
        let mut tried = 0;
        while tried < 500 {
            let body =
                Quat::from_euler(rng.random_range(-0.7..0.7), rng.random_range(-0.5..0.5), rng.random_range(-3.0..3.0));
            let mount =
                Quat::from_euler(rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1), rng.random_range(-3.0..3.0));
            let dz = rng.random_range(-150.0..10.0);
            let Some(t) = Tilt::new(body, mount, dz) else { continue };
            tried += 1;
            let (de, dn) = (rng.random_range(-400.0..400.0), rng.random_range(-400.0..400.0));
            let beta = t.bearing_of(de, dn);
            let ray = t.ray(beta);
            let (ve, vn) = (de - ray.de_m, dn - ray.dn_m);
            let az = ve.atan2(vn);
            assert!(crate::angle::wrap_pi(az - ray.azimuth_rad).abs() < 1e-7, "{az} vs {}", ray.azimuth_rad);
            assert!(ray.scale > 0.4 && ray.scale < 2.5, "{}", ray.scale);
            // The scale is the ground angle's turn per radian of the measured angle.
            let (s, c) = (1e-3f64).sin_cos();
            let (re, rn) = (c * ve + s * vn, -s * ve + c * vn);
            let turned = t.bearing_of(ray.de_m + re, ray.dn_m + rn);
            let got = crate::angle::wrap_pi(turned - beta).abs() / 1e-3;
            assert!((got * ray.scale - 1.0).abs() < 1e-3, "{got} × {}", ray.scale);
        }
        let level = Tilt::new(Quat::from_euler(0.0, 0.0, 1.0), Quat::IDENTITY, -60.0).unwrap();
        let r = level.ray(0.5);
        assert!(r.de_m.abs() < 1e-9 && r.dn_m.abs() < 1e-9 && (r.azimuth_rad - 1.5).abs() < 1e-9);
        assert!((r.scale - 1.0).abs() < 1e-6 && (level.heading_rad() - 1.0).abs() < 1e-12);
        assert!(Tilt::new(Quat::from_euler(1.2, 0.0, 0.0), Quat::IDENTITY, -60.0).is_none());
    }
}

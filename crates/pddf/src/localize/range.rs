//! Whether an estimate's range is observed, and where it is not, the line of position
//! the bearings do fix.
//!
//! With the tag several times the path's width away (or the path nearly straight at it),
//! every bearing points along much the same line: the bearing to the tag is measured,
//! its distance hardly. The 95 % ellipse is then a long needle pointing back at the
//! platform, and its centre is not a position anyone should walk to. What is reported
//! instead: the line from the platform at the bearing the estimate lies at, and the
//! stretch of it the ellipse spans ("the tag is on this line between A and B m"), and the
//! leg that would fix the range (one square to the line, long enough to see the tag
//! from 20° apart).

use super::{CHI2_2DOF_95, Estimate};

/// The ellipse's major axis must lie within this of the line of sight, degrees.
pub const ALIGNED_DEG: f64 = 30.0;
/// ... and its semi-major axis be at least this share of the range (the 95 % stretch
/// then spans a factor of 5/3 or more, furthest over nearest) ...
pub const LONG_SHARE: f64 = 0.25;
/// ... and at least this many times its semi-minor axis, for the range to count as not
/// observed. (A 90 s circle about a tag 47 m off gave a 9.7 m by 4.2 m ellipse pointing
/// back along the line: its range is observed, to ±20 %.)
pub const THIN_RATIO: f64 = 4.0;
/// The parallax a leg square to the line should give, degrees: its length is the range
/// times `2·tan(PARALLAX/2)`.
pub const PARALLAX_DEG: f64 = 20.0;

/// What an estimate says about its range, seen from a point of the platform's path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineOfPosition {
    /// Whether the range is observed (else the line is the answer).
    pub range_observed: bool,
    /// Where the line starts (the platform), east and north, m.
    pub from_en: (f64, f64),
    /// The line's azimuth from there, degrees clockwise from true north, `[0, 360)`.
    pub line_bearing_deg: f64,
    /// The estimate's distance along it, m.
    pub range_m: f64,
    /// The 95 % ellipse's extent along the line, nearest and furthest, m (the nearest
    /// never below 0).
    pub range_min_m: f64,
    /// See `range_min_m`.
    pub range_max_m: f64,
}

impl LineOfPosition {
    /// The leg that would fix the range: its length (m) and the two headings square to
    /// the line (degrees), or `None` where the range is observed.
    pub fn fixing_leg(&self) -> Option<(f64, f64, f64)> {
        if self.range_observed {
            return None;
        }
        let len = self.range_m * 2.0 * (PARALLAX_DEG.to_radians() / 2.0).tan();
        Some((len, (self.line_bearing_deg + 90.0).rem_euclid(360.0), (self.line_bearing_deg + 270.0).rem_euclid(360.0)))
    }

    /// Said in words, where the range is not observed.
    pub fn sentence(&self) -> Option<String> {
        let (len, a, b) = self.fixing_leg()?;
        Some(format!(
            "range unobserved: the tag is on the line at {:.1}° from the platform, between {:.0} and {:.0} m \
             (the estimate at {:.0} m is only the middle of that stretch); a leg of about {:.0} m square to the \
             line (heading {:.0}° or {:.0}°) would fix the range",
            self.line_bearing_deg, self.range_min_m, self.range_max_m, self.range_m, len, a, b
        ))
    }
}

/// The line of position of `e` seen from `from` (east, north, m): see the module docs.
/// An estimate on the platform itself, or with a covariance that is not finite, counts
/// as observed (no line to draw).
pub fn line_of_position(e: &Estimate, from: (f64, f64)) -> LineOfPosition {
    let (de, dn) = (e.east_m - from.0, e.north_m - from.1);
    let range_m = de.hypot(dn);
    let line_bearing_deg = de.atan2(dn).to_degrees().rem_euclid(360.0);
    let c = e.cov;
    let u = if range_m > 0.0 { (de / range_m, dn / range_m) } else { (0.0, 1.0) };
    let along = (u.0 * u.0 * c[0][0] + 2.0 * u.0 * u.1 * c[0][1] + u.1 * u.1 * c[1][1]).max(0.0);
    let half = (CHI2_2DOF_95 * along).sqrt();
    let el = e.ellipse95();
    let finite = half.is_finite() && el.major_m.is_finite() && el.minor_m.is_finite() && range_m > 1e-6;
    let off_axis = crate::angle::diff_deg(el.orientation_deg, line_bearing_deg).abs();
    let off_axis = off_axis.min(180.0 - off_axis);
    let unobserved = finite
        && off_axis <= ALIGNED_DEG
        && el.major_m >= LONG_SHARE * range_m
        && el.major_m >= THIN_RATIO * el.minor_m.max(1e-9);
    LineOfPosition {
        range_observed: !unobserved,
        from_en: from,
        line_bearing_deg,
        range_m,
        range_min_m: if finite { (range_m - half).max(0.0) } else { 0.0 },
        range_max_m: if finite { range_m + half } else { f64::INFINITY },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::localize::test_estimate as est;

    /// A needle along the line of sight (the tag 800 m north, 150 m of range 1-σ, 5 m
    /// across) is a line of position: north, its stretch ±2.45σ about 800 m, the fixing
    /// leg east or west, 282 m. A round ellipse, or a long one across the line, is not.
    #[test]
    fn a_needle_along_the_line_of_sight_is_a_line_of_position() {
        let far = line_of_position(&est(0.0, 800.0, [[25.0, 0.0], [0.0, 22_500.0]]), (0.0, 0.0));
        assert!(!far.range_observed);
        assert!(far.line_bearing_deg.abs() < 1e-9 && (far.range_m - 800.0).abs() < 1e-9);
        let h = (CHI2_2DOF_95 * 22_500.0f64).sqrt();
        assert!((far.range_min_m - (800.0 - h)).abs() < 1e-6 && (far.range_max_m - (800.0 + h)).abs() < 1e-6);
        let (len, a, b) = far.fixing_leg().unwrap();
        assert!((len - 282.1).abs() < 0.5 && a == 90.0 && b == 270.0, "{len} {a} {b}");
        assert!(far.sentence().unwrap().contains("range unobserved"));
        // Seen from the east, the same needle is across the line of sight.
        assert!(line_of_position(&est(0.0, 800.0, [[25.0, 0.0], [0.0, 22_500.0]]), (800.0, 800.0)).range_observed);
        // Round, small: observed.
        let near = line_of_position(&est(30.0, 40.0, [[4.0, 0.0], [0.0, 4.0]]), (0.0, 0.0));
        assert!(near.range_observed && near.fixing_leg().is_none() && near.sentence().is_none());
        assert!((near.line_bearing_deg - 36.87).abs() < 0.01 && (near.range_m - 50.0).abs() < 1e-9);
        // Long but not long against its range (a 100 m tag with a 10 m needle), or long
        // and not thin: observed.
        assert!(line_of_position(&est(0.0, 800.0, [[10_000.0, 0.0], [0.0, 22_500.0]]), (0.0, 0.0)).range_observed);
        assert!(line_of_position(&est(0.0, 47.0, [[2.9, 0.0], [0.0, 15.6]]), (0.0, 0.0)).range_observed);
        assert!(line_of_position(&est(0.0, 100.0, [[0.25, 0.0], [0.0, 16.0]]), (0.0, 0.0)).range_observed);
        // On the platform, or NaN: observed, nothing to draw.
        assert!(line_of_position(&est(0.0, 0.0, [[25.0, 0.0], [0.0, 22_500.0]]), (0.0, 0.0)).range_observed);
        assert!(line_of_position(&est(0.0, 800.0, [[f64::NAN, 0.0], [0.0, 1.0]]), (0.0, 0.0)).range_observed);
    }
}

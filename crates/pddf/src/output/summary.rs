//! The run summary of `pddf locate --summary FILE` (docs/reference.md, "Run summary"): one JSON
//! object with the final estimate, its ellipse, how the bearings were used, the noise
//! model, the notes, and, where asked, the error against a truth and the Cramér–Rao
//! bound. Scripts and tests read it instead of the messages on standard error, which
//! carry the same numbers for people.

use crate::geo::LocalFrame;
use crate::localize::locate::LocateResult;
use crate::localize::{Ellipse, Estimate};
use serde::Serialize;

/// The final estimate, in WGS84 degrees and the run's local frame (m).
#[derive(Debug, Clone, Serialize)]
pub struct FinalEstimate {
    pub timestamp_us: i64,
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub east_m: f64,
    pub north_m: f64,
    pub sd_east_m: f64,
    pub sd_north_m: f64,
    pub cov_en_m2: f64,
    /// Heading offset and its 1-σ, degrees.
    pub heading_offset_deg: f64,
    pub heading_offset_sd_deg: f64,
    /// The 95 % ellipse: semi-axes, m, and the major axis's azimuth, degrees from north.
    pub ellipse95_major_m: f64,
    pub ellipse95_minor_m: f64,
    pub ellipse95_orientation_deg: f64,
}

/// How the bearings were used (the counts of [`crate::localize::WindowStats`]).
#[derive(Debug, Clone, Serialize)]
pub struct BearingUse {
    pub read: usize,
    pub windows: usize,
    pub used: usize,
    pub low_confidence: usize,
    pub no_pose: usize,
    pub noise_only_windows: usize,
}

/// What the inputs gave before any estimation: the track, the heading, the clocks.
#[derive(Debug, Clone, Serialize)]
pub struct InputSummary {
    pub track_fixes: usize,
    /// `world` (bearings are world azimuths), `file` (the track's or a heading file's) or
    /// `course_over_ground`.
    pub heading_source: &'static str,
    /// With the course over ground: the fixes moving fast enough for it to mean anything.
    pub moving_fixes: Option<usize>,
    /// Seconds added to the bearings' times, and with `--time-offset auto` its 1-σ.
    pub time_offset_s: Option<f64>,
    pub time_offset_sd_s: Option<f64>,
}

impl InputSummary {
    /// From a prepared job.
    pub fn of(p: &crate::localize::job::Prepared) -> InputSummary {
        use crate::gps::pose::HeadingUse;
        let (heading_source, moving_fixes) = match p.poses.heading_use {
            HeadingUse::World => ("world", None),
            HeadingUse::File => ("file", None),
            HeadingUse::CourseOverGround { moving_fixes } => ("course_over_ground", Some(moving_fixes)),
        };
        InputSummary {
            track_fixes: p.track.fixes.len(),
            heading_source,
            moving_fixes,
            time_offset_s: p.time_offset.map(|t| t.0),
            time_offset_sd_s: p.time_offset.and_then(|t| t.1),
        }
    }
}

/// The learned noise model.
#[derive(Debug, Clone, Serialize)]
pub struct NoiseSummary {
    pub floor_deg: f64,
    pub temper: f64,
    pub outlier_share: f64,
    /// The factor the reported covariance took beyond `1/temper` (the 95 % ellipse's
    /// sizing for what λ is not known to; 1 when the noise model was given).
    pub ellipse_widening: f64,
}

/// The error against a known tag position.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TruthError {
    pub error_m: f64,
    pub error_east_m: f64,
    pub error_north_m: f64,
    /// Whether the truth lies inside the final 95 % ellipse.
    pub inside_ellipse95: bool,
}

/// The Cramér–Rao bound of the run's windows, at the truth where one is given, else at
/// the estimate.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct CrlbSummary {
    pub at_truth: bool,
    /// √(σ²east + σ²north), m.
    pub rms_position_m: f64,
    pub sd_east_m: f64,
    pub sd_north_m: f64,
    pub sd_heading_offset_deg: f64,
}

/// The whole summary.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// `filter` or `batch`.
    pub method: &'static str,
    pub inputs: InputSummary,
    pub estimate: FinalEstimate,
    pub bearings: BearingUse,
    pub noise: NoiseSummary,
    pub particle_updates: u64,
    pub elapsed_s: f64,
    pub notes: Vec<String>,
    /// With a truth.
    pub truth: Option<TruthError>,
    /// With `--crlb`: `None` inside when the geometry does not fix the position.
    pub crlb: Option<Option<CrlbSummary>>,
    /// A run over several platforms or stations: each one, in order (absent for one).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub platforms: Vec<PlatformSummary>,
    /// Whether the range is observed, and where it is not, the line of position.
    pub range: Option<RangeSummary>,
    /// The platform's position error put into the ellipse.
    pub gps: GpsSummary,
}

/// The final estimate's range ([`crate::localize::range`]), seen from the platform at
/// the estimate's time.
#[derive(Debug, Clone, Serialize)]
pub struct RangeSummary {
    /// Whether the bearings fix the distance as well as the direction.
    pub range_observed: bool,
    /// Where the platform was, degrees.
    pub from_lat_deg: f64,
    pub from_lon_deg: f64,
    /// The line from there through the estimate, degrees from true north.
    pub line_bearing_deg: f64,
    /// The estimate's distance along it, and the 95 % ellipse's stretch of it, m.
    pub range_m: f64,
    pub range_min_m: f64,
    pub range_max_m: f64,
    /// Where the range is not observed: the leg that would fix it, its length (m) and
    /// the two headings square to the line (degrees).
    pub fixing_leg_m: Option<f64>,
    pub fixing_headings_deg: Option<[f64; 2]>,
    /// In words, where the range is not observed.
    pub sentence: Option<String>,
}

/// The platform's position error in the ellipse ([`crate::localize::gps_error`]).
#[derive(Debug, Clone, Serialize)]
pub struct GpsSummary {
    /// The slow part's 1-σ per axis (m) and time constant (s).
    pub slow_sd_m: f64,
    pub correlation_s: f64,
    /// The fixes' own white noise per axis, m (in the bearings' noise already).
    pub white_sd_m: f64,
    /// The variance per axis the slow part gives the final estimate, m².
    pub var_m2: f64,
}

/// One platform or station of a run over several ([`crate::localize::several`]).
#[derive(Debug, Clone, Serialize)]
pub struct PlatformSummary {
    /// Its bearings file, or `station NAME`.
    pub name: String,
    /// What its track gave (none for a station).
    pub inputs: Option<InputSummary>,
    /// Its heading offset in the joint fit, degrees.
    pub heading_offset_deg: f64,
    /// Its offset less the first platform's (what its bearings were turned by), and that
    /// difference's 1-σ, degrees.
    pub relative_offset_deg: f64,
    pub relative_offset_sd_deg: f64,
    /// Its noise group's floor σ, degrees, and tempering λ.
    pub floor_deg: f64,
    pub temper: f64,
}

impl PlatformSummary {
    /// Every platform of a run over several; empty without an alignment (one platform).
    pub fn all(
        r: &crate::localize::several::SeveralResult,
        p: &crate::localize::several::PreparedSeveral,
    ) -> Vec<Self> {
        let Some(a) = &r.alignment else { return Vec::new() };
        (0..r.names.len())
            .map(|k| {
                let g = &a.groups[r.noise_groups[k] as usize];
                PlatformSummary {
                    name: r.names[k].clone(),
                    inputs: p.platforms.get(k).map(InputSummary::of),
                    heading_offset_deg: a.offsets_rad[k].to_degrees(),
                    relative_offset_deg: a.relative_rad[k].to_degrees(),
                    relative_offset_sd_deg: a.relative_sd_rad[k].to_degrees(),
                    floor_deg: g.floor_rad.to_degrees(),
                    temper: g.temper,
                }
            })
            .collect()
    }
}

impl FinalEstimate {
    /// The estimate `e` in `frame`.
    pub fn of(frame: &LocalFrame, e: &Estimate) -> FinalEstimate {
        let el: Ellipse = e.ellipse95();
        let (lat_deg, lon_deg) = frame.latlon(e.east_m, e.north_m);
        FinalEstimate {
            timestamp_us: e.t_us,
            lat_deg,
            lon_deg,
            east_m: e.east_m,
            north_m: e.north_m,
            sd_east_m: e.cov[0][0].max(0.0).sqrt(),
            sd_north_m: e.cov[1][1].max(0.0).sqrt(),
            cov_en_m2: e.cov[0][1],
            heading_offset_deg: e.heading_offset_rad.to_degrees(),
            heading_offset_sd_deg: e.heading_offset_sd_rad.to_degrees(),
            ellipse95_major_m: el.major_m,
            ellipse95_minor_m: el.minor_m,
            ellipse95_orientation_deg: el.orientation_deg,
        }
    }
}

impl TruthError {
    /// The error of `e` against the truth at `(east, north)` m.
    pub fn of(e: &Estimate, truth_en: (f64, f64)) -> TruthError {
        let (dx, dy) = (e.east_m - truth_en.0, e.north_m - truth_en.1);
        TruthError {
            error_m: dx.hypot(dy),
            error_east_m: dx,
            error_north_m: dy,
            inside_ellipse95: Ellipse::contains(&e.cov, 0.95, dx, dy),
        }
    }
}

impl CrlbSummary {
    /// From the bound's 3 × 3 covariance of (east m, north m, heading offset rad).
    pub fn of(c: &[[f64; 3]; 3], at_truth: bool) -> CrlbSummary {
        CrlbSummary {
            at_truth,
            rms_position_m: (c[0][0] + c[1][1]).max(0.0).sqrt(),
            sd_east_m: c[0][0].max(0.0).sqrt(),
            sd_north_m: c[1][1].max(0.0).sqrt(),
            sd_heading_offset_deg: c[2][2].max(0.0).sqrt().to_degrees(),
        }
    }
}

impl RunSummary {
    /// The summary of `r` on `inputs`; `None` when the run has no
    /// estimate.
    pub fn of(
        inputs: InputSummary,
        r: &LocateResult,
        frame: &LocalFrame,
        batch: bool,
        elapsed_s: f64,
    ) -> Option<RunSummary> {
        let e = r.last()?;
        Some(RunSummary {
            method: if batch { "batch" } else { "filter" },
            inputs,
            estimate: FinalEstimate::of(frame, e),
            bearings: BearingUse {
                read: r.stats.bearings,
                windows: r.windows.len(),
                used: r.stats.used,
                low_confidence: r.stats.low_confidence,
                no_pose: r.stats.no_pose,
                noise_only_windows: r.stats.uniform_windows,
            },
            noise: NoiseSummary {
                floor_deg: r.noise.floor_rad.to_degrees(),
                temper: r.noise.temper,
                outlier_share: r.noise.outlier,
                ellipse_widening: r.region_widening,
            },
            particle_updates: r.updates,
            elapsed_s,
            notes: r.notes.clone(),
            truth: None,
            crlb: None,
            platforms: Vec::new(),
            range: r.line.map(|l| {
                let (from_lat_deg, from_lon_deg) = frame.latlon(l.from_en.0, l.from_en.1);
                let leg = l.fixing_leg();
                RangeSummary {
                    range_observed: l.range_observed,
                    from_lat_deg,
                    from_lon_deg,
                    line_bearing_deg: l.line_bearing_deg,
                    range_m: l.range_m,
                    range_min_m: l.range_min_m,
                    range_max_m: l.range_max_m,
                    fixing_leg_m: leg.map(|x| x.0),
                    fixing_headings_deg: leg.map(|x| [x.1, x.2]),
                    sentence: l.sentence(),
                }
            }),
            gps: GpsSummary {
                slow_sd_m: r.gps.correlated_sd_m,
                correlation_s: r.gps.correlated_s,
                white_sd_m: r.gps.white_sd_m,
                var_m2: r.gps_var_m2,
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truth_error_and_crlb_from_known_numbers() {
        let e = Estimate {
            t_us: 5,
            east_m: 3.0,
            north_m: 4.0,
            cov: [[4.0, 0.0], [0.0, 1.0]],
            ess: 10.0,
            heading_offset_rad: 0.0,
            heading_offset_sd_rad: 0.0,
        };
        let t = TruthError::of(&e, (0.0, 0.0));
        assert!((t.error_m - 5.0).abs() < 1e-12 && t.error_east_m == 3.0 && t.error_north_m == 4.0);
        // Mahalanobis² = 9/4 + 16 = 18.25 > 5.99: outside.
        assert!(!t.inside_ellipse95);
        assert!(TruthError::of(&e, (1.0, 4.5)).inside_ellipse95);
        let c = CrlbSummary::of(&[[9.0, 0.0, 0.0], [0.0, 16.0, 0.0], [0.0, 0.0, 0.01]], true);
        assert!((c.rms_position_m - 5.0).abs() < 1e-12 && (c.sd_heading_offset_deg - 0.1f64.to_degrees()).abs() < 1e-9);
    }
}

//! A localizer run from files, as `pddf locate` (and the demo) make one: the track read
//! and turned into poses, a heading file laid over it, the bearings read and the tag
//! chosen, a clock offset applied or estimated, the overlap in time checked, and the
//! search region chosen, all before the filter runs ([`LocateJob::prepare`]). What it
//! finds to say goes to the caller's `say` as it is found ([`Said`]), so a warning about
//! an input is seen even when a later step fails.

use super::batch::BatchConfig;
use super::locate::{LocateConfig, Preset};
use crate::Result;
use crate::bearing::{BearingRecord, read_bearings, select_tag};
use crate::error::Error;
use crate::gps::{PoseTrack, Track, TrackOptions, load_track};
use std::path::PathBuf;

/// A clock offset between the bearings and the track.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TimeOffset {
    /// This many seconds, added to every bearing's time.
    Seconds(f64),
    /// Estimated from how well the bearings meet (within ±30 s).
    Auto,
}

/// Where the tag is looked for: a square of `grid_size_m` around `center_latlon`.
///
/// Neither given: the track's extent with 1.5 km of reach on every side
/// ([`super::checks::search_region`]), or, for the paper preset, the paper's 2 km square on
/// the first fix. One given: 2 km, or the first fix, for the other.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Search {
    /// Side of the square, m.
    pub grid_size_m: Option<f64>,
    /// Its centre, latitude and longitude in degrees.
    pub center_latlon: Option<(f64, f64)>,
}

impl Search {
    /// `cfg` with its search square set for `poses` (its centre in their frame).
    pub fn apply(&self, cfg: &LocateConfig, poses: &PoseTrack) -> Result<LocateConfig> {
        self.apply_within(cfg, poses, None)
    }

    /// [`Search::apply`] with the default square from the fixes within a minute of the
    /// bearings' span `(first, last)` µs ([`super::checks::search_region_within`]).
    pub fn apply_within(
        &self,
        cfg: &LocateConfig,
        poses: &PoseTrack,
        span_us: Option<(i64, i64)>,
    ) -> Result<LocateConfig> {
        let center = match self.center_latlon {
            Some((lat, lon)) if lat.abs() > 90.0 || lon.abs() > 180.0 || !lat.is_finite() || !lon.is_finite() => {
                return Err(Error::config(format!(
                    "--center {lat},{lon}: latitude must be within ±90° and longitude within ±180°"
                )));
            }
            Some((lat, lon)) => Some(poses.frame.en(lat, lon)),
            None => None,
        };
        let (grid_size_m, grid_center_en) = match (self.grid_size_m, center) {
            (None, None) if cfg.preset != Preset::Paper => {
                let (c, size) = super::checks::search_region_within(poses, span_us);
                (size, Some(c))
            }
            (g, c) => (g.unwrap_or(2000.0), c),
        };
        Ok(LocateConfig { grid_size_m, grid_center_en, ..cfg.clone() })
    }
}

/// How far `--time-offset auto` searches either way, s.
pub const AUTO_RANGE_S: f64 = 30.0;

/// Something [`LocateJob::prepare`] has to say.
#[derive(Debug, Clone, PartialEq)]
pub enum Said {
    /// A problem in the inputs that the run goes on past.
    Warning(String),
    /// What was read and decided (fixes, heading source, an estimated clock offset).
    Note(String),
}

/// Everything a run of the localizer reads, and how.
#[derive(Debug, Clone)]
pub struct LocateJob {
    /// The bearings CSV (pddf's, or a KrakenSDR CSV).
    pub bearings: PathBuf,
    /// The track: CSV, GPX, NMEA or a KrakenSDR CSV.
    pub track: PathBuf,
    /// A heading CSV that overrides the track's heading where both exist.
    pub heading_file: Option<PathBuf>,
    /// How the track becomes poses.
    pub track_options: TrackOptions,
    /// The tag to locate in a file of several, Hz.
    pub tag_freq_hz: Option<f64>,
    /// A clock offset of the bearings.
    pub time_offset: Option<TimeOffset>,
    /// Where to look.
    pub search: Search,
    /// The localizer's configuration (its search square is set by [`LocateJob::prepare`]).
    pub config: LocateConfig,
}

/// The inputs of a run, read and checked, and the configuration to run with.
#[derive(Debug)]
pub struct Prepared {
    /// The bearings of the chosen tag, on the track's clock.
    pub bearings: Vec<BearingRecord>,
    /// The track as read.
    pub track: Track,
    /// Its poses (and its local frame).
    pub poses: PoseTrack,
    /// The configuration, search square set.
    pub config: LocateConfig,
    /// Seconds added to the bearings' times (none without --time-offset), and with `auto`
    /// the estimate's 1-σ.
    pub time_offset: Option<(f64, Option<f64>)>,
    /// The bearings file, as messages name it.
    pub name: String,
}

impl LocateJob {
    /// Reads and checks the inputs (see the module docs).
    pub fn prepare(&self, say: &mut dyn FnMut(Said)) -> Result<Prepared> {
        let mut track = load_track(&self.track)?;
        warn_all(say, &track.warnings);
        if let Some(p) = &self.heading_file {
            let h = crate::gps::csv::load_headings(p)?;
            warn_all(say, &h.warnings);
            track.override_headings(h.headings, &format!("heading file {}", p.display()));
            track.override_attitudes(h.attitudes, &format!("heading file {}", p.display()));
        }
        let poses = PoseTrack::new(&track, &self.track_options, &self.track.display().to_string())?;
        say(Said::Note(format!("{}: {} fixes; {}", self.track.display(), track.fixes.len(), poses.heading_note)));
        let file = std::fs::File::open(&self.bearings).map_err(|e| Error::io(&self.bearings, e))?;
        let (bearings, warns) = read_bearings(&self.bearings, std::io::BufReader::new(file))?;
        warn_all(say, &warns);
        let mut bearings = select_tag(bearings, self.tag_freq_hz, &self.bearings)?;
        let span = bearings.first().zip(bearings.last()).map(|(a, b)| (a.timestamp_us, b.timestamp_us));
        let config = self.search.apply_within(&self.config, &poses, span)?;
        let mut time_offset = None;
        match self.time_offset {
            Some(TimeOffset::Seconds(dt)) => {
                shift_bearings(&mut bearings, dt);
                time_offset = Some((dt, None));
            }
            Some(TimeOffset::Auto) => {
                let bcfg = BatchConfig {
                    center_en: config.grid_center_en.unwrap_or((0.0, 0.0)),
                    size_m: config.grid_size_m,
                    ..Default::default()
                };
                let c = super::clock::estimate_clock_offset(&bearings, &poses, &config.windows, &bcfg, AUTO_RANGE_S)?;
                if c.observable(AUTO_RANGE_S) {
                    say(Said::Note(format!(
                        "time offset (estimated): {:+.2} s ± {:.2} s added to the bearings' times (95 % within \
                         {lo:+.prec$} to {hi:+.prec$} s)",
                        c.offset_s,
                        c.sd_s,
                        lo = c.interval_s.0,
                        hi = c.interval_s.1,
                        // As many decimals as the interval's width needs: never "+4 to +4 s".
                        prec = interval_decimals(c.interval_s)
                    )));
                    shift_bearings(&mut bearings, c.offset_s);
                    time_offset = Some((c.offset_s, Some(c.sd_s)));
                } else {
                    say(Said::Warning(format!(
                        "--time-offset auto: this path does not show a clock offset (the bearings fit as well with \
                         any within ±{AUTO_RANGE_S:.0} s: a straight line, or a circle at constant speed); none \
                         applied. Give --time-offset SECONDS if the clocks are known to differ"
                    )));
                }
            }
            None => {}
        }
        if let Some(w) = self.check_overlap(&bearings, &track)? {
            say(Said::Warning(w));
        }
        if matches!(poses.heading_use, crate::gps::pose::HeadingUse::CourseOverGround { .. }) {
            let north = TrackOptions { heading: crate::gps::pose::HeadingMode::North, ..self.track_options.clone() };
            if let Ok(np) = PoseTrack::new(&track, &north, &self.track.display().to_string())
                && let Some(h) = super::locate::world_frame_hint(&bearings, &poses, &np, &config)
            {
                say(Said::Warning(h));
            }
        }
        Ok(Prepared { bearings, track, poses, config, time_offset, name: self.bearings.display().to_string() })
    }

    /// Bearings and a track that do not overlap in time are refused, with both spans (the
    /// usual cause: a raw stream stamped without --start, or clocks in different zones);
    /// a small overlap gives a warning.
    fn check_overlap(&self, bearings: &[BearingRecord], track: &Track) -> Result<Option<String>> {
        let (Some(b0), Some(b1)) = (bearings.first(), bearings.last()) else { return Ok(None) };
        let (b0, b1) = (b0.timestamp_us, b1.timestamp_us);
        let (t0, t1) = track.span_us();
        let show = crate::iq::format_time_us;
        let spans = format!(
            "bearings {} span {} to {}; track {} spans {} to {}",
            self.bearings.display(),
            show(b0),
            show(b1),
            self.track.display(),
            show(t0),
            show(t1)
        );
        let inside = bearings.iter().filter(|b| (t0..=t1).contains(&b.timestamp_us)).count();
        if inside == 0 {
            return Err(Error::config(format!(
                "the bearings and the track do not overlap in time ({spans}); if one clock is off, shift the \
                 bearings with --time-offset SECONDS (or auto), or give the recording's true --start to `pddf bearings`"
            )));
        }
        Ok((inside * 2 < bearings.len()).then(|| {
            format!(
                "only {:.0} % of the bearings lie within the track's span ({spans})",
                100.0 * inside as f64 / bearings.len() as f64
            )
        }))
    }
}

/// Each line of `w` as a warning.
fn warn_all(say: &mut dyn FnMut(Said), w: &crate::error::Warnings) {
    w.lines().into_iter().for_each(|l| say(Said::Warning(l)));
}

/// Adds `dt_s` seconds to every bearing's time.
pub fn shift_bearings(bearings: &mut [BearingRecord], dt_s: f64) {
    let us = (dt_s * 1e6).round() as i64;
    bearings.iter_mut().for_each(|b| b.timestamp_us += us);
}

/// Decimals that show an interval's two ends apart: 0 for 10 s or wider, 1 down to 1 s,
/// 2 below.
fn interval_decimals((a, b): (f64, f64)) -> usize {
    let w = (b - a).abs();
    if w >= 10.0 {
        0
    } else if w >= 1.0 {
        1
    } else {
        2
    }
}

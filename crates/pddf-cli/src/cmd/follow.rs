//! `pddf locate --follow`: the online localizer on inputs that are still growing — a
//! bearings file another program appends to, and a track file or a live NMEA source on
//! TCP. Each poll fuses the new rows and writes each estimate at once, whole lines; a
//! file cut short or replaced is read again from the top, and a TCP source that drops is
//! reconnected.

use super::locate::{FormatArg, LocateArgs, MethodArg, PresetArg, check_locate_outputs, println_final};
use crate::outfile::LineFile;
use anyhow::{Result, bail};
use pddf::bearing::tail::BearingsTail;
use pddf::gps::live::LiveTrack;
use pddf::gps::{PoseTrack, load_track};
use pddf::localize::Estimate;
use pddf::localize::job::{LocateJob, TimeOffset, shift_bearings};
use pddf::localize::online::Online;
use pddf::output::{ESTIMATES_HEADER, write_estimate, write_estimate_json};
use pddf::sim::files::read_truth_position;
use std::io::Write;

/// `pddf locate --follow`: the online localizer on files that are still being written.
pub fn follow(a: &LocateArgs) -> Result<()> {
    if a.method == MethodArg::Batch || a.preset == PresetArg::Paper {
        bail!("--follow runs the default filter only (no --method batch, no --preset paper)");
    }
    if a.time_offset == Some(TimeOffset::Auto) {
        bail!("--follow takes --time-offset in seconds, not auto (estimate it once from a recorded run)");
    }
    let job = super::locate::job(a)?;
    check_locate_outputs(&job, &super::locate::outputs(a))?;
    // The track: a growing file, a live NMEA stream from tcp://HOST:PORT, or an autopilot
    // on mavlink:ADDRESS.
    let name = a.track().display().to_string();
    let feed = LiveTrack::open(&name)?;
    // A stream read while it grows: written in place, whole lines, flushed every poll.
    let mut out = LineFile::create(a.output.as_deref())?;
    let json = a.format == FormatArg::Jsonl;
    if !json {
        writeln!(out, "{ESTIMATES_HEADER}")?;
        out.flush()?;
    }
    let mut f = Follower { a, job, feed, json, out, online: None, last: None, reported: None };
    let (mut tail, mut idle, mut feed_len, poll) = (BearingsTail::new(a.bearings()), 0.0, 0usize, 0.25);
    eprintln!("pddf: following {} and {} (Ctrl-C ends)", a.bearings().display(), a.track().display());
    loop {
        let mut fresh = f.step(&mut tail)?;
        // A live NMEA source that keeps sending counts as activity too.
        if let Some(feed) = &f.feed {
            for m in feed.take_messages() {
                eprintln!("pddf: {m}");
            }
            if feed.len() != feed_len {
                feed_len = feed.len();
                fresh += 1;
            }
        }
        if crate::interrupted() {
            break;
        }
        idle = if fresh > 0 { 0.0 } else { idle + poll };
        if idle >= a.follow_timeout {
            break;
        }
        std::thread::sleep(std::time::Duration::from_secs_f64(poll));
    }
    f.finish()
}

/// The state of a followed run between polls.
struct Follower<'a> {
    a: &'a LocateArgs,
    job: LocateJob,
    feed: Option<LiveTrack>,
    json: bool,
    out: LineFile,
    online: Option<Online>,
    last: Option<(Estimate, PoseTrack)>,
    /// When the estimate last went back over the MAVLink link.
    reported: Option<std::time::Instant>,
}

impl Follower<'_> {
    /// The track as it is now (small, a fix a second: read whole each time).
    fn poses(&self) -> Option<PoseTrack> {
        let track = match &self.feed {
            Some(feed) => feed.track(self.a.track()).ok()?,
            None => load_track(self.a.track()).ok()?,
        };
        PoseTrack::new(&track, &self.job.track_options, &self.a.track().display().to_string()).ok()
    }

    /// One poll: the new rows fused, each estimate written at once; returns how many rows
    /// and estimates there were (0: nothing new).
    fn step(&mut self, tail: &mut BearingsTail) -> Result<usize> {
        let Some(poses) = self.poses() else { return Ok(0) };
        let (rows, warns) = tail.poll(&mut |m| eprintln!("pddf: {m}"))?;
        for w in warns.lines() {
            eprintln!("pddf: warning: {w}");
        }
        let mut rows = pddf::bearing::select_tag(rows, self.a.tag_freq, self.a.bearings())?;
        if let Some(TimeOffset::Seconds(dt)) = self.a.time_offset {
            shift_bearings(&mut rows, dt);
        }
        // Even with no new rows, a grown track may now cover bearings already waiting.
        if !tail.started() {
            return Ok(0);
        }
        if self.online.is_none() {
            self.online = Some(Online::new(&self.job.search.apply(&self.job.config, &poses)?));
        }
        let Some(on) = self.online.as_mut() else { unreachable!() };
        let made = on.push(&rows, &poses);
        let fresh = rows.len() + made.len();
        self.write(made, &poses)?;
        Ok(fresh)
    }

    /// Writes estimates as the chosen format has them, whole lines, flushed.
    fn write(&mut self, made: Vec<Estimate>, poses: &PoseTrack) -> Result<()> {
        for e in made {
            let lop = poses.position_near(e.t_us).map(|from| pddf::localize::range::line_of_position(&e, from));
            if self.json {
                write_estimate_json(&mut self.out, &poses.frame, &e, lop.as_ref())?
            } else {
                write_estimate(&mut self.out, &poses.frame, &e, lop.as_ref())?
            }
            self.last = Some((e, poses.clone()));
        }
        self.out.flush()?;
        if self.reported.is_none_or(|t| t.elapsed().as_secs_f64() >= 1.0) {
            self.report_back();
        }
        Ok(())
    }

    /// The latest estimate to the autopilot's link, for its ground station (a track from
    /// `mavlink:ADDRESS`; docs/reference.md, "Live from the autopilot").
    fn report_back(&mut self) {
        let (Some(m), Some((e, poses))) = (self.feed.as_ref().and_then(|f| f.mavlink()), &self.last) else { return };
        m.send_estimate(&crate::cmd::tag_report(0, e, poses, self.a.tag_freq, self.job.track_options.tag_alt_m));
        self.reported = Some(std::time::Instant::now());
    }

    /// The input has ended (or a signal came): the windows still open are closed and
    /// fused, and the final estimate said.
    fn finish(mut self) -> Result<()> {
        if let (Some(mut on), Some(poses)) = (self.online.take(), self.poses()) {
            let made = on.finish(&poses);
            self.write(made, &poses)?;
        }
        self.out.flush()?;
        // The final estimate goes back too, whenever the last one went.
        self.report_back();
        let Some((e, poses)) = self.last else {
            bail!("--follow: no estimate was made (no bearings covered by the track)")
        };
        let (lat, lon) = poses.frame.latlon(e.east_m, e.north_m);
        println_final(lat, lon, &e, &e.ellipse95());
        if let Some(p) = &self.a.truth {
            let (te, tn) = read_truth_position(p).map(|(la, lo)| poses.frame.en(la, lo))?;
            let (dx, dy) = (e.east_m - te, e.north_m - tn);
            eprintln!("pddf: error against truth: {:.2} m (east {dx:+.2}, north {dy:+.2})", dx.hypot(dy));
        }
        Ok(())
    }
}

//! The source → hub → localizer loop of `pddf serve`: rows from a replayed or followed
//! bearings file, each recorded in the hub with its pose, grouped by tag, fused by the
//! tag's online localizer a quarter second at a time, its pulses found; estimates,
//! ellipses and clouds back into the hub; Cursor-on-Target out where asked.

use super::{Cot, MAX_TAGS, ServeArgs, tag_name};
use crate::cmd::locate::FrameArg;
use anyhow::{Result, bail};
use pddf::bearing::BearingRecord;
use pddf::gps::pose::HeadingMode;
use pddf::gps::{PoseTrack, TrackOptions, load_track};
use pddf::localize::Estimate;
use pddf::localize::job::Search;
use pddf::localize::locate::LocateConfig;
use pddf::localize::online::Online;
use pddf::output::live::{self as hub, BearingEvent, EstimateEvent, Hub, PoseEvent};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// One tag's share of the loop.
#[derive(Default)]
struct TagRun {
    /// Its localizer, built once the track is known.
    online: Option<Online>,
    /// Its rows not yet fused.
    queue: Vec<BearingRecord>,
    /// Its pulses (a pulsed tag's), from its rows.
    pulses: pddf::bearing::PulseDetector,
}

/// The source → hub → localizer loop.
pub(super) struct Pipeline<'a> {
    a: &'a ServeArgs,
    hub: Arc<Hub>,
    cot: Option<Cot>,
    /// Each tag's localizer, queue and pulse detector, by the hub's tag index.
    tags: Vec<TagRun>,
    /// When the last CoT estimate and bearing went out (the host's clock: at most one of
    /// each a second, at any replay speed).
    last_cot: Option<Instant>,
    last_cot_bearing: Option<Instant>,
    /// With a track from `mavlink:ADDRESS`: the link, to send each tag's estimate back
    /// (once a second at most per tag).
    gcs: Option<(pddf::gps::mavlink::MavFeed, Vec<Option<Instant>>)>,
    /// The planner's geofence (lat, lon), and when each tag's plan was last made.
    fence: Option<Vec<(f64, f64)>>,
    planned: Vec<Option<Instant>>,
}

/// A tag's next leg is planned again at most this often (the host's clock).
const PLAN_EVERY: Duration = Duration::from_secs(2);

/// Whether a CoT event of a kind last sent at `last` may go now (one a second at most).
fn cot_due(last: Option<Instant>) -> bool {
    last.is_none_or(|t| t.elapsed() >= Duration::from_secs(1))
}

impl<'a> Pipeline<'a> {
    pub(super) fn new(a: &'a ServeArgs, hub: Arc<Hub>, cot: Option<Cot>, fence: Option<Vec<(f64, f64)>>) -> Self {
        Pipeline {
            a,
            hub,
            cot,
            tags: Vec::new(),
            last_cot: None,
            last_cot_bearing: None,
            gcs: None,
            fence,
            planned: Vec::new(),
        }
    }

    /// Sends the plan's leg end to the autopilot as a guided target (`--guide`; the first
    /// tag's plan only): where the link, the vehicle's altitude above home and the
    /// geofence allow, and the point is inside the fence (checked again here, in the
    /// track's frame, whatever the planner said).
    fn guide(&mut self, plan: &serde_json::Value, poses: &PoseTrack) {
        let Some((link, _)) = &self.gcs else { return };
        let Some(fence) = &self.fence else { return };
        let end = plan["waypoints"].as_array().and_then(|w| w.last());
        let Some((lat, lon)) = end.and_then(|w| Some((w["lat_deg"].as_f64()?, w["lon_deg"].as_f64()?))) else {
            return;
        };
        let poly: Vec<(f64, f64)> = fence.iter().map(|&(la, lo)| poses.frame.en(la, lo)).collect();
        let (e, n) = poses.frame.en(lat, lon);
        if !pddf::plan::inside(&poly, e, n) {
            eprintln!("pddf serve: guided target {lat:.7},{lon:.7} is outside the geofence: not sent");
            return;
        }
        let Some(alt) = link.relative_alt_m() else { return };
        link.send_guided_target(lat, lon, alt);
    }

    /// Plans tag `k`'s next leg from its localizer's estimate `e` (at most every
    /// [`PLAN_EVERY`]): into the hub for the page and `/plan.json`. A plan that cannot be
    /// made (no leg inside the fence, the vehicle outside it) takes the old one off the
    /// page, and says why once.
    fn plan(&mut self, k: usize, e: &Estimate, poses: &PoseTrack) {
        if self.a.plan.no_plan {
            return;
        }
        self.planned.resize(self.planned.len().max(k + 1), None);
        if self.planned[k].is_some_and(|t| t.elapsed() < PLAN_EVERY) {
            return;
        }
        let Some(online) = self.tags.get(k).and_then(|t| t.online.as_ref()) else { return };
        let Some(info_per_s) = online.information_rate() else { return };
        let first = self.planned[k].is_none();
        self.planned[k] = Some(Instant::now());
        let cloud = online.cloud(400);
        let from = crate::cmd::plan::PlanFrom {
            estimate: e,
            cloud: &cloud,
            info_per_s,
            heading_offset: true,
            poses,
            now_us: e.t_us,
            speed: self.a.plan.vehicle_speed,
        };
        match crate::cmd::plan::plan_json(&from, &self.a.plan.planner, self.fence.as_deref()) {
            Ok((json, _)) => {
                if self.a.plan.guide && k == 0 {
                    self.guide(&json, poses);
                }
                self.hub.plan(k, Some(json))
            }
            Err(err) => {
                if first || self.hub.plan_of(k).is_some() {
                    eprintln!("pddf serve: no plan for tag {k}: {err:#}");
                }
                self.hub.plan(k, None);
            }
        }
    }

    fn track_options(&self) -> TrackOptions {
        let heading = if self.a.bearing_frame == FrameArg::World { HeadingMode::North } else { HeadingMode::Auto };
        self.a.attitude.apply(TrackOptions { heading, ..Default::default() })
    }

    /// Tag `k`'s share of the loop (made when the tag is first heard).
    fn tag(&mut self, k: usize) -> &mut TagRun {
        if self.tags.len() <= k {
            self.tags.resize_with(k + 1, TagRun::default);
        }
        &mut self.tags[k]
    }

    /// Tag `k`'s localizer, built once the track is known (its search square from the
    /// track).
    fn online(&mut self, k: usize, poses: &PoseTrack) -> Result<&mut Online> {
        let (particles, seed) = (self.a.particles, self.a.seed);
        let t = self.tag(k);
        if t.online.is_none() {
            let cfg = Search::default().apply(&LocateConfig { particles, seed, ..Default::default() }, poses)?;
            t.online = Some(Online::new(&cfg));
        }
        Ok(t.online.as_mut().expect("just built"))
    }

    /// Which tag a row is of: by its `tag_hz` (within 1 kHz), a new one when the file
    /// holds a tag not yet seen and none were named (up to [`MAX_TAGS`]); `None` for a
    /// tag not asked for.
    fn tag_of(&self, hz: Option<f64>) -> Option<usize> {
        let Some(f) = hz else { return Some(0) };
        let known: Vec<f64> = self.hub.live().tags.iter().map(|t| t.freq_hz).collect();
        if let Some(k) = known.iter().position(|t| (t - f).abs() < 1e3) {
            return Some(k);
        }
        if !self.a.tag_freq.is_empty() {
            return None;
        }
        if known == [0.0] {
            self.hub.set_freq(0, f, self.a.name.is_empty().then(|| tag_name(&[], 0, f)));
            return Some(0);
        }
        (known.len() < MAX_TAGS).then(|| self.hub.add_tag(tag_name(&self.a.name, known.len(), f), f))
    }

    /// Feeds a row to tag `k`'s pulse detector; a pulse that ends goes to the hub.
    fn detect_pulses(&mut self, k: usize, r: &BearingRecord) {
        let mut out = Vec::new();
        self.tag(k).pulses.process(&r.as_estimate(), &mut out);
        for p in out {
            self.hub.pulse(
                k,
                hub::PulseEvent {
                    start_us: p.start_us,
                    width_ms: p.width_s() * 1e3,
                    snr_db: p.snr_db_1khz,
                    bearing_deg: p.bearing_deg,
                    period_s: p.period_s,
                },
            );
        }
    }

    /// Takes rows: each recorded for the page, and queued for its tag's localizer, which
    /// runs on a quarter second (of the run's time) of rows at a time, or on all queued
    /// when `flush`.
    fn take(
        &mut self,
        rows: impl IntoIterator<Item = BearingRecord>,
        poses: Option<&PoseTrack>,
        flush: bool,
    ) -> Result<()> {
        for r in rows {
            let Some(k) = self.tag_of(r.tag_hz) else { continue };
            self.record(k, &r, poses);
            self.detect_pulses(k, &r);
            self.tag(k).queue.push(r);
        }
        let Some(p) = poses else { return Ok(()) };
        for k in 0..self.tags.len() {
            let q = &self.tags[k].queue;
            let due = q.last().zip(q.first()).is_some_and(|(l, f)| l.timestamp_us - f.timestamp_us >= 250_000);
            // Rows the localizer holds for poses still to come are fused as the track grows,
            // with no new row (a whole bearings file ahead of a live track).
            let held = self.tags[k].online.as_ref().is_some_and(|o| o.pending() > 0);
            if (flush || due) && (!q.is_empty() || flush && held) {
                let batch = std::mem::take(&mut self.tags[k].queue);
                let made = self.online(k, p)?.push(&batch, p);
                self.publish(k, &made, p);
            }
        }
        Ok(())
    }

    /// Records row `r` of tag `k` into the hub, with the platform's pose where the track
    /// has one; the needle (the robust summary of the last second, not the row) goes out
    /// as a CoT bearing line once a second at most, when it is confident.
    fn record(&mut self, k: usize, r: &BearingRecord, poses: Option<&PoseTrack>) {
        self.hub.bearing(BearingEvent::of(k, r, poses, self.a.bearing_frame == FrameArg::World));
        if let Some(p) = poses
            && let Some(q) = p.pose_at(r.timestamp_us)
        {
            let (lat, lon) = p.frame.latlon(q.east_m, q.north_m);
            self.hub.pose(PoseEvent { t_us: r.timestamp_us, lat, lon, heading_deg: q.heading_rad.to_degrees() });
        }
        if self.cot.is_some() && cot_due(self.last_cot_bearing) {
            // One lock, released before sending (the hub's lock is not re-entrant).
            let (rep, name) = {
                let l = self.hub.live();
                (l.station_report(k), l.tags.get(k).map(|t| t.name.clone()).unwrap_or_default())
            };
            if let (Some(cot), Some(rep)) = (&self.cot, rep.filter(|r| r.confidence >= 0.5)) {
                cot.send(&pddf::output::feeds::cot_bearing(&rep, &name, 2000.0, hub::now_us()));
                self.last_cot_bearing = Some(Instant::now());
            }
        }
    }

    /// Publishes the newest of tag `k`'s `made` (estimates in time order) with its cloud:
    /// at the posterior's mode where it has one ([`Online::shown`]).
    fn publish(&mut self, k: usize, made: &[Estimate], poses: &PoseTrack) {
        let Some(e) = made.iter().rev().find(|e| pddf::output::is_finite_estimate(e)) else { return };
        let online = self.tags.get(k).and_then(|t| t.online.as_ref());
        let e = &online.map_or(*e, |o| o.shown(e));
        if !pddf::output::is_finite_estimate(e) {
            return;
        }
        let line = poses.position_near(e.t_us).map(|from| pddf::localize::range::line_of_position(e, from));
        let (ev, ring) = EstimateEvent::of(e, &poses.frame, line.as_ref());
        let cloud = online.map(|o| o.cloud(hub::CLOUD_POINTS)).unwrap_or_default();
        let cloud = cloud.into_iter().map(|p| hub::lonlat(&poses.frame, p)).collect();
        let noise = match online.and_then(|o| o.noise()) {
            Some((n, learned)) => format!(
                "bearing error at least {:.1}°, {:.0} % wild ({})",
                n.floor_rad.to_degrees(),
                100.0 * n.outlier,
                if learned { "learned from the bearings so far" } else { "a cautious fixed model" }
            ),
            None => "no estimate yet".into(),
        };
        self.hub.estimate(k, ev, ring, cloud, noise);
        self.plan(k, e, poses);
        if let Some((link, sent)) = &mut self.gcs {
            sent.resize(sent.len().max(k + 1), None);
            if sent[k].is_none_or(|t| t.elapsed().as_secs_f64() >= 1.0) {
                let hz = self.a.tag_freq.get(k).copied();
                link.send_estimate(&crate::cmd::tag_report(k, e, poses, hz, self.a.attitude.tag_alt));
                sent[k] = Some(Instant::now());
            }
        }
        if let Some(cot) = &self.cot
            && cot_due(self.last_cot)
        {
            let name = self.hub.live().tags.get(k).map(|t| t.name.clone()).unwrap_or_default();
            cot.send(&pddf::output::feeds::cot_estimate(&name, &ev, hub::now_us()));
            self.last_cot = Some(Instant::now());
        }
    }

    /// A recorded run, at its own pace times `--speed`.
    pub(super) fn replay(&mut self, path: &std::path::Path) -> Result<()> {
        let name = self.a.track.display().to_string();
        if name.starts_with("tcp://") || name.starts_with("mavlink:") {
            bail!("--replay takes a track file, not a live source ({name})");
        }
        let track = load_track(&self.a.track)?;
        for w in track.warnings.lines() {
            eprintln!("pddf: warning: {w}");
        }
        let poses = PoseTrack::new(&track, &self.track_options(), &name)?;
        std::fs::File::open(path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        // Read a megabyte at a time: a recording of days replays in bounded memory.
        let mut tail = pddf::bearing::tail::BearingsTail::new(path).with_max_bytes(1 << 20);
        let (mut t0, start) = (None, Instant::now());
        loop {
            let (rows, warns) = tail.poll(&mut |m| eprintln!("pddf: {m}"))?;
            for w in warns.lines() {
                eprintln!("pddf: warning: {w}");
            }
            if rows.is_empty() && warns.lines().is_empty() {
                break;
            }
            for r in rows {
                if crate::interrupted() {
                    return Ok(());
                }
                let t = r.timestamp_us;
                let first = *t0.get_or_insert(t);
                if self.a.speed > 0.0 {
                    let due = Duration::from_secs_f64(((t - first) as f64 * 1e-6 / self.a.speed).max(0.0));
                    if let Some(wait) = due.checked_sub(start.elapsed()) {
                        std::thread::sleep(wait);
                    }
                }
                self.take(std::iter::once(r), Some(&poses), false)?;
            }
        }
        if t0.is_none() {
            bail!("{}: no bearings to replay", path.display());
        }
        self.take(std::iter::empty(), Some(&poses), true)?;
        for k in 0..self.tags.len() {
            let made = self.online(k, &poses)?.finish(&poses);
            self.publish(k, &made, &poses);
        }
        Ok(())
    }

    /// Rows made in this process (`pddf live --serve`), with a track file that may grow
    /// or a live NMEA source (re-read every poll, as [`Pipeline::follow`] does), until
    /// their sender is dropped or Ctrl-C; then every tag's last estimate.
    pub(super) fn fed(&mut self, rx: std::sync::mpsc::Receiver<BearingRecord>) -> Result<()> {
        use std::sync::mpsc::RecvTimeoutError;
        let name = self.a.track.display().to_string();
        let feed = pddf::gps::live::LiveTrack::open(&name)?;
        self.gcs = feed.as_ref().and_then(|f| f.mavlink()).map(|m| (m.clone(), Vec::new()));
        let load = |p: &Self| {
            let track = match &feed {
                Some(f) => f.track(&p.a.track).ok(),
                None => load_track(&p.a.track).ok(),
            };
            track.and_then(|t| PoseTrack::new(&t, &p.track_options(), &name).ok())
        };
        let mut rows = Vec::new();
        let mut poses = load(self);
        let mut polled = Instant::now();
        let mut open = true;
        while open && !crate::interrupted() {
            match rx.recv_timeout(Duration::from_millis(100)) {
                Ok(r) => rows.push(r),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => open = false,
            }
            rows.extend(rx.try_iter());
            if polled.elapsed() >= Duration::from_millis(100) || !open {
                poses = load(self).or(poses);
                polled = Instant::now();
                self.take(std::mem::take(&mut rows), poses.as_ref(), true)?;
            }
        }
        if crate::interrupted() {
            return Ok(());
        }
        let Some(poses) = poses else {
            bail!("{name}: no track to fuse the bearings with");
        };
        for k in 0..self.tags.len() {
            let made = self.online(k, &poses)?.finish(&poses);
            self.publish(k, &made, &poses);
        }
        Ok(())
    }

    /// A bearings file that grows, with a track file or a live NMEA source: read on
    /// after any pause, and from the top again when the file is replaced or truncated
    /// ([`pddf::bearing::tail::BearingsTail`]); ends at Ctrl-C, or after
    /// `--follow-timeout` s without a new row where that is given.
    pub(super) fn follow(&mut self, path: &std::path::Path) -> Result<()> {
        let name = self.a.track.display().to_string();
        let feed = pddf::gps::live::LiveTrack::open(&name)?;
        self.gcs = feed.as_ref().and_then(|f| f.mavlink()).map(|m| (m.clone(), Vec::new()));
        let mut tail = pddf::bearing::tail::BearingsTail::new(path);
        let mut last_row = Instant::now();
        let mut messages = 0;
        let poll = Duration::from_millis(100);
        while !crate::interrupted() {
            let track = match &feed {
                Some(f) => f.track(&self.a.track).ok(),
                None => load_track(&self.a.track).ok(),
            };
            let poses = track.and_then(|t| PoseTrack::new(&t, &self.track_options(), &name).ok());
            let (rows, warns) = tail.poll(&mut |m| eprintln!("pddf: {m}"))?;
            for w in warns.lines() {
                eprintln!("pddf: warning: {w}");
            }
            // A MAVLink link that keeps sending counts as activity, as rows do.
            let heard = feed.as_ref().and_then(|f| f.mavlink()).map_or(0, |m| m.len());
            if !rows.is_empty() || heard > messages {
                last_row = Instant::now();
                messages = heard;
            }
            self.take(rows, poses.as_ref(), true)?;
            if self.a.follow_timeout.is_some_and(|t| last_row.elapsed().as_secs_f64() >= t) {
                break;
            }
            std::thread::sleep(poll);
        }
        Ok(())
    }
}

//! MAVLink as a track: telemetry logs (`.tlog`) and a live link to the autopilot.
//!
//! Messages are decoded by the `mavlink` crate (common dialect, MAVLink 1 and 2). What is
//! read (docs/reference.md, "Flight logs"), from the first system that sends a position:
//! - **position** from `GLOBAL_POSITION_INT` (`lat`, `lon` in 1e-7 degrees, `alt` in mm
//!   above mean sea level);
//! - **attitude** from `ATTITUDE_QUATERNION` (`q1..q4`, body to NED) where the vehicle
//!   sends it, else `ATTITUDE` (roll, pitch, yaw in radians), every message;
//! - **home** altitude from `HOME_POSITION`;
//! - **time** from `SYSTEM_TIME` (`time_unix_usec` against `time_boot_ms`).
//!
//! **Time.** Positions and attitudes carry the autopilot's `time_boot_ms`. The boot clock
//! is put on UTC by the median of `time_unix_usec − time_boot_ms` over the `SYSTEM_TIME`
//! messages whose UNIX time is set (the autopilot has GPS time). Without one, by the
//! `TIMESYNC` round trips of a live link (the autopilot's clock against this host's, half
//! the round trip taken as the delay); else by the time each message was received (a
//! tlog's own stamps, or this host's clock on a live link), late by the link's latency.
//!
//! **A tlog** is what a ground station records: each message after the 8-byte big-endian
//! UNIX time in µs at which it arrived. A tlog cut short reads up to the last whole
//! message, with a warning naming the byte; a message that cannot be decoded (another
//! dialect's, a bad checksum) is counted and skipped; bytes that are not a MAVLink frame
//! after a stamp are an error naming the byte.

use super::attitude::{AttitudeSample, Quat};
use super::{Fix, Track};
use crate::error::{Error, Result};
use ::mavlink::dialects::common::MavMessage;
use std::path::Path;

/// Whether `head` starts like a tlog: a UNIX time in µs between 2005 and 2100 (big-endian),
/// then a MAVLink 1 or 2 frame's start byte.
pub fn starts_like_tlog(head: &[u8]) -> bool {
    head.len() >= 9
        && (1_100_000_000_000_000..4_100_000_000_000_000).contains(&u64::from_be_bytes(head[..8].try_into().unwrap()))
        && matches!(head[8], 0xFE | 0xFD)
}

/// MAVLink messages gathered into a track, as they arrive (a tlog read, a live link).
#[derive(Debug, Clone, Default)]
pub struct MavTrack {
    /// The system whose messages are read: the first that sends a position.
    sysid: Option<u32>,
    /// `(time_boot_ms, lat, lon, alt_m)`.
    fixes: Vec<(u32, f64, f64, f64)>,
    /// From `ATTITUDE_QUATERNION`.
    quats: Vec<(u32, Quat)>,
    /// From `ATTITUDE`.
    eulers: Vec<(u32, Quat)>,
    /// `SYSTEM_TIME`'s UTC − boot, µs.
    utc_offsets: Vec<i64>,
    /// `TIMESYNC`'s host − boot, µs (live links).
    sync_offsets: Vec<i64>,
    /// Receive time − boot, µs.
    recv_offsets: Vec<i64>,
    home_alt_m: Option<f64>,
    /// The newest `GLOBAL_POSITION_INT`'s altitude above home, m.
    relative_alt_m: Option<f64>,
    /// Messages read, and those from another system.
    pub messages: usize,
}

impl MavTrack {
    /// Takes one message from system `sysid`, received at `recv_us` (UNIX µs).
    pub fn take(&mut self, sysid: u32, m: &MavMessage, recv_us: Option<i64>) {
        self.messages += 1;
        if let MavMessage::GLOBAL_POSITION_INT(_) = m
            && self.sysid.is_none()
        {
            self.sysid = Some(sysid);
        }
        if self.sysid.is_some_and(|s| s != sysid) {
            return;
        }
        let boot = match m {
            MavMessage::GLOBAL_POSITION_INT(p) => {
                let (lat, lon) = (p.lat as f64 * 1e-7, p.lon as f64 * 1e-7);
                if (lat != 0.0 || lon != 0.0) && lat.abs() <= 90.0 && lon.abs() <= 180.0 {
                    self.fixes.push((p.time_boot_ms, lat, lon, p.alt as f64 * 1e-3));
                    self.relative_alt_m = Some(p.relative_alt as f64 * 1e-3);
                }
                Some(p.time_boot_ms)
            }
            MavMessage::ATTITUDE_QUATERNION(a) => {
                if let Some(q) = Quat([a.q1, a.q2, a.q3, a.q4].map(f64::from)).normalized() {
                    self.quats.push((a.time_boot_ms, q));
                }
                Some(a.time_boot_ms)
            }
            MavMessage::ATTITUDE(a) => {
                let (r, p, y) = (a.roll as f64, a.pitch as f64, a.yaw as f64);
                if r.is_finite() && p.is_finite() && y.is_finite() {
                    self.eulers.push((a.time_boot_ms, Quat::from_euler(r, p, y)));
                }
                Some(a.time_boot_ms)
            }
            MavMessage::SYSTEM_TIME(t) => {
                // Before the autopilot has GPS time, time_unix_usec is 0 (or its boot).
                if t.time_unix_usec > 1_100_000_000_000_000 {
                    self.utc_offsets.push(t.time_unix_usec as i64 - t.time_boot_ms as i64 * 1000);
                }
                Some(t.time_boot_ms)
            }
            MavMessage::HOME_POSITION(h) => {
                self.home_alt_m = Some(h.altitude as f64 * 1e-3);
                None
            }
            _ => None,
        };
        if let (Some(b), Some(r)) = (boot, recv_us) {
            self.recv_offsets.push(r - b as i64 * 1000);
        }
    }

    /// A `TIMESYNC` round trip: the autopilot's boot clock `their_ns` answered a request
    /// sent at `sent_us` and received at `recv_us` (this host's UNIX µs).
    pub fn timesync(&mut self, their_ns: i64, sent_us: i64, recv_us: i64) {
        let rtt = recv_us - sent_us;
        if (0..1_000_000).contains(&rtt) && their_ns > 0 {
            self.sync_offsets.push((sent_us + recv_us) / 2 - their_ns / 1000);
        }
    }

    /// Positions received so far.
    pub fn fixes(&self) -> usize {
        self.fixes.len()
    }

    /// The boot clock's offset to UTC, µs, and how it was found.
    fn offset(&self) -> Option<(i64, &'static str)> {
        let median = |v: &[i64]| {
            let mut v = v.to_vec();
            v.sort_unstable();
            v.get(v.len() / 2).copied()
        };
        median(&self.utc_offsets)
            .map(|o| (o, "SYSTEM_TIME"))
            .or_else(|| median(&self.sync_offsets).map(|o| (o, "TIMESYNC with this host's clock")))
            .or_else(|| median(&self.recv_offsets).map(|o| (o, "the time each message was received")))
    }

    /// What has arrived, as a track; `path` names it in messages. An error without a
    /// position.
    pub fn track(&self, path: &Path) -> Result<Track> {
        if self.fixes.is_empty() {
            return Err(Error::format(path, "no GLOBAL_POSITION_INT with a position: no track"));
        }
        let (offset, how) = self.offset().ok_or_else(|| Error::format(path, "no time to put the boot clock on"))?;
        let utc = |boot_ms: u32| boot_ms as i64 * 1000 + offset;
        let mut track = Track::default();
        for &(b, lat, lon, alt) in &self.fixes {
            track.fixes.push(Fix { timestamp_us: utc(b), lat_deg: lat, lon_deg: lon, alt_m: Some(alt) });
        }
        let (att, from) =
            if self.quats.is_empty() { (&self.eulers, "ATTITUDE") } else { (&self.quats, "ATTITUDE_QUATERNION") };
        track.attitudes = att.iter().map(|&(b, q)| AttitudeSample { timestamp_us: utc(b), q }).collect();
        track.attitude_source = (!att.is_empty()).then(|| {
            format!(
                "MAVLink {from} ({} messages; boot clock on UTC by {how}, {:+.3} s)",
                att.len(),
                offset as f64 * 1e-6
            )
        });
        track.home_alt_m = self.home_alt_m;
        Ok(track)
    }
}

/// The length of the MAVLink frame at the start of `b` (its first bytes: start, length,
/// and for MAVLink 2 the flags), or `None` when `b[0]` starts none.
fn frame_len(b: &[u8]) -> Option<usize> {
    match b[0] {
        0xFE => Some(8 + b[1] as usize),
        0xFD => Some(12 + b[1] as usize + if b[2] & 1 != 0 { 13 } else { 0 }),
        _ => None,
    }
}

/// Reads a tlog file as a track (see the module docs).
pub fn load_tlog(path: &Path) -> Result<Track> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    read_tlog(path, &bytes)
}

/// [`load_tlog`] of bytes held in memory.
pub fn read_tlog(path: &Path, bytes: &[u8]) -> Result<Track> {
    let name = path.display();
    let mut got = MavTrack::default();
    let (mut at, mut undecoded) = (0usize, 0usize);
    let mut cut = None;
    while at < bytes.len() {
        if bytes.len() - at < 11 {
            cut = Some(at);
            break;
        }
        let stamp = u64::from_be_bytes(bytes[at..at + 8].try_into().unwrap()) as i64;
        let Some(len) = frame_len(&bytes[at + 8..]) else {
            return Err(Error::format(
                path,
                format!("byte {}: not a MAVLink frame (start byte 0x{:02X}) after a time stamp", at + 8, bytes[at + 8]),
            ));
        };
        let frame = &bytes[at + 8..];
        if frame.len() < len {
            cut = Some(at);
            break;
        }
        let mut r = ::mavlink::MavlinkReader::new(&frame[..len]);
        match r.read_any_message::<MavMessage>() {
            Ok((h, m)) => got.take(h.system_id, &m, Some(stamp)),
            Err(_) => undecoded += 1,
        }
        at += 8 + len;
    }
    let mut track = got.track(path)?;
    if let Some(c) = cut {
        track.warnings.push(format!(
            "{name}: the log is cut short at byte {} (the message from byte {c} is incomplete); read up to byte {c}",
            bytes.len()
        ));
    }
    if undecoded > 0 {
        track.warnings.push(format!(
            "{name}: {undecoded} messages not decoded (a bad checksum, or not in the common dialect); skipped"
        ));
    }
    Ok(track)
}

/// What the localizer says of one tag, for the ground station ([`MavFeed::send_estimate`]).
#[derive(Debug, Clone, PartialEq)]
pub struct TagReport {
    /// Which tag (0, 1, …): its ADS-B address and call sign (`TAG1`, …) follow from it.
    pub index: usize,
    /// The estimate, degrees.
    pub lat_deg: f64,
    /// The estimate, degrees.
    pub lon_deg: f64,
    /// The tag's altitude, m above mean sea level, where known.
    pub alt_m: Option<f64>,
    /// The 95 % ellipse's semi-axes, m, and its major axis's azimuth, degrees.
    pub ellipse_m: (f64, f64, f64),
    /// The tag's frequency, Hz, where known.
    pub tag_hz: Option<f64>,
}

/// A guided target for the autopilot of system `target_system`: fly to (`lat_deg`,
/// `lon_deg`) at `rel_alt_m` above home (`SET_POSITION_TARGET_GLOBAL_INT` in
/// `MAV_FRAME_GLOBAL_RELATIVE_ALT` (the `_INT` name is deprecated), position only: velocity, acceleration and yaw
/// ignored), to its autopilot component (1). ArduPilot and PX4 follow it in their guided
/// (offboard) modes only; in any other mode they ignore it.
pub fn guided_target_message(target_system: u8, lat_deg: f64, lon_deg: f64, rel_alt_m: f64) -> MavMessage {
    use ::mavlink::dialects::common::{MavFrame, PositionTargetTypemask as M, SET_POSITION_TARGET_GLOBAL_INT_DATA};
    let ignore = M::POSITION_TARGET_TYPEMASK_VX_IGNORE
        | M::POSITION_TARGET_TYPEMASK_VY_IGNORE
        | M::POSITION_TARGET_TYPEMASK_VZ_IGNORE
        | M::POSITION_TARGET_TYPEMASK_AX_IGNORE
        | M::POSITION_TARGET_TYPEMASK_AY_IGNORE
        | M::POSITION_TARGET_TYPEMASK_AZ_IGNORE
        | M::POSITION_TARGET_TYPEMASK_YAW_IGNORE
        | M::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE;
    MavMessage::SET_POSITION_TARGET_GLOBAL_INT(SET_POSITION_TARGET_GLOBAL_INT_DATA {
        time_boot_ms: 0,
        lat_int: (lat_deg * 1e7).round() as i32,
        lon_int: (lon_deg * 1e7).round() as i32,
        alt: rel_alt_m as f32,
        vx: 0.0,
        vy: 0.0,
        vz: 0.0,
        afx: 0.0,
        afy: 0.0,
        afz: 0.0,
        yaw: 0.0,
        yaw_rate: 0.0,
        type_mask: ignore,
        target_system,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
    })
}

/// The messages that carry a tag's estimate to a stock ground station: an `ADSB_VEHICLE`
/// (QGroundControl and Mission Planner draw ADS-B traffic on their maps, labelled by call
/// sign) and a `STATUSTEXT` (their message panels) with the 95 % ellipse.
pub fn report_messages(r: &TagReport) -> [MavMessage; 2] {
    use ::mavlink::dialects::common::{
        ADSB_VEHICLE_DATA, AdsbAltitudeType, AdsbEmitterType, AdsbFlags, MavSeverity, STATUSTEXT_DATA,
    };
    let call = format!("TAG{}", r.index + 1);
    let mut flags = AdsbFlags::ADSB_FLAGS_VALID_COORDS | AdsbFlags::ADSB_FLAGS_VALID_CALLSIGN;
    if r.alt_m.is_some() {
        flags |= AdsbFlags::ADSB_FLAGS_VALID_ALTITUDE;
    }
    let adsb = ADSB_VEHICLE_DATA {
        // A self-assigned ICAO address (0xF0xxxx is not allotted to any state).
        ICAO_address: 0xF0_0000 + r.index as u32,
        lat: (r.lat_deg * 1e7).round() as i32,
        lon: (r.lon_deg * 1e7).round() as i32,
        altitude: (r.alt_m.unwrap_or(0.0) * 1e3).round() as i32,
        heading: 0,
        hor_velocity: 0,
        ver_velocity: 0,
        flags,
        squawk: 0,
        altitude_type: AdsbAltitudeType::ADSB_ALTITUDE_TYPE_GEOMETRIC,
        callsign: call.as_str().into(),
        emitter_type: AdsbEmitterType::ADSB_EMITTER_TYPE_POINT_OBSTACLE,
        tslc: 1,
    };
    let (a, b, o) = r.ellipse_m;
    let mhz = r.tag_hz.map(|f| format!(" {:.3}", f * 1e-6)).unwrap_or_default();
    let mut text = format!("pddf {call}{mhz} {:.6},{:.6} 95% {a:.0}x{b:.0}m {o:.0}deg", r.lat_deg, r.lon_deg);
    text.truncate(50);
    let status = STATUSTEXT_DATA { severity: MavSeverity::MAV_SEVERITY_INFO, text: text.as_str().into() };
    [MavMessage::ADSB_VEHICLE(adsb), MavMessage::STATUSTEXT(status)]
}

type Conn = ::mavlink::Connection<MavMessage>;

/// A live MAVLink link to an autopilot (`mavlink:ADDRESS`, ADDRESS as the `mavlink` crate
/// writes it: `udpin:HOST:PORT`, `udpout:HOST:PORT`, `tcpout:HOST:PORT`,
/// `serial:DEVICE:BAUD`). A reader thread gathers the messages into a [`MavTrack`];
/// another, once a second, sends a heartbeat (as an onboard computer of the vehicle), a
/// `TIMESYNC` request, and until the streams arrive fast enough, `SET_MESSAGE_INTERVAL`
/// requests for `GLOBAL_POSITION_INT` at 10 Hz, `ATTITUDE` and `ATTITUDE_QUATERNION` at
/// 50 Hz and `SYSTEM_TIME` at 1 Hz; whatever rate arrives is used. A link that fails
/// (a TCP connection closed, a serial port gone) is reopened with a backoff (0.5 s
/// doubling to 10 s); one that falls silent for 3 s is said to, and its return too.
/// Nothing that arrives is dropped.
#[derive(Clone)]
pub struct MavFeed {
    got: std::sync::Arc<std::sync::Mutex<MavTrack>>,
    messages: std::sync::Arc<std::sync::Mutex<Vec<String>>>,
    conn: std::sync::Arc<std::sync::Mutex<Option<std::sync::Arc<Conn>>>>,
    sysid: std::sync::Arc<std::sync::atomic::AtomicU32>,
    address: String,
}

fn now_us() -> i64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_micros() as i64)
}

/// This process's component id on the link: an onboard computer (MAV_COMP_ID_ONBOARD_COMPUTER).
const COMPONENT: u8 = 191;

impl MavFeed {
    /// Opens the link (an error if ADDRESS cannot be read or opened at all), then keeps
    /// reading.
    pub fn connect(address: &str) -> Result<MavFeed> {
        use std::sync::atomic::{AtomicU32, Ordering};
        use std::sync::{Arc, Mutex};
        let open = |a: &str| {
            ::mavlink::connect::<MavMessage>(a).map(|mut c| {
                // Autopilots and tools still send MAVLink 1 as well as 2.
                ::mavlink::MavConnection::set_allow_recv_any_version(&mut c, true);
                Arc::new(c)
            })
        };
        let first =
            open(address).map_err(|e| Error::config(format!("mavlink:{address}: cannot open the link: {e}")))?;
        let feed = MavFeed {
            got: Arc::new(Mutex::new(MavTrack::default())),
            messages: Arc::new(Mutex::new(Vec::new())),
            conn: Arc::new(Mutex::new(Some(first))),
            sysid: Arc::new(AtomicU32::new(1)),
            address: address.to_string(),
        };
        let last_rx = Arc::new(std::sync::atomic::AtomicI64::new(0));
        let pending_sync = Arc::new(Mutex::new(std::collections::VecDeque::<i64>::new()));
        // The reader.
        {
            let (got, msgs, conn, sysid, addr) =
                (feed.got.clone(), feed.messages.clone(), feed.conn.clone(), feed.sysid.clone(), address.to_string());
            let (last_rx, pending) = (last_rx.clone(), pending_sync.clone());
            std::thread::spawn(move || {
                let say = |m: String| msgs.lock().map(|mut v| v.push(m)).unwrap_or(());
                let mut backoff = 0.5f64;
                loop {
                    let c = conn.lock().ok().and_then(|c| c.clone());
                    let Some(c) = c else {
                        std::thread::sleep(std::time::Duration::from_secs_f64(backoff));
                        match open(&addr) {
                            Ok(c) => {
                                say(format!("reopened the MAVLink link mavlink:{addr}"));
                                backoff = 0.5;
                                if let Ok(mut g) = conn.lock() {
                                    *g = Some(c);
                                }
                            }
                            Err(_) => backoff = (backoff * 2.0).min(10.0),
                        }
                        continue;
                    };
                    match ::mavlink::MavConnection::recv(&*c) {
                        Ok((h, m)) => {
                            let t = now_us();
                            last_rx.store(t, Ordering::Relaxed);
                            if let MavMessage::TIMESYNC(s) = &m
                                && s.tc1 != 0
                            {
                                let sent = s.ts1 / 1000;
                                let mine = pending.lock().map(|mut p| {
                                    let k = p.iter().position(|&x| x == sent);
                                    k.map(|k| p.drain(..=k).count()).is_some()
                                });
                                if mine.unwrap_or(false)
                                    && let Ok(mut g) = got.lock()
                                {
                                    g.timesync(s.tc1, sent, t);
                                }
                                continue;
                            }
                            if let MavMessage::GLOBAL_POSITION_INT(_) = &m {
                                sysid.store(h.system_id, Ordering::Relaxed);
                            }
                            if let Ok(mut g) = got.lock() {
                                g.take(h.system_id, &m, Some(t));
                            }
                        }
                        Err(::mavlink::error::MessageReadError::Io(e))
                            if !matches!(
                                e.kind(),
                                std::io::ErrorKind::WouldBlock
                                    | std::io::ErrorKind::TimedOut
                                    | std::io::ErrorKind::Interrupted
                            ) =>
                        {
                            say(format!("the MAVLink link mavlink:{addr} failed ({e}); reopening"));
                            if let Ok(mut g) = conn.lock() {
                                *g = None;
                            }
                        }
                        Err(_) => {}
                    }
                }
            });
        }
        // The ticker: heartbeat, TIMESYNC, stream requests; silence said.
        {
            let (got, msgs, conn, sysid, addr) =
                (feed.got.clone(), feed.messages.clone(), feed.conn.clone(), feed.sysid.clone(), address.to_string());
            std::thread::spawn(move || {
                use ::mavlink::dialects::common::*;
                let say = |m: String| msgs.lock().map(|mut v| v.push(m)).unwrap_or(());
                // Silent until the first message (said only once one has come).
                let mut silent = true;
                let mut seq = 0u8;
                let (mut last_fixes, mut last_att) = (0usize, 0usize);
                loop {
                    std::thread::sleep(std::time::Duration::from_secs(1));
                    let quiet = now_us() - last_rx.load(Ordering::Relaxed) > 3_000_000;
                    let heard = last_rx.load(Ordering::Relaxed) > 0;
                    if quiet && !silent {
                        say(format!("no MAVLink message from mavlink:{addr} for 3 s"));
                    } else if !quiet && silent && heard {
                        say(format!("MAVLink messages from mavlink:{addr}"));
                    }
                    silent = quiet;
                    let Some(c) = conn.lock().ok().and_then(|c| c.clone()) else { continue };
                    let target = sysid.load(Ordering::Relaxed).min(255) as u8;
                    let mut send = |m: MavMessage| {
                        seq = seq.wrapping_add(1);
                        let h =
                            ::mavlink::MavHeader { system_id: target as u32, component_id: COMPONENT, sequence: seq };
                        let _ = ::mavlink::MavConnection::send(&*c, &h, &m);
                    };
                    send(MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                        custom_mode: 0,
                        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
                        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
                        base_mode: MavModeFlag::empty(),
                        system_status: MavState::MAV_STATE_ACTIVE,
                        mavlink_version: 3,
                    }));
                    let t = now_us();
                    if let Ok(mut p) = pending_sync.lock() {
                        p.push_back(t);
                        while p.len() > 10 {
                            p.pop_front();
                        }
                    }
                    send(MavMessage::TIMESYNC(TIMESYNC_DATA { tc1: 0, ts1: t * 1000 }));
                    // Ask for the streams while they come slower than asked (per second).
                    let (fixes, att) =
                        got.lock().map(|g| (g.fixes.len(), g.quats.len() + g.eulers.len())).unwrap_or((0, 0));
                    let slow = fixes - last_fixes.min(fixes) < 9 || att - last_att.min(att) < 45;
                    (last_fixes, last_att) = (fixes, att);
                    if got.lock().is_ok_and(|g| g.home_alt_m.is_none()) {
                        // MAV_CMD_REQUEST_MESSAGE (512) for HOME_POSITION (242).
                        send(MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                            param1: 242.0,
                            param2: 0.0,
                            param3: 0.0,
                            param4: 0.0,
                            param5: 0.0,
                            param6: 0.0,
                            param7: 0.0,
                            command: MavCmd::MAV_CMD_REQUEST_MESSAGE,
                            target_system: target,
                            target_component: 1,
                            confirmation: 0,
                        }));
                    }
                    if slow {
                        for (id, us) in [(33.0, 100_000.0), (30.0, 20_000.0), (31.0, 20_000.0), (2.0, 1_000_000.0)] {
                            send(MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                                param1: id,
                                param2: us,
                                param3: 0.0,
                                param4: 0.0,
                                param5: 0.0,
                                param6: 0.0,
                                param7: 0.0,
                                command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                                target_system: target,
                                target_component: 1,
                                confirmation: 0,
                            }));
                        }
                    }
                }
            });
        }
        Ok(feed)
    }

    /// What has arrived so far, as a track.
    pub fn track(&self, name: &Path) -> Result<Track> {
        self.got.lock().map_err(|_| Error::config("MAVLink reader failed"))?.track(name)
    }

    /// Messages received so far (a link that keeps sending counts as activity).
    pub fn len(&self) -> usize {
        self.got.lock().map(|g| g.messages).unwrap_or(0)
    }

    /// Nothing received yet.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Link news since the last call.
    pub fn take_messages(&self) -> Vec<String> {
        self.messages.lock().map(|mut v| std::mem::take(&mut *v)).unwrap_or_default()
    }

    /// Sends a tag's estimate to the other side ([`report_messages`]); nothing while the
    /// link is down.
    pub fn send_estimate(&self, r: &TagReport) {
        use std::sync::atomic::Ordering;
        let Some(c) = self.conn.lock().ok().and_then(|c| c.clone()) else { return };
        let h = ::mavlink::MavHeader {
            system_id: self.sysid.load(Ordering::Relaxed),
            component_id: COMPONENT,
            sequence: 0,
        };
        for m in report_messages(r) {
            let _ = ::mavlink::MavConnection::send(&*c, &h, &m);
        }
    }

    /// The vehicle's newest altitude above home, m (`None` before its first position).
    pub fn relative_alt_m(&self) -> Option<f64> {
        self.got.lock().ok().and_then(|g| g.relative_alt_m)
    }

    /// Sends the vehicle a guided target ([`guided_target_message`]); nothing while the
    /// link is down. The caller keeps it inside the geofence.
    pub fn send_guided_target(&self, lat_deg: f64, lon_deg: f64, rel_alt_m: f64) {
        use std::sync::atomic::Ordering;
        let Some(c) = self.conn.lock().ok().and_then(|c| c.clone()) else { return };
        let sys = self.sysid.load(Ordering::Relaxed);
        let h = ::mavlink::MavHeader { system_id: sys, component_id: COMPONENT, sequence: 0 };
        let _ = ::mavlink::MavConnection::send(&*c, &h, &guided_target_message(sys as u8, lat_deg, lon_deg, rel_alt_m));
    }

    /// The address, as given.
    pub fn address(&self) -> &str {
        &self.address
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ::mavlink::dialects::common::*;

    /// A GLOBAL_POSITION_INT at boot time `ms`, latitude `lat` (1e-7 degrees), 5° E.
    fn position(ms: u32, lat: i32) -> MavMessage {
        MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            time_boot_ms: ms,
            lat,
            lon: 50_000_000,
            alt: 0,
            relative_alt: 0,
            vx: 0,
            vy: 0,
            vz: 0,
            hdg: 0,
        })
    }

    /// A tlog of `n` seconds: a position at 10 Hz, an attitude at 50 Hz, SYSTEM_TIME at
    /// 1 Hz, the boot clock 100 s behind a UNIX start.
    fn tlog(n: u32) -> Vec<u8> {
        let start_us: i64 = 1_765_000_000_000_000;
        let mut out = Vec::new();
        let h = ::mavlink::MavHeader { system_id: 1, component_id: 1, sequence: 0 };
        for ms in (0..n * 1000).step_by(20) {
            let boot = 100_000 + ms;
            let mut msgs = vec![MavMessage::ATTITUDE(ATTITUDE_DATA {
                time_boot_ms: boot,
                roll: 0.3,
                pitch: -0.1,
                yaw: ms as f32 * 1e-3,
                rollspeed: 0.0,
                pitchspeed: 0.0,
                yawspeed: 0.0,
            })];
            if ms % 100 == 0 {
                msgs.push(MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                    time_boot_ms: boot,
                    lat: 520_000_000 + ms as i32,
                    lon: 50_000_000,
                    alt: 60_000,
                    relative_alt: 60_000,
                    vx: 0,
                    vy: 0,
                    vz: 0,
                    hdg: 0,
                }));
            }
            if ms % 1000 == 0 {
                let unix = (start_us + ms as i64 * 1000) as u64;
                msgs.push(MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA { time_unix_usec: unix, time_boot_ms: boot }));
            }
            for m in msgs {
                out.extend_from_slice(&((start_us + ms as i64 * 1000 + 5000) as u64).to_be_bytes());
                ::mavlink::write_versioned_msg(&mut out, ::mavlink::MavlinkVersion::V2, h, &m).unwrap();
            }
        }
        out
    }

    #[test]
    fn a_tlog_reads_with_the_boot_clock_on_utc() {
        let b = tlog(5);
        assert!(starts_like_tlog(&b));
        let t = read_tlog(Path::new("f.tlog"), &b).unwrap();
        assert_eq!(t.fixes.len(), 50);
        assert_eq!(t.attitudes.len(), 250);
        // SYSTEM_TIME: boot 100 000 ms is the UNIX start, exactly.
        assert_eq!(t.fixes[0].timestamp_us, 1_765_000_000_000_000);
        assert_eq!(t.attitudes[10].timestamp_us, 1_765_000_000_200_000);
        let (r, p, _) = t.attitudes[3].q.to_euler();
        assert!((r - 0.3).abs() < 1e-6 && (p + 0.1).abs() < 1e-6);
        assert!(t.warnings.is_empty());
    }

    /// A tlog cut anywhere reads up to its last whole message with a warning naming the
    /// byte; bytes that are not a frame after a stamp are an error naming the byte; a
    /// frame with a bad checksum is skipped and counted.
    #[test]
    fn a_cut_or_damaged_tlog_says_where() {
        let b = tlog(3);
        for cut in [b.len() - 1, b.len() - 20, b.len() / 2 + 3] {
            let t = read_tlog(Path::new("f.tlog"), &b[..cut]).unwrap();
            let w = t.warnings.lines().join("\n");
            assert!(w.contains(&format!("cut short at byte {cut}")), "{w}");
        }
        let mut bad = b.clone();
        // The start byte of a frame in the middle: find one after a stamp.
        let at = 8 + (b[9] as usize + 12) + 8;
        assert_eq!(bad[at], 0xFD);
        bad[at] = 0x42;
        let e = read_tlog(Path::new("f.tlog"), &bad).unwrap_err().to_string();
        assert!(e.contains("f.tlog") && e.contains(&format!("byte {at}")), "{e}");
        let mut crc = b.clone();
        crc[8 + 12] ^= 0xFF; // a payload byte of the first frame
        let t = read_tlog(Path::new("f.tlog"), &crc).unwrap();
        assert!(t.warnings.lines().join(" ").contains("1 messages not decoded"), "{:?}", t.warnings.lines());
        // No position at all: an error.
        assert!(read_tlog(Path::new("f.tlog"), &b[..0]).is_err());
    }

    /// Without SYSTEM_TIME, the TIMESYNC round trips map the boot clock (half the round
    /// trip as the delay), before the receive times; with it, SYSTEM_TIME wins.
    #[test]
    fn the_boot_clock_is_mapped_by_the_best_time_there_is() {
        let pos = |ms: u32| position(ms, 520_000_000);
        let host0: i64 = 1_765_000_000_000_000;
        let mut g = MavTrack::default();
        // Received 40 ms late: boot 10 000 ms is host0 + 40 ms by the receive times.
        g.take(1, &pos(10_000), Some(host0 + 40_000));
        assert_eq!(g.track(Path::new("l")).unwrap().fixes[0].timestamp_us, host0 + 40_000);
        // A round trip of 30 ms whose answer says boot 10 000 ms at its middle.
        g.timesync(10_000_000_000, host0 - 15_000, host0 + 15_000);
        let t = g.track(Path::new("l")).unwrap();
        assert_eq!(t.fixes[0].timestamp_us, host0);
        assert!(t.attitude_source.is_none());
        // A round trip over a second is not believed.
        let mut h = MavTrack::default();
        h.take(1, &pos(10_000), Some(host0 + 40_000));
        h.timesync(10_000_000_000, host0 - 800_000, host0 + 800_000);
        assert_eq!(h.track(Path::new("l")).unwrap().fixes[0].timestamp_us, host0 + 40_000);
        // SYSTEM_TIME with a UNIX time wins over both; one before GPS time (0) is not used.
        g.take(1, &MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA { time_unix_usec: 0, time_boot_ms: 9_000 }), None);
        assert_eq!(g.track(Path::new("l")).unwrap().fixes[0].timestamp_us, host0);
        let unix = (host0 + 5_000_000) as u64;
        g.take(1, &MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA { time_unix_usec: unix, time_boot_ms: 10_000 }), None);
        assert_eq!(g.track(Path::new("l")).unwrap().fixes[0].timestamp_us, host0 + 5_000_000);
        // Another system's positions are not this vehicle's.
        g.take(2, &pos(20_000), None);
        assert_eq!(g.track(Path::new("l")).unwrap().fixes.len(), 1);
    }

    /// A TCP link that drops is reopened, said both ways, and what arrives after is read:
    /// an autopilot on a loopback port sends two positions, closes, then accepts again and
    /// sends two more.
    #[test]
    fn a_dropped_tcp_link_is_reopened_and_nothing_after_is_lost() {
        use std::io::Write;
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let port = l.local_addr().unwrap().port();
        let h = ::mavlink::MavHeader { system_id: 1, component_id: 1, sequence: 0 };
        let server = std::thread::spawn(move || {
            for round in 0..2u32 {
                let (mut s, _) = l.accept().unwrap();
                for k in 0..2u32 {
                    let ms = 1000 * (round * 2 + k + 1);
                    let mut b = Vec::new();
                    let m = position(ms, 520_000_000 + ms as i32);
                    ::mavlink::write_versioned_msg(&mut b, ::mavlink::MavlinkVersion::V2, h, &m).unwrap();
                    s.write_all(&b).unwrap();
                }
                std::thread::sleep(std::time::Duration::from_millis(300));
            }
        });
        let feed = MavFeed::connect(&format!("tcpout:127.0.0.1:{port}")).unwrap();
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
        let mut said = Vec::new();
        while std::time::Instant::now() < deadline {
            said.extend(feed.take_messages());
            if feed.track(Path::new("l")).is_ok_and(|t| t.fixes.len() == 4) {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        server.join().unwrap();
        said.extend(feed.take_messages());
        let t = feed.track(Path::new("l")).unwrap();
        assert_eq!(t.fixes.len(), 4, "{said:?}");
        let all = said.join("\n");
        assert!(all.contains("failed") && all.contains("reopened"), "{all}");
    }

    /// The estimate as a ground station receives it: an ADS-B vehicle at the estimate with
    /// the tag's call sign, and a status text with the ellipse, within 50 characters.
    #[test]
    fn the_estimate_goes_back_as_adsb_and_statustext() {
        let r = TagReport {
            index: 1,
            lat_deg: 52.123_456_7,
            lon_deg: -5.5,
            alt_m: Some(12.0),
            ellipse_m: (25.4, 8.1, 132.0),
            tag_hz: Some(150.1e6),
        };
        let [a, s] = report_messages(&r);
        let MavMessage::ADSB_VEHICLE(a) = a else { panic!() };
        assert_eq!((a.lat, a.lon, a.altitude), (521_234_567, -55_000_000, 12_000));
        assert_eq!(a.callsign.to_str().unwrap().trim_end_matches('\0'), "TAG2");
        let MavMessage::STATUSTEXT(s) = s else { panic!() };
        let text = s.text.to_str().unwrap().trim_end_matches('\0').to_string();
        assert!(text.starts_with("pddf TAG2 150.100 52.123457,-5.500000 95% 25x8m"), "{text}");
        assert!(text.len() <= 50);
    }
}

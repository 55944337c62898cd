//! `pddf locate --follow`: the online localizer on inputs that are still growing — a
//! bearings file another program appends to, and a track file or a live NMEA source on
//! TCP. Each poll fuses the new rows and writes each estimate at once, whole lines; a
//! file cut short or replaced is read again from the top, and a TCP source that drops is
//! reconnected.

use super::locate::{FormatArg, LocateArgs, MethodArg, PresetArg, check_locate_outputs, println_final};
use crate::outfile::LineFile;
use anyhow::{Context, Result, bail};
use pddf::bearing::kraken::looks_like_kraken;
use pddf::bearing::read_bearings_at;
use pddf::gps::{PoseTrack, load_track};
use pddf::localize::job::{TimeOffset, shift_bearings};
use pddf::output::{ESTIMATES_HEADER, write_estimate, write_estimate_json};
use pddf::sim::files::read_truth_position;
use std::io::Write;
use std::path::{Path, PathBuf};

/// A file that another program is still appending to, read line by line as it grows.
/// A file cut shorter than what was read (truncated) or replaced by another (a new
/// inode: deleted and made again, or renamed over) is read again from the top, and
/// said once each time.
struct Tail {
    path: PathBuf,
    offset: u64,
    /// Lines consumed so far (for true line numbers in warnings).
    lines: usize,
    ident: Option<(u64, u64)>,
    header: Option<String>,
}

impl Tail {
    fn new(path: &Path) -> Tail {
        Tail { path: path.to_path_buf(), offset: 0, lines: 0, ident: None, header: None }
    }

    /// The complete lines appended since the last call, and the file's line number of the
    /// first of them minus one.
    fn poll(&mut self) -> Result<(String, usize)> {
        use std::io::{Read, Seek, SeekFrom};
        use std::os::unix::fs::MetadataExt;
        let mut f = match std::fs::File::open(&self.path) {
            Ok(f) => f,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok((String::new(), self.lines)),
            Err(e) => return Err(e).with_context(|| format!("cannot open {}", self.path.display())),
        };
        let m = f.metadata().with_context(|| format!("reading {}", self.path.display()))?;
        let ident = Some((m.dev(), m.ino()));
        let what = if self.ident.is_some() && ident != self.ident {
            Some("was replaced by a new file")
        } else if m.len() < self.offset {
            Some("was truncated")
        } else {
            None
        };
        if let Some(what) = what {
            eprintln!("pddf: {} {what}; reading it again from the top", self.path.display());
            (self.offset, self.lines, self.header) = (0, 0, None);
        }
        self.ident = ident;
        f.seek(SeekFrom::Start(self.offset))?;
        let mut buf = Vec::new();
        f.read_to_end(&mut buf).with_context(|| format!("reading {}", self.path.display()))?;
        let end = buf.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        self.offset += end as u64;
        let before = self.lines;
        self.lines += buf[..end].iter().filter(|&&b| b == b'\n').count();
        Ok((String::from_utf8_lossy(&buf[..end]).into_owned(), before))
    }
}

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
    let json = a.format == FormatArg::Jsonl;
    let topts = job.track_options.clone();
    // The track: a growing file, or a live NMEA stream from tcp://HOST:PORT.
    let name = a.track().display().to_string();
    let nmea_feed = match name.strip_prefix("tcp://") {
        Some(addr) => Some(NmeaFeed::connect(addr)?),
        None => None,
    };
    // A stream read while it grows: written in place, whole lines, flushed every poll.
    let mut out = LineFile::create(a.output.as_deref())?;
    if !json {
        writeln!(out, "{ESTIMATES_HEADER}")?;
        out.flush()?;
    }
    let read_track = || -> Option<PoseTrack> {
        let track = match &nmea_feed {
            Some(feed) => {
                let bytes = feed.buf.lock().map(|b| b.clone()).unwrap_or_default();
                pddf::gps::nmea::parse(a.track(), &bytes).ok()?
            }
            None => load_track(a.track()).ok()?,
        };
        PoseTrack::new(&track, &topts, &name).ok()
    };
    // One estimate as the chosen format has it.
    let write_one = |out: &mut dyn std::io::Write, poses: &PoseTrack, e: &pddf::localize::Estimate| {
        if json { write_estimate_json(out, &poses.frame, e) } else { write_estimate(out, &poses.frame, e) }
    };
    let mut tail = Tail::new(&a.bearings);
    let mut online: Option<pddf::localize::online::Online> = None;
    let mut last: Option<(pddf::localize::Estimate, PoseTrack)> = None;
    let mut idle = 0.0;
    let mut feed_len = 0usize;
    let poll = 0.25;
    eprintln!("pddf: following {} and {} (Ctrl-C ends)", a.bearings.display(), a.track().display());
    loop {
        let mut fresh = 0usize;
        // The track is small (a fix a second): read it whole each time.
        let poses = read_track();
        if let Some(poses) = poses {
            let (text, before) = tail.poll()?;
            let mut lines = text.lines().peekable();
            let mut skipped = 0;
            if tail.header.is_none() {
                tail.header = lines.peek().map(|l| l.to_string());
                // A KrakenSDR file has no header: its first line is a row.
                if !tail.header.as_deref().is_some_and(looks_like_kraken) {
                    lines.next();
                    skipped = 1;
                }
            }
            let body: Vec<&str> = lines.collect();
            let mut rows = Vec::new();
            if let (Some(h), false) = (&tail.header, body.is_empty()) {
                // Line numbers in warnings are the file's: behind a copy of the header the
                // chunk's line 2 is the file's line `before + skipped + 1`; a headerless
                // KrakenSDR chunk's line 1 is the file's line `before + skipped + 1`.
                let (chunk, offset) = if looks_like_kraken(h) {
                    (format!("{}\n", body.join("\n")), before + skipped)
                } else {
                    (format!("{h}\n{}\n", body.join("\n")), before + skipped - 1)
                };
                let (r, warns) = read_bearings_at(&a.bearings, std::io::Cursor::new(chunk), offset)?;
                for w in warns.lines() {
                    eprintln!("pddf: warning: {w}");
                }
                rows = pddf::bearing::select_tag(r, a.tag_freq, &a.bearings)?;
                if let Some(TimeOffset::Seconds(dt)) = a.time_offset {
                    shift_bearings(&mut rows, dt);
                }
            }
            // Even with no new rows, a grown track may now cover bearings already waiting.
            if tail.header.is_some() {
                if online.is_none() {
                    online = Some(pddf::localize::online::Online::new(&job.search.apply(&job.config, &poses)?));
                }
                let Some(on) = online.as_mut() else { unreachable!() };
                let made = on.push(&rows, &poses);
                fresh += rows.len() + made.len();
                for e in made {
                    write_one(&mut out, &poses, &e)?;
                    last = Some((e, poses.clone()));
                }
                out.flush()?;
            }
        }
        // A live NMEA source that keeps sending counts as activity too.
        if let Some(feed) = &nmea_feed {
            for m in feed.take_messages() {
                eprintln!("pddf: {m}");
            }
            let len = feed.buf.lock().map(|b| b.len()).unwrap_or(0);
            if len != feed_len {
                feed_len = len;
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
    // The input has ended (or a signal came): the windows still open are closed and fused.
    if let (Some(on), Some(poses)) = (online.as_mut(), read_track()) {
        for e in on.finish(&poses) {
            write_one(&mut out, &poses, &e)?;
            last = Some((e, poses.clone()));
        }
    }
    out.flush()?;
    match last {
        Some((e, poses)) => {
            let (lat, lon) = poses.frame.latlon(e.east_m, e.north_m);
            println_final(lat, lon, &e, &e.ellipse95());
            if let Some((te, tn)) =
                a.truth.as_deref().map(read_truth_position).transpose()?.map(|(la, lo)| poses.frame.en(la, lo))
            {
                let (dx, dy) = (e.east_m - te, e.north_m - tn);
                eprintln!("pddf: error against truth: {:.2} m (east {dx:+.2}, north {dy:+.2})", dx.hypot(dy));
            }
            Ok(())
        }
        None => bail!("--follow: no estimate was made (no bearings covered by the track)"),
    }
}

/// A live NMEA source (a chartplotter or GPS bridge on `HOST:PORT`): a reader thread
/// appends its complete sentences to a shared buffer, and when the source closes or fails
/// it reconnects with a backoff (0.5 s doubling to 10 s), saying so.
struct NmeaFeed {
    buf: std::sync::Arc<std::sync::Mutex<Vec<u8>>>,
    messages: std::sync::Arc<std::sync::Mutex<Vec<String>>>,
}

impl NmeaFeed {
    /// Connects once (an error if the source cannot be reached at all), then keeps reading.
    fn connect(addr: &str) -> Result<NmeaFeed> {
        use std::io::BufRead;
        use std::net::ToSocketAddrs;
        let sock = addr
            .to_socket_addrs()
            .with_context(|| format!("tcp://{addr}: not a host:port"))?
            .next()
            .with_context(|| format!("tcp://{addr}: no address"))?;
        let dial = move || std::net::TcpStream::connect_timeout(&sock, std::time::Duration::from_secs(5));
        let first = dial().with_context(|| format!("cannot connect to the NMEA source tcp://{addr}"))?;
        let buf = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let messages = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let (feed, msgs) = (buf.clone(), messages.clone());
        let addr = addr.to_string();
        std::thread::spawn(move || {
            let say = |m: String| {
                if let Ok(mut v) = msgs.lock() {
                    v.push(m);
                }
            };
            let mut stream = Some(first);
            let mut backoff = 0.5f64;
            loop {
                if let Some(s) = stream.take() {
                    let mut r = std::io::BufReader::new(s);
                    let mut line = Vec::new();
                    let why = loop {
                        line.clear();
                        match r.read_until(b'\n', &mut line) {
                            Ok(0) => break "closed the connection".to_string(),
                            Ok(_) => {
                                backoff = 0.5;
                                if line.ends_with(b"\n")
                                    && let Ok(mut b) = feed.lock()
                                {
                                    b.extend_from_slice(&line);
                                }
                            }
                            Err(e) => break format!("failed ({e})"),
                        }
                    };
                    say(format!("the NMEA source tcp://{addr} {why}; reconnecting"));
                }
                std::thread::sleep(std::time::Duration::from_secs_f64(backoff));
                match dial() {
                    Ok(s) => {
                        say(format!("reconnected to the NMEA source tcp://{addr}"));
                        stream = Some(s);
                    }
                    Err(_) => backoff = (backoff * 2.0).min(10.0),
                }
            }
        });
        Ok(NmeaFeed { buf, messages })
    }

    /// Connection news since the last call.
    fn take_messages(&self) -> Vec<String> {
        self.messages.lock().map(|mut v| std::mem::take(&mut *v)).unwrap_or_default()
    }
}

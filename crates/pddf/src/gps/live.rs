//! A live track: NMEA 0183 sentences from a TCP source (a chartplotter, a GPS bridge,
//! gpsd's NMEA port), or a MAVLink link to an autopilot ([`super::mavlink::MavFeed`]),
//! read on a thread of its own and reconnected when it drops ([`LiveTrack`]).

use crate::error::{Error, Result};

/// A live NMEA source (a chartplotter or GPS bridge on `HOST:PORT`): a reader thread
/// appends its complete sentences to a shared buffer, and when the source closes or fails
/// it reconnects with a backoff (0.5 s doubling to 10 s), saying so.
pub struct NmeaFeed {
    buf: std::sync::Arc<std::sync::Mutex<Vec<u8>>>,
    messages: std::sync::Arc<std::sync::Mutex<Vec<String>>>,
}

impl NmeaFeed {
    /// Connects once (an error if the source cannot be reached at all), then keeps reading.
    pub fn connect(addr: &str) -> Result<NmeaFeed> {
        use std::io::BufRead;
        use std::net::ToSocketAddrs;
        let sock = addr
            .to_socket_addrs()
            .map_err(|e| Error::config(format!("tcp://{addr}: not a host:port ({e})")))?
            .next()
            .ok_or_else(|| Error::config(format!("tcp://{addr}: no address")))?;
        let dial = move || std::net::TcpStream::connect_timeout(&sock, std::time::Duration::from_secs(5));
        let first =
            dial().map_err(|e| Error::config(format!("cannot connect to the NMEA source tcp://{addr}: {e}")))?;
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

    /// The sentences received so far, as a track (the fixes the NMEA parser accepts).
    pub fn track(&self, name: &std::path::Path) -> Result<super::Track> {
        let bytes = self.buf.lock().map(|b| b.clone()).unwrap_or_default();
        super::nmea::parse(name, &bytes)
    }

    /// Bytes received so far (a source that keeps sending counts as activity).
    pub fn len(&self) -> usize {
        self.buf.lock().map(|b| b.len()).unwrap_or(0)
    }

    /// Nothing received yet.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Connection news since the last call.
    pub fn take_messages(&self) -> Vec<String> {
        self.messages.lock().map(|mut v| std::mem::take(&mut *v)).unwrap_or_default()
    }
}

/// A track that arrives while the run goes on: `tcp://HOST:PORT` (NMEA, [`NmeaFeed`]) or
/// `mavlink:ADDRESS` (an autopilot, [`super::mavlink::MavFeed`]).
pub enum LiveTrack {
    /// NMEA sentences over TCP.
    Nmea(NmeaFeed),
    /// A MAVLink link.
    Mavlink(super::mavlink::MavFeed),
}

impl LiveTrack {
    /// The live source `name` names (`tcp://…`, `mavlink:…`), connected; `None` for a file.
    pub fn open(name: &str) -> Result<Option<LiveTrack>> {
        if let Some(a) = name.strip_prefix("tcp://") {
            return Ok(Some(LiveTrack::Nmea(NmeaFeed::connect(a)?)));
        }
        if let Some(a) = name.strip_prefix("mavlink:") {
            return Ok(Some(LiveTrack::Mavlink(super::mavlink::MavFeed::connect(a)?)));
        }
        Ok(None)
    }

    /// What has arrived so far, as a track.
    pub fn track(&self, name: &std::path::Path) -> Result<super::Track> {
        match self {
            LiveTrack::Nmea(f) => f.track(name),
            LiveTrack::Mavlink(f) => f.track(name),
        }
    }

    /// Bytes or messages received so far (activity).
    pub fn len(&self) -> usize {
        match self {
            LiveTrack::Nmea(f) => f.len(),
            LiveTrack::Mavlink(f) => f.len(),
        }
    }

    /// Nothing received yet.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Connection news since the last call.
    pub fn take_messages(&self) -> Vec<String> {
        match self {
            LiveTrack::Nmea(f) => f.take_messages(),
            LiveTrack::Mavlink(f) => f.take_messages(),
        }
    }

    /// The MAVLink link, where the track is one (to send the estimate back).
    pub fn mavlink(&self) -> Option<&super::mavlink::MavFeed> {
        match self {
            LiveTrack::Mavlink(f) => Some(f),
            LiveTrack::Nmea(_) => None,
        }
    }
}

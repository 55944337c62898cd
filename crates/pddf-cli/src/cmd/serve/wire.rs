//! HTTP/1.x on the wire for `pddf serve`, bounded so that no client can make the station
//! allocate, wait or spawn without limit: the request head is parsed by `httparse` from
//! a buffer of at most [`MAX_HEAD`] bytes, read within [`HEAD_DEADLINE`]; no endpoint
//! takes a body, so a request that declares one is refused (413) without reading it; at
//! most [`MAX_CONNECTIONS`] are served at once (the rest get 503 and are closed); every
//! answer closes its connection.
//!
//! What is refused, and how: a malformed head or a bad `Content-Length` 400, a head too
//! large 431, a body 413, an HTTP version other than 1.0/1.1 505, a method other than GET
//! and HEAD 405 with `Allow` (OPTIONS is answered 204 with `Allow`). A HEAD gets the
//! headers a GET would, without the body.
//!
//! (This replaces tiny_http 0.12, which allocates whatever `Content-Length` a client
//! declares when it drops an unread body: one request ended the server.)

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// The largest request head read, bytes (request line and headers).
pub const MAX_HEAD: usize = 16 * 1024;
/// The most headers a request may have.
pub const MAX_HEADERS: usize = 64;
/// Connections served at once, event streams included.
pub const MAX_CONNECTIONS: usize = 256;
/// The whole head must arrive within this (a client that trickles it is dropped).
pub const HEAD_DEADLINE: Duration = Duration::from_secs(10);
/// A write that makes no progress for this long ends the connection.
const WRITE_TIMEOUT: Duration = Duration::from_secs(20);

/// The methods the station answers.
pub const ALLOW: &str = "GET, HEAD";

/// A parsed request: its method, path and query, and the connection to answer on.
pub struct Request {
    /// `GET` or `HEAD` (others are answered before a request reaches the site).
    pub head_only: bool,
    /// The path, without the query.
    pub path: String,
    /// The query, without the `?` (empty when none).
    pub query: String,
    pub stream: TcpStream,
}

/// An answer: status, headers, body.
pub struct Response {
    pub status: u16,
    pub headers: Vec<(&'static str, String)>,
    pub body: Vec<u8>,
}

impl Response {
    /// `status` with a body of type `ctype`.
    pub fn new(status: u16, ctype: &str, body: impl Into<Vec<u8>>) -> Response {
        Response { status, headers: vec![("Content-Type", ctype.to_string())], body: body.into() }
    }

    /// A plain-text answer.
    pub fn text(status: u16, body: &str) -> Response {
        Response::new(status, "text/plain; charset=utf-8", format!("{body}\n"))
    }

    /// Adds a header.
    pub fn with(mut self, k: &'static str, v: impl Into<String>) -> Response {
        self.headers.push((k, v.into()));
        self
    }
}

/// The reason phrase of a status.
fn reason(status: u16) -> &'static str {
    match status {
        200 => "OK",
        204 => "No Content",
        400 => "Bad Request",
        404 => "Not Found",
        405 => "Method Not Allowed",
        408 => "Request Timeout",
        413 => "Content Too Large",
        431 => "Request Header Fields Too Large",
        503 => "Service Unavailable",
        505 => "HTTP Version Not Supported",
        _ => "",
    }
}

/// Writes `r` and closes: status line, headers, `Content-Length`, and the body unless
/// `head_only`.
pub fn send(stream: &mut TcpStream, r: &Response, head_only: bool) -> std::io::Result<()> {
    let mut head = format!("HTTP/1.1 {} {}\r\n", r.status, reason(r.status));
    for (k, v) in &r.headers {
        head.push_str(&format!("{k}: {v}\r\n"));
    }
    head.push_str(&format!("Content-Length: {}\r\nConnection: close\r\n\r\n", r.body.len()));
    let mut out = head.into_bytes();
    if !head_only {
        out.extend_from_slice(&r.body);
    }
    stream.write_all(&out)?;
    stream.flush()?;
    let _ = stream.shutdown(std::net::Shutdown::Write);
    Ok(())
}

/// Why a head was refused: the status to answer with, and a word on it.
#[derive(Debug, PartialEq)]
pub struct Refused(pub u16, pub &'static str);

/// What a complete head asks for: method, target, and whether it declares a body.
#[derive(Debug, PartialEq)]
pub struct Head {
    pub method: String,
    pub target: String,
}

/// Parses a request head (`buf` up to and including its blank line). Pure: the rules of
/// the module doc, without a socket.
pub fn parse_head(buf: &[u8]) -> Result<Head, Refused> {
    let mut headers = [httparse::EMPTY_HEADER; MAX_HEADERS];
    let mut req = httparse::Request::new(&mut headers);
    match req.parse(buf).map_err(refusal)? {
        httparse::Status::Complete(_) => {}
        httparse::Status::Partial => return Err(Refused(400, "an incomplete request")),
    }
    for h in req.headers.iter() {
        if h.name.eq_ignore_ascii_case("content-length") {
            let v = std::str::from_utf8(h.value).ok().map(str::trim);
            match v.and_then(|v| v.parse::<u64>().ok()) {
                Some(0) => {}
                Some(_) => return Err(Refused(413, "no endpoint takes a body")),
                None => return Err(Refused(400, "a bad Content-Length")),
            }
        } else if h.name.eq_ignore_ascii_case("transfer-encoding") {
            return Err(Refused(413, "no endpoint takes a body"));
        }
    }
    let (Some(method), Some(target)) = (req.method, req.path) else {
        return Err(Refused(400, "a malformed request"));
    };
    if !target.starts_with('/') {
        return Err(Refused(400, "the target must be a path"));
    }
    Ok(Head { method: method.to_string(), target: target.to_string() })
}

/// Where a head ends in `buf` (just past its blank line, `\r\n\r\n` or a bare-LF
/// client's `\n\n`), searching from byte `from` on.
fn head_end(buf: &[u8], from: usize) -> Option<usize> {
    (from..buf.len()).find_map(|i| {
        let rest = &buf[i..];
        if rest.starts_with(b"\r\n\r\n") {
            Some(i + 4)
        } else if rest.starts_with(b"\n\n") {
            Some(i + 2)
        } else {
            None
        }
    })
}

/// What an incomplete head already shows to be wrong (bytes no request line can hold, a
/// version other than HTTP/1.x), so that junk is answered at once.
fn early_refusal(buf: &[u8]) -> Result<(), Refused> {
    let mut headers = [httparse::EMPTY_HEADER; MAX_HEADERS];
    httparse::Request::new(&mut headers).parse(buf).map(|_| ()).map_err(refusal)
}

/// The answer to what httparse finds wrong with a head.
fn refusal(e: httparse::Error) -> Refused {
    match e {
        httparse::Error::Version => Refused(505, "only HTTP/1.0 and HTTP/1.1"),
        httparse::Error::TooManyHeaders => Refused(431, "too many headers"),
        _ => Refused(400, "a malformed request"),
    }
}

/// Reads a head from `stream`: up to its blank line, at most [`MAX_HEAD`] bytes, within
/// [`HEAD_DEADLINE`]. `Ok(None)` when the client closed (or sent nothing) before one.
fn read_head(stream: &mut TcpStream) -> Result<Option<Vec<u8>>, Refused> {
    let start = Instant::now();
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 2048];
    loop {
        let left = HEAD_DEADLINE.checked_sub(start.elapsed()).filter(|d| !d.is_zero());
        let Some(left) = left else { return Err(Refused(408, "the request took too long")) };
        let _ = stream.set_read_timeout(Some(left.min(Duration::from_secs(2))));
        match stream.read(&mut chunk) {
            Ok(0) => return Ok(None),
            Ok(n) => {
                // Look for the blank line from just before the new bytes.
                let from = buf.len().saturating_sub(3);
                buf.extend_from_slice(&chunk[..n]);
                if let Some(end) = head_end(&buf, from) {
                    buf.truncate(end);
                    return Ok(Some(buf));
                }
                if buf.len() > MAX_HEAD {
                    return Err(Refused(431, "the request head is too large"));
                }
                // Junk is known before its end: answered now, not at the deadline.
                early_refusal(&buf)?;
            }
            Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => continue,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(_) => return Ok(None),
        }
    }
}

/// Reads and checks one request on a fresh connection; answers what is refused itself.
/// `None` when there is nothing (more) to do.
fn accept_request(mut stream: TcpStream) -> Option<Request> {
    let _ = stream.set_write_timeout(Some(WRITE_TIMEOUT));
    let _ = stream.set_nodelay(true);
    let refuse = |mut s: TcpStream, Refused(code, why): Refused| {
        let _ = send(&mut s, &Response::text(code, why), false);
        None
    };
    let buf = match read_head(&mut stream) {
        Ok(Some(b)) => b,
        Ok(None) => return None,
        Err(r) => return refuse(stream, r),
    };
    let head = match parse_head(&buf) {
        Ok(h) => h,
        Err(r) => return refuse(stream, r),
    };
    match head.method.as_str() {
        "GET" | "HEAD" => {}
        "OPTIONS" => {
            let _ = send(&mut stream, &Response::new(204, "text/plain", Vec::new()).with("Allow", ALLOW), false);
            return None;
        }
        _ => {
            let r = Response::text(405, "only GET and HEAD").with("Allow", ALLOW);
            let _ = send(&mut stream, &r, false);
            return None;
        }
    }
    let (path, query) = head.target.split_once('?').unwrap_or((&head.target, ""));
    Some(Request { head_only: head.method == "HEAD", path: path.to_string(), query: query.to_string(), stream })
}

/// One of the [`MAX_CONNECTIONS`] places, given back when dropped: when its connection
/// ends, when its handler panics, or when no thread could be had for it.
struct Slot(Arc<AtomicUsize>);

impl Slot {
    fn take(open: &Arc<AtomicUsize>) -> Slot {
        open.fetch_add(1, Ordering::Relaxed);
        Slot(open.clone())
    }
}

impl Drop for Slot {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::Relaxed);
    }
}

/// A bound listener.
pub struct Server {
    listener: TcpListener,
}

impl Server {
    /// Binds `addr` (`HOST:PORT`; port 0 picks a free one).
    pub fn bind(addr: &str) -> std::io::Result<Server> {
        let listener = TcpListener::bind(addr)?;
        listener.set_nonblocking(true)?;
        Ok(Server { listener })
    }

    /// The address bound.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.listener.local_addr()
    }

    /// Serves until `stop`: each connection on a thread of its own (at most
    /// [`MAX_CONNECTIONS`]), its request checked, then given to `handle`.
    pub fn run(self, stop: Arc<AtomicBool>, handle: Arc<dyn Fn(Request) + Send + Sync>) {
        let open = Arc::new(AtomicUsize::new(0));
        while !stop.load(Ordering::Relaxed) {
            let stream = match self.listener.accept() {
                Ok((s, _)) => s,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    std::thread::sleep(Duration::from_millis(20));
                    continue;
                }
                // A connection reset before it was taken, or out of descriptors: wait.
                Err(_) => {
                    std::thread::sleep(Duration::from_millis(50));
                    continue;
                }
            };
            let _ = stream.set_nonblocking(false);
            if open.load(Ordering::Relaxed) >= MAX_CONNECTIONS {
                let mut s = stream;
                let _ = s.set_write_timeout(Some(Duration::from_secs(1)));
                let _ = send(&mut s, &Response::text(503, "too many connections").with("Retry-After", "1"), false);
                continue;
            }
            let slot = Slot::take(&open);
            let handle = handle.clone();
            let spawned = std::thread::Builder::new().name("pddf-http".into()).spawn(move || {
                let _slot = slot;
                if let Some(req) = accept_request(stream) {
                    handle(req);
                }
            });
            if spawned.is_err() {
                // No thread to be had: the connection (and its slot) went with the closure.
                std::thread::sleep(Duration::from_millis(50));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heads_are_taken_or_refused_by_the_rules() {
        let ok = parse_head(b"GET /doa.xml?tag=1 HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
        assert_eq!((ok.method.as_str(), ok.target.as_str()), ("GET", "/doa.xml?tag=1"));
        assert!(parse_head(b"HEAD / HTTP/1.0\r\n\r\n").is_ok());
        assert!(parse_head(b"GET / HTTP/1.1\r\nContent-Length: 0\r\n\r\n").is_ok());
        for (req, code) in [
            (&b"GET / HTTP/1.1\r\nContent-Length: 99999999999\r\n\r\n"[..], 413),
            (b"POST / HTTP/1.1\r\nContent-Length: 5\r\n\r\n", 413),
            (b"GET / HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n", 413),
            (b"GET / HTTP/1.1\r\nContent-Length: -1\r\n\r\n", 400),
            (b"GET / HTTP/1.1\r\nContent-Length: 1e3\r\n\r\n", 400),
            (b"GET / HTTP/2.0\r\n\r\n", 505),
            (b"\x00\x01\x02\xff\r\n\r\n", 400),
            (b"GET http://x/ HTTP/1.1\r\n\r\n", 400),
            (b"GET\r\n\r\n", 400),
        ] {
            assert_eq!(parse_head(req).map_err(|r| r.0), Err(code), "{}", String::from_utf8_lossy(req));
        }
        // Junk is refused before its blank line.
        assert_eq!(early_refusal(b"\x00\x01 binary"), Err(Refused(400, "a malformed request")));
        assert_eq!(early_refusal(b"GET / HTTP/2.0\r\n").map_err(|r| r.0), Err(505));
        assert_eq!(early_refusal(b"GET /doa.x"), Ok(()));
        let many: String = (0..MAX_HEADERS + 1).map(|i| format!("X-{i}: y\r\n")).collect();
        assert_eq!(parse_head(format!("GET / HTTP/1.1\r\n{many}\r\n").as_bytes()).map_err(|r| r.0), Err(431));
    }
}

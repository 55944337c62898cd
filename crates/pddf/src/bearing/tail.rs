//! Bearings from a file that another program is still appending to (a live run): each
//! [`BearingsTail::poll`] gives the rows completed since the last one.
//!
//! A file cut shorter than what was read (truncated) or replaced by another (a new inode:
//! deleted and made again, or renamed over) is read again from the top, and said once
//! each time. Warnings carry the file's own line numbers. A KrakenSDR file has no header:
//! its first line is already a row.

use super::kraken::starts_like_kraken as looks_like_kraken;
use super::reader::{BearingRecord, read_bearings_at};
use crate::error::{Error, Result, Warnings};
use std::path::{Path, PathBuf};

/// A file read line by line as it grows.
#[derive(Debug)]
pub struct GrowingFile {
    path: PathBuf,
    offset: u64,
    /// Lines consumed so far (for true line numbers in warnings).
    lines: usize,
    ident: Option<(u64, u64)>,
    /// Bytes read at most per poll (a file far larger than memory is read in pieces).
    max_bytes: u64,
}

impl GrowingFile {
    /// The file at `path` (which need not exist yet).
    pub fn new(path: &Path) -> GrowingFile {
        GrowingFile { path: path.to_path_buf(), offset: 0, lines: 0, ident: None, max_bytes: u64::MAX }
    }

    /// Reads at most `max_bytes` a poll (whole lines: a line longer than that is read in
    /// one poll of its own).
    pub fn with_max_bytes(mut self, max_bytes: u64) -> GrowingFile {
        self.max_bytes = max_bytes.max(1);
        self
    }

    /// The complete lines appended since the last call, the file's line number of the
    /// first of them minus one, and whether the file was read again from the top (with
    /// the reason said to `say`).
    pub fn poll(&mut self, say: &mut dyn FnMut(String)) -> Result<(String, usize, bool)> {
        use std::io::{Read, Seek, SeekFrom};
        use std::os::unix::fs::MetadataExt;
        let mut f = match std::fs::File::open(&self.path) {
            Ok(f) => f,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok((String::new(), self.lines, false)),
            Err(e) => return Err(Error::io(&self.path, e)),
        };
        let m = f.metadata().map_err(|e| Error::io(&self.path, e))?;
        let ident = Some((m.dev(), m.ino()));
        let what = if self.ident.is_some() && ident != self.ident {
            Some("was replaced by a new file")
        } else if m.len() < self.offset {
            Some("was truncated")
        } else {
            None
        };
        if let Some(what) = what {
            say(format!("{} {what}; reading it again from the top", self.path.display()));
            (self.offset, self.lines) = (0, 0);
        }
        self.ident = ident;
        f.seek(SeekFrom::Start(self.offset)).map_err(|e| Error::io(&self.path, e))?;
        let mut buf = Vec::new();
        f.by_ref().take(self.max_bytes).read_to_end(&mut buf).map_err(|e| Error::io(&self.path, e))?;
        let mut end = buf.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        while end == 0 && (buf.len() as u64).is_multiple_of(self.max_bytes) && !buf.is_empty() {
            // One line longer than a poll's share: read on to its end, and no further.
            let from = buf.len();
            let got = f.by_ref().take(self.max_bytes).read_to_end(&mut buf).map_err(|e| Error::io(&self.path, e))?;
            if got == 0 {
                break;
            }
            end = buf[from..].iter().position(|&b| b == b'\n').map_or(0, |i| from + i + 1);
        }
        self.offset += end as u64;
        let before = self.lines;
        self.lines += buf[..end].iter().filter(|&&b| b == b'\n').count();
        Ok((String::from_utf8_lossy(&buf[..end]).into_owned(), before, what.is_some()))
    }
}

/// A bearings CSV (pddf's or a KrakenSDR one) read as it grows.
#[derive(Debug)]
pub struct BearingsTail {
    file: GrowingFile,
    header: Option<String>,
}

impl BearingsTail {
    /// The bearings file at `path`.
    pub fn new(path: &Path) -> BearingsTail {
        BearingsTail { file: GrowingFile::new(path), header: None }
    }

    /// Reads at most about `max_bytes` of rows a poll (a recorded file replayed in
    /// bounded memory).
    pub fn with_max_bytes(mut self, max_bytes: u64) -> BearingsTail {
        self.file = self.file.with_max_bytes(max_bytes);
        self
    }

    /// Whether the file's first line has been seen (so its format is known).
    pub fn started(&self) -> bool {
        self.header.is_some()
    }

    /// The rows completed since the last call, and the warnings about bad lines (with
    /// the file's line numbers); a file read again from the top is said to `say`.
    pub fn poll(&mut self, say: &mut dyn FnMut(String)) -> Result<(Vec<BearingRecord>, Warnings)> {
        let path = self.file.path.clone();
        let (text, before, restarted) = self.file.poll(say)?;
        if restarted {
            self.header = None;
        }
        let mut lines = text.lines().peekable();
        let mut skipped = 0;
        if self.header.is_none() {
            self.header = lines.peek().map(|l| l.to_string());
            if !self.header.as_deref().is_some_and(looks_like_kraken) {
                lines.next();
                skipped = 1;
            }
        }
        let body: Vec<&str> = lines.collect();
        let (Some(h), false) = (&self.header, body.is_empty()) else { return Ok((Vec::new(), Warnings::default())) };
        // Line numbers in warnings are the file's: behind a copy of the header the chunk's
        // line 2 is the file's line `before + skipped + 1`; a headerless KrakenSDR chunk's
        // line 1 is the file's line `before + skipped + 1`.
        let (chunk, offset) = if looks_like_kraken(h) {
            (format!("{}\n", body.join("\n")), before + skipped)
        } else {
            (format!("{h}\n{}\n", body.join("\n")), before + skipped - 1)
        };
        read_bearings_at(&path, std::io::Cursor::new(chunk), offset)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    /// Rows as they are appended (a half-written last line waits), true line numbers in
    /// warnings, and a truncated file read again from the top, said once.
    #[test]
    fn rows_arrive_as_they_are_completed() {
        let dir = std::env::temp_dir().join(format!("pddf-tail-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("b.csv");
        let mut t = BearingsTail::new(&p);
        let mut said = Vec::new();
        assert!(t.poll(&mut |m| said.push(m)).unwrap().0.is_empty());
        let mut f = std::fs::File::create(&p).unwrap();
        write!(f, "timestamp_us,bearing_deg,confidence,sigma_deg,snr_db\n1000000,10,0.9,2,20\n2000000,1").unwrap();
        f.flush().unwrap();
        let (rows, _) = t.poll(&mut |m| said.push(m)).unwrap();
        assert_eq!(rows.len(), 1);
        write!(f, "1,0.9,2,20\ngarbage\n3000000,12,0.9,2,20\n").unwrap();
        f.flush().unwrap();
        let (rows, warns) = t.poll(&mut |m| said.push(m)).unwrap();
        assert_eq!(rows.iter().map(|r| r.timestamp_us).collect::<Vec<_>>(), [2_000_000, 3_000_000]);
        assert!((rows[0].bearing_deg - 11.0).abs() < 1e-9);
        assert!(warns.lines().iter().any(|w| w.contains(":4")), "{:?}", warns.lines());
        std::fs::write(&p, "timestamp_us,bearing_deg,confidence,sigma_deg,snr_db\n4000000,13,0.9,2,20\n").unwrap();
        let (rows, _) = t.poll(&mut |m| said.push(m)).unwrap();
        assert_eq!(rows.len(), 1);
        assert_eq!(said.len(), 1, "{said:?}");
        assert!(said[0].contains("truncated") || said[0].contains("replaced"), "{said:?}");
        std::fs::remove_dir_all(&dir).ok();
    }

    /// A file read a few hundred bytes a poll gives the same rows, with the same line
    /// numbers in its warnings, as read whole; a line longer than a poll's share is read
    /// whole.
    #[test]
    fn a_file_read_in_small_pieces_gives_the_rows_read_whole() {
        let dir = std::env::temp_dir().join(format!("pddf-tail-pieces-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("b.csv");
        let mut text = String::from("timestamp_us,bearing_deg,confidence,sigma_deg,snr_db_1khz\n");
        for i in 0..500 {
            text.push_str(&format!("{},{},0.9,2,{}\n", 1_000_000 + i * 3030, i % 360, 10 + i % 7));
            if i == 250 {
                text.push_str(&format!("garbage{}\n", "x".repeat(900)));
            }
        }
        std::fs::write(&p, &text).unwrap();
        let mut whole = BearingsTail::new(&p);
        let (want, want_w) = whole.poll(&mut |_| {}).unwrap();
        let mut t = BearingsTail::new(&p).with_max_bytes(300);
        let (mut got, mut warns, mut polls) = (Vec::new(), Vec::new(), 0);
        loop {
            let (rows, w) = t.poll(&mut |_| {}).unwrap();
            polls += 1;
            if rows.is_empty() && w.lines().is_empty() {
                break;
            }
            got.extend(rows);
            warns.extend(w.lines());
        }
        assert!(polls > 20, "{polls} polls, {} rows of {}, {} bytes", got.len(), want.len(), text.len());
        assert_eq!(got, want);
        assert_eq!(got[7].snr_db, Some(10.0));
        assert_eq!(warns, want_w.lines());
        assert!(warns.iter().any(|w| w.contains(":253")), "{warns:?}");
        std::fs::remove_dir_all(&dir).ok();
    }
}

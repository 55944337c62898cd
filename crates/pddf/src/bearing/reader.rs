//! Reading a bearings CSV back: the localizer's input.
//!
//! Columns are found by name; `timestamp_us` and `bearing_deg` are required.
//! `confidence` and `sigma_deg` (the predicted 1-σ error) are each optional, as other DF
//! tools write one, the other, both or neither: with `sigma_deg` alone the confidence is
//! the one that σ predicts (`erf(10°/(√2σ))`); with neither, every row counts as
//! confident (1) and has no σ of its own, so the localizer's learned noise floor is the
//! whole of its error model. A row that cannot be read — garbage, a NaN, a confidence
//! outside `[0, 1]` — is skipped with a warning naming the file and line; rows out of
//! time order are sorted, with a warning. A `tag_hz` column (several tags in one file)
//! is kept on each row.
//!
//! A file whose first line is a KrakenSDR DoA row rather than a header is read as
//! KrakenSDR's CSV ([`super::kraken`]), with its own angle convention and confidence.

use crate::error::{Error, Result, Warnings};
use std::io::BufRead;
use std::path::Path;

/// One bearing read from a file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BearingRecord {
    /// UNIX time, µs.
    pub timestamp_us: i64,
    /// Bearing, degrees clockwise from the array's forward axis.
    pub bearing_deg: f64,
    /// Confidence in `[0, 1]`.
    pub confidence: f64,
    /// Predicted 1-σ error, degrees, when the file has it.
    pub sigma_deg: Option<f64>,
    /// The tag's frequency, Hz, when the file holds several (its `tag_hz` column, or a
    /// KrakenSDR row's channel).
    pub tag_hz: Option<f64>,
    /// SNR in 1 kHz, dB, when the file has it (`snr_db_1khz`).
    pub snr_db: Option<f64>,
}

impl BearingRecord {
    /// An estimator's bearing as the row the localizer reads, so that a run chains in
    /// memory (IQ → bearings → position) and gets what it would get through the bearings
    /// CSV: every field rounded as [`super::BearingWriter`] writes it (its decimal text,
    /// parsed back), `tag_hz` the tag's frequency where the capture holds several. `None`
    /// for a row the writer skips (a non-finite bearing or confidence).
    pub fn from_estimate(b: &crate::doa::BearingEstimate, tag_hz: Option<f64>) -> Option<BearingRecord> {
        if !(b.bearing_deg.is_finite() && b.confidence.is_finite()) {
            return None;
        }
        Some(BearingRecord {
            timestamp_us: b.timestamp_us,
            bearing_deg: as_written(b.bearing_deg, 3)?,
            confidence: as_written(b.confidence, 4)?,
            sigma_deg: as_written(b.sigma_deg, 3),
            tag_hz: tag_hz.and_then(|f| as_written(f, 0)),
            snr_db: as_written(b.snr_db_1khz, 2),
        })
    }

    /// The row as an estimator's bearing (for the stages that take those, such as the
    /// pulse detector): σ from the confidence where the file has none, no stream position.
    pub fn as_estimate(&self) -> crate::doa::BearingEstimate {
        crate::doa::BearingEstimate {
            timestamp_us: self.timestamp_us,
            center_sample: 0.0,
            bearing_deg: self.bearing_deg,
            confidence: self.confidence,
            sigma_deg: self.sigma_deg.unwrap_or_else(|| crate::doa::confidence::sigma_from_confidence(self.confidence)),
            snr_db_1khz: self.snr_db.unwrap_or(f64::NAN),
        }
    }
}

/// `x` as `{:.decimals$}` writes it, read back (`None` for a value not finite): formatted
/// into a buffer on the stack, so a bearing's conversion allocates nothing.
fn as_written(x: f64, decimals: usize) -> Option<f64> {
    use std::io::Write;
    if !x.is_finite() {
        return None;
    }
    let mut buf = [0u8; 400];
    let mut cur = std::io::Cursor::new(&mut buf[..]);
    write!(cur, "{x:.decimals$}").ok()?;
    let n = cur.position() as usize;
    std::str::from_utf8(&buf[..n]).ok()?.parse().ok()
}

/// Reads a bearings CSV from `r`; `path` names it in messages.
pub fn read_bearings(path: &Path, r: impl BufRead) -> Result<(Vec<BearingRecord>, Warnings)> {
    read_bearings_at(path, r, 0)
}

/// [`read_bearings`] of a piece of a file whose first line is the file's line
/// `line_offset + 1` (a growing file read in pieces, each behind a copy of the header):
/// warnings give the file's own line numbers.
pub fn read_bearings_at(path: &Path, r: impl BufRead, line_offset: usize) -> Result<(Vec<BearingRecord>, Warnings)> {
    let name = path.display();
    let mut warnings = Warnings::default();
    // Lines as bytes, each at most MAX_LINE long: one bad byte (a line that is not
    // UTF-8) skips that line, not the file; a "line" of gigabytes (a file of NULs) is
    // skipped without being held.
    let mut lines = BoundedLines { r, index: 0, done: false };
    let header = read_header(path, &mut lines, line_offset)?;
    if super::kraken::starts_like_kraken(&header) {
        return Ok(read_kraken(path, header, lines, line_offset, warnings));
    }
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let find = |n: &str| cols.iter().position(|c| *c == n);
    let (Some(it), Some(ib)) = (find("timestamp_us"), find("bearing_deg")) else {
        return Err(Error::format(
            path,
            format!(
                "line 1: header must name timestamp_us and bearing_deg (and optionally confidence, sigma_deg); \
                 found '{header}'"
            ),
        ));
    };
    let (ic, is, itag, isnr) = (find("confidence"), find("sigma_deg"), find("tag_hz"), find("snr_db_1khz"));
    let mut out = Vec::new();
    for (i, line) in lines {
        let lineno = i + 1 + line_offset;
        let line = match line.map_err(|e| Error::io(path, e))? {
            Ok(l) => l,
            Err(bad) => {
                warnings.push(format!("{name}:{lineno}: {}; row skipped", bad.what()));
                continue;
            }
        };
        if line.trim().is_empty() || line.starts_with('#') {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let get = |k: usize| f.get(k).copied().unwrap_or("");
        let t = crate::iq::parse_timestamp_us(get(it));
        let b = get(ib).parse::<f64>().ok().filter(|v| v.is_finite());
        let sigma = is.and_then(|k| get(k).parse::<f64>().ok()).filter(|s| s.is_finite() && *s > 0.0);
        let c = match ic {
            Some(k) => get(k).parse::<f64>().ok().filter(|v| !v.is_nan()),
            None => Some(sigma.map_or(1.0, crate::doa::confidence::confidence_from_sigma)),
        };
        let (Some(t), Some(b), Some(c)) = (t, b, c) else {
            warnings.push(format!("{name}:{lineno}: cannot read timestamp, bearing or confidence; row skipped"));
            continue;
        };
        if !(0.0..=1.0).contains(&c) {
            warnings.push(format!("{name}:{lineno}: confidence {c} outside [0, 1]; row skipped"));
            continue;
        }
        let tag_hz = itag.and_then(|k| get(k).parse::<f64>().ok()).filter(|f| f.is_finite() && *f > 0.0);
        let snr_db = isnr.and_then(|k| get(k).parse::<f64>().ok()).filter(|v| v.is_finite());
        out.push(BearingRecord { timestamp_us: t, bearing_deg: b, confidence: c, sigma_deg: sigma, tag_hz, snr_db });
    }
    sort_rows(path, &mut out, &mut warnings);
    Ok((out, warnings))
}

/// The longest line a bearings file may have, bytes: far beyond any row (a KrakenSDR row
/// with its 360-point spectrum is about 2 KiB), so that a "line" of gigabytes is not held.
pub const MAX_LINE: usize = 1 << 20;

/// What is wrong with a line that is not read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BadLine {
    /// A byte that is not UTF-8.
    NotUtf8,
    /// Longer than [`MAX_LINE`]: its length in bytes.
    TooLong(u64),
}

impl BadLine {
    /// For a message.
    fn what(self) -> String {
        match self {
            BadLine::NotUtf8 => "not text (a byte that is not UTF-8)".into(),
            BadLine::TooLong(n) => format!("a line of {n} bytes, longer than any row ({} bytes at most)", MAX_LINE),
        }
    }
}

/// The lines of a reader (without `\n` or `\r\n`), numbered from 0, each in at most
/// [`MAX_LINE`] bytes of memory: a longer one is read through and given as
/// [`BadLine::TooLong`].
struct BoundedLines<R> {
    r: R,
    index: usize,
    done: bool,
}

impl<R: BufRead> Iterator for BoundedLines<R> {
    type Item = (usize, std::io::Result<std::result::Result<String, BadLine>>);

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let (mut buf, mut len, mut any) = (Vec::new(), 0u64, false);
        loop {
            let avail = match self.r.fill_buf() {
                Ok(b) => b,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => {
                    self.done = true;
                    return Some((self.index, Err(e)));
                }
            };
            if avail.is_empty() {
                self.done = true;
                if !any {
                    return None;
                }
                break;
            }
            any = true;
            let (chunk, found) = match avail.iter().position(|&b| b == b'\n') {
                Some(p) => (&avail[..p], true),
                None => (avail, false),
            };
            len += chunk.len() as u64;
            if len <= MAX_LINE as u64 {
                buf.extend_from_slice(chunk);
            } else if !buf.is_empty() {
                buf = Vec::new();
            }
            let used = chunk.len() + usize::from(found);
            self.r.consume(used);
            if found {
                break;
            }
        }
        let i = self.index;
        self.index += 1;
        if len > MAX_LINE as u64 {
            return Some((i, Ok(Err(BadLine::TooLong(len)))));
        }
        if buf.last() == Some(&b'\r') {
            buf.pop();
        }
        Some((i, Ok(String::from_utf8(buf).map_err(|_| BadLine::NotUtf8))))
    }
}

/// The first line that is not blank or a comment: the header.
fn read_header(
    path: &Path,
    lines: &mut impl Iterator<Item = (usize, std::io::Result<std::result::Result<String, BadLine>>)>,
    line_offset: usize,
) -> Result<String> {
    loop {
        match lines.next() {
            None => {
                return Err(Error::format(
                    path,
                    "empty file: expected a header naming timestamp_us and bearing_deg (and optionally confidence, sigma_deg)",
                ));
            }
            Some((_, Err(e))) => return Err(Error::io(path, e)),
            Some((i, Ok(Err(bad)))) => {
                return Err(Error::format(path, format!("line {}: the header is {}", i + 1 + line_offset, bad.what())));
            }
            Some((_, Ok(Ok(l)))) if l.trim().is_empty() || l.starts_with('#') => continue,
            Some((_, Ok(Ok(l)))) => return Ok(l),
        }
    }
}

/// Sorts rows into time order (stably), saying so when they were not.
fn sort_rows(path: &Path, out: &mut [BearingRecord], warnings: &mut Warnings) {
    if out.windows(2).any(|w| w[1].timestamp_us < w[0].timestamp_us) {
        warnings.push(format!("{}: rows are out of time order; sorted them", path.display()));
        out.sort_by_key(|r| r.timestamp_us);
    }
}

/// The rest of [`read_bearings_at`] for a KrakenSDR CSV whose first row is `first`.
fn read_kraken(
    path: &Path,
    first: String,
    lines: impl Iterator<Item = (usize, std::io::Result<std::result::Result<String, BadLine>>)>,
    line_offset: usize,
    mut warnings: Warnings,
) -> (Vec<BearingRecord>, Warnings) {
    let mut out = Vec::new();
    let mut take = |lineno: Option<usize>, line: &str, warnings: &mut Warnings| match super::kraken::parse_row(line) {
        Some(r) => out.push(r.bearing()),
        None => warnings.push(match lineno {
            Some(n) => format!("{}:{n}: not a KrakenSDR row; skipped", path.display()),
            None => format!("{}: a line that is not a KrakenSDR row; skipped", path.display()),
        }),
    };
    take(None, &first, &mut warnings);
    for (i, line) in lines {
        let lineno = i + 1 + line_offset;
        match line {
            Ok(Ok(l)) if l.trim().is_empty() || l.starts_with('#') => {}
            Ok(Ok(l)) => take(Some(lineno), &l, &mut warnings),
            Ok(Err(bad)) => warnings.push(format!("{}:{lineno}: {}; row skipped", path.display(), bad.what())),
            Err(e) => {
                warnings.push(format!("{}: read failed at line {lineno}: {e}", path.display()));
                break;
            }
        }
    }
    sort_rows(path, &mut out, &mut warnings);
    (out, warnings)
}

/// Rows of one tag from a file that may hold several (a `tag_hz` column; a KrakenSDR
/// file's channels): with `tag_hz`, the rows within 1 kHz of it (rows with no tag are
/// kept: a file of one tag); without, all rows, unless they hold several tags, which is
/// an error naming them (bearings of two tags cannot be fused as one). `path` names the
/// file.
pub fn select_tag(rows: Vec<BearingRecord>, tag_hz: Option<f64>, path: &Path) -> Result<Vec<BearingRecord>> {
    let mut tags: Vec<f64> = Vec::new();
    for f in rows.iter().filter_map(|r| r.tag_hz) {
        if !tags.iter().any(|t| (t - f).abs() < 1e3) {
            tags.push(f);
        }
    }
    tags.sort_by(f64::total_cmp);
    let list = || tags.iter().map(|t| format!("{:.4} MHz", t / 1e6)).collect::<Vec<_>>().join(", ");
    match tag_hz {
        Some(want) => {
            if !tags.is_empty() && !tags.iter().any(|t| (t - want).abs() < 1e3) {
                return Err(Error::format(
                    path,
                    format!("no bearings of the tag at {:.4} MHz; the file holds {}", want / 1e6, list()),
                ));
            }
            Ok(rows.into_iter().filter(|r| r.tag_hz.is_none_or(|f| (f - want).abs() < 1e3)).collect())
        }
        None if tags.len() > 1 => Err(Error::format(
            path,
            format!("the file holds bearings of {} tags ({}): choose one with --tag-freq", tags.len(), list()),
        )),
        None => Ok(rows),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bearing converted in memory is the row the bearings CSV gives back, field for
    /// field, over random values and the edges (a bearing that rounds up to 360, σ at its
    /// cap, no SNR, several tags).
    #[test]
    fn an_estimate_converts_to_the_row_its_csv_reads_back() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(3);
        let mut ests: Vec<crate::doa::BearingEstimate> = (0..2000)
            .map(|k| crate::doa::BearingEstimate {
                timestamp_us: 1_700_000_000_000_000 + k * 3_333,
                center_sample: k as f64,
                bearing_deg: rng.random_range(0.0..360.0),
                confidence: rng.random_range(0.0..=1.0),
                sigma_deg: rng.random_range(0.1..180.0),
                snr_db_1khz: rng.random_range(-99.0..60.0),
            })
            .collect();
        let first = ests[0];
        let edge = |k: i64| crate::doa::BearingEstimate { timestamp_us: 1_700_000_100_000_000 + k, ..first };
        ests.push(crate::doa::BearingEstimate {
            bearing_deg: 359.9996,
            sigma_deg: 180.0,
            snr_db_1khz: -99.0,
            ..edge(1)
        });
        ests.push(crate::doa::BearingEstimate { snr_db_1khz: f64::NAN, sigma_deg: f64::INFINITY, ..edge(2) });
        ests.push(crate::doa::BearingEstimate { bearing_deg: f64::NAN, ..edge(3) });
        for tag in [None, Some(150_120_400.4)] {
            let mut w = match tag {
                None => super::super::BearingWriter::new(Vec::new()).unwrap(),
                Some(_) => super::super::BearingWriter::with_tag_column(Vec::new()).unwrap(),
            };
            for e in &ests {
                w.write_tag(e, tag.unwrap_or(f64::NAN)).unwrap();
            }
            let text = w.into_inner();
            let (read, _) = read_bearings(Path::new("mem.csv"), &text[..]).unwrap();
            let made: Vec<BearingRecord> = ests.iter().filter_map(|e| BearingRecord::from_estimate(e, tag)).collect();
            assert_eq!(read.len(), made.len());
            for (r, m) in read.iter().zip(&made) {
                assert_eq!(format!("{r:?}"), format!("{m:?}"));
            }
        }
    }

    /// A "line" of megabytes (a file of NULs, a binary dumped into a CSV) is read through
    /// without being held and skipped with a warning that gives its length; the rows
    /// around it are read. As the header, it is an error naming it.
    #[test]
    fn a_huge_line_is_skipped_not_held() {
        let big = vec![0u8; 3 * MAX_LINE];
        let mut text = b"timestamp_us,bearing_deg\n1765000000000000,10\n".to_vec();
        text.extend_from_slice(&big);
        text.extend_from_slice(b"\n1765000000100000,20\r\n1765000000200000,30");
        let (rows, w) = read_bearings(Path::new("b.csv"), std::io::Cursor::new(text)).unwrap();
        assert_eq!(rows.iter().map(|r| r.bearing_deg).collect::<Vec<_>>(), [10.0, 20.0, 30.0]);
        let w = w.lines().join(" ");
        assert!(w.contains("b.csv:3") && w.contains(&format!("{} bytes", 3 * MAX_LINE)), "{w}");
        let e = read_bearings(Path::new("b.csv"), std::io::Cursor::new(big)).unwrap_err().to_string();
        assert!(e.contains("b.csv") && e.contains("line 1") && e.contains("longer than any row"), "{e}");
    }

    #[test]
    fn reads_and_skips_bad_rows() {
        let csv = "timestamp_us,bearing_deg,confidence,sigma_deg\n\
                   3,10.0,0.9,2.0\n\
                   1,20.0,0.8,\n\
                   xx,yy\n\
                   4,NaN,0.9,1\n\
                   5,30,1.5,1\n\
                   6,40,0.2,NaN\n";
        let (rows, w) = read_bearings(Path::new("b.csv"), csv.as_bytes()).unwrap();
        assert_eq!(rows.iter().map(|r| r.timestamp_us).collect::<Vec<_>>(), vec![1, 3, 6]);
        assert_eq!(rows[1].sigma_deg, Some(2.0));
        assert_eq!(rows[0].sigma_deg, None);
        let w = w.lines().join("\n");
        for l in ["b.csv:4", "b.csv:5", "b.csv:6", "outside [0, 1]", "sorted"] {
            assert!(w.contains(l), "{l} not in {w}");
        }
    }

    #[test]
    fn a_bad_byte_skips_its_line_only() {
        let mut csv = b"timestamp_us,bearing_deg,confidence\n1,10,0.9\n2,1".to_vec();
        csv.push(0xFF);
        csv.extend_from_slice(b",0.9\n3,30,0.9\r\n99999999999999999999,1,1\n");
        let (rows, w) = read_bearings(Path::new("b.csv"), csv.as_slice()).unwrap();
        assert_eq!(rows.iter().map(|r| r.timestamp_us).collect::<Vec<_>>(), vec![1, 3]);
        let w = w.lines().join("\n");
        assert!(w.contains("b.csv:3") && w.contains("UTF-8") && w.contains("b.csv:5"), "{w}");
        // Pieces of a growing file keep the file's line numbers.
        let (_, w) =
            read_bearings_at(Path::new("b.csv"), "timestamp_us,bearing_deg,confidence\nx\n".as_bytes(), 40).unwrap();
        assert!(w.lines()[0].contains("b.csv:42"), "{:?}", w.lines());
    }

    #[test]
    fn confidence_and_sigma_are_optional() {
        let (r, _) = read_bearings(Path::new("b.csv"), "bearing_deg,timestamp_us\n2,1\n".as_bytes()).unwrap();
        assert_eq!((r[0].timestamp_us, r[0].bearing_deg, r[0].confidence, r[0].sigma_deg), (1, 2.0, 1.0, None));
        let (r, _) =
            read_bearings(Path::new("b.csv"), "timestamp_us,bearing_deg,sigma_deg\n1,2,10\n".as_bytes()).unwrap();
        let want = crate::doa::confidence::confidence_from_sigma(10.0);
        assert!((r[0].confidence - want).abs() < 1e-12 && r[0].sigma_deg == Some(10.0));
    }

    #[test]
    fn missing_column_and_empty_file() {
        let e = read_bearings(Path::new("b.csv"), "timestamp_us,confidence\n1,2\n".as_bytes()).unwrap_err();
        assert!(e.to_string().contains("b.csv") && e.to_string().contains("bearing_deg"));
        assert!(read_bearings(Path::new("b.csv"), "".as_bytes()).is_err());
    }

    #[test]
    fn one_tag_is_chosen_from_several() {
        let csv =
            "timestamp_us,bearing_deg,confidence,tag_hz\n1,10,0.9,150100000\n2,20,0.9,149900000\n3,30,0.9,150100000\n";
        let p = Path::new("t.csv");
        let (rows, _) = read_bearings(p, csv.as_bytes()).unwrap();
        assert_eq!(rows[1].tag_hz, Some(149.9e6));
        let e = select_tag(rows.clone(), None, p).unwrap_err().to_string();
        assert!(e.contains("t.csv") && e.contains("2 tags") && e.contains("149.9000 MHz"), "{e}");
        let one = select_tag(rows.clone(), Some(150.1004e6), p).unwrap();
        assert_eq!(one.iter().map(|r| r.timestamp_us).collect::<Vec<_>>(), vec![1, 3]);
        assert!(select_tag(rows, Some(151e6), p).unwrap_err().to_string().contains("no bearings of the tag"));
        let (plain, _) = read_bearings(p, "timestamp_us,bearing_deg\n1,2\n".as_bytes()).unwrap();
        assert_eq!(select_tag(plain, Some(150e6), p).unwrap().len(), 1);
    }
}

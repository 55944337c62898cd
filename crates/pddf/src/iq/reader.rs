//! Streaming reader of raw interleaved IQ from a file or standard input, in bounded memory.
//!
//! Reads fixed-size chunks into a reused buffer (no allocation after the first chunk).
//! A truncated last sample is dropped with a warning; NaN or infinite `cf32` values are
//! replaced by zeros, their sample ranges flagged on the chunk and reported.

use super::{Datatype, IqChunk, IqData, IqSource, Recording, StreamClock};
use crate::{Error, Result};
use std::io::Read;
use std::path::{Path, PathBuf};

/// Default chunk size, complex samples.
pub const DEFAULT_CHUNK_SAMPLES: usize = 1 << 16;

/// A raw IQ stream from a file or standard input.
pub struct FileSource {
    reader: Box<dyn Read + Send>,
    path: PathBuf,
    datatype: Datatype,
    clock: StreamClock,
    chunk_samples: usize,
    next_sample: u64,
    bytes_read: u64,
    total_bytes: Option<u64>,
    warnings: Vec<String>,
    nonfinite_total: u64,
    done: bool,
}

impl FileSource {
    /// Opens the samples of `rec` (its `data_path`, or standard input for `-`).
    pub fn open(rec: &Recording) -> Result<FileSource> {
        let clock = StreamClock { start_us: rec.start_us, sample_rate_hz: rec.sample_rate_hz };
        let (reader, total): (Box<dyn Read + Send>, Option<u64>) = if rec.data_path == Path::new("-") {
            (Box::new(std::io::stdin()), None)
        } else {
            let f = std::fs::File::open(&rec.data_path).map_err(|e| Error::io(&rec.data_path, e))?;
            let len = f.metadata().map(|m| m.len()).ok();
            if len == Some(0) {
                return Err(Error::format(&rec.data_path, "the data file is empty"));
            }
            (Box::new(f), len)
        };
        Ok(Self::from_reader(reader, rec.data_path.clone(), rec.datatype, clock, total))
    }

    /// Wraps any reader (used for tests and pipes).
    pub fn from_reader(
        reader: Box<dyn Read + Send>,
        path: PathBuf,
        datatype: Datatype,
        clock: StreamClock,
        total_bytes: Option<u64>,
    ) -> FileSource {
        FileSource {
            reader,
            path,
            datatype,
            clock,
            chunk_samples: DEFAULT_CHUNK_SAMPLES,
            next_sample: 0,
            bytes_read: 0,
            total_bytes,
            warnings: Vec::new(),
            nonfinite_total: 0,
            done: false,
        }
    }

    /// Sets the chunk size in complex samples (≥ 1).
    pub fn with_chunk_samples(mut self, n: usize) -> Self {
        self.chunk_samples = n.max(1);
        self
    }

    /// The stream's datatype.
    pub fn datatype(&self) -> Datatype {
        self.datatype
    }

    /// Total non-finite values replaced so far.
    pub fn nonfinite_total(&self) -> u64 {
        self.nonfinite_total
    }

    /// Reads until `buf` is full or the stream ends; returns the bytes read.
    fn fill(&mut self, buf: &mut [u8]) -> Result<usize> {
        let mut n = 0;
        while n < buf.len() {
            match self.reader.read(&mut buf[n..]) {
                Ok(0) => break,
                Ok(k) => n += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => {
                    return Err(Error::io(
                        &self.path,
                        std::io::Error::new(
                            e.kind(),
                            format!("read failed at byte {}: {e}", self.bytes_read + n as u64),
                        ),
                    ));
                }
            }
        }
        Ok(n)
    }
}

impl IqSource for FileSource {
    fn clock(&self) -> StreamClock {
        self.clock
    }

    fn read_chunk(&mut self, chunk: &mut IqChunk) -> Result<bool> {
        chunk.clock = self.clock;
        chunk.flagged.clear();
        if self.done {
            return Ok(false);
        }
        let bps = self.datatype.bytes_per_sample();
        let want = self.chunk_samples * bps;
        if !matches!(
            (&chunk.data, self.datatype),
            (IqData::Ci8(_), Datatype::Ci8) | (IqData::Ci16(_), Datatype::Ci16Le) | (IqData::Cf32(_), Datatype::Cf32Le)
        ) {
            chunk.data = IqData::new(self.datatype);
        }
        // Read into the chunk's own storage, viewed as bytes.
        let got = match &mut chunk.data {
            IqData::Ci8(v) => {
                v.resize(want, 0);
                self.fill(bytemuck::cast_slice_mut(v.as_mut_slice()))?
            }
            IqData::Ci16(v) => {
                v.resize(want / 2, 0);
                self.fill(bytemuck::cast_slice_mut(v.as_mut_slice()))?
            }
            IqData::Cf32(v) => {
                v.resize(want / 4, 0.0);
                self.fill(bytemuck::cast_slice_mut(v.as_mut_slice()))?
            }
        };
        self.bytes_read += got as u64;
        let whole = got / bps;
        if got < want {
            self.done = true;
            let rest = got - whole * bps;
            if rest > 0 {
                self.warnings.push(format!(
                    "{}: stream ends inside a sample at byte {} ({rest} of {bps} bytes); the partial sample is dropped",
                    self.path.display(),
                    self.bytes_read
                ));
            }
        }
        let floats = whole * 2;
        match &mut chunk.data {
            IqData::Ci8(v) => v.truncate(floats),
            IqData::Ci16(v) => {
                v.truncate(floats);
                if cfg!(target_endian = "big") {
                    v.iter_mut().for_each(|x| *x = i16::from_le(*x));
                }
            }
            IqData::Cf32(v) => {
                v.truncate(floats);
                if cfg!(target_endian = "big") {
                    v.iter_mut().for_each(|x| *x = f32::from_bits(u32::from_le(x.to_bits())));
                }
                let bad = flag_nonfinite(v, self.next_sample, &mut chunk.flagged);
                if bad > 0 {
                    self.nonfinite_total += bad;
                    for (a, b) in &chunk.flagged {
                        self.warnings.push(format!(
                            "{}: samples {a}..{b} (byte offset {}) are NaN or infinite; replaced by zeros, no bearing is made from them",
                            self.path.display(),
                            a * bps as u64
                        ));
                    }
                }
            }
        }
        chunk.first_sample = self.next_sample;
        self.next_sample += whole as u64;
        Ok(whole > 0)
    }

    fn take_warnings(&mut self) -> Vec<String> {
        std::mem::take(&mut self.warnings)
    }

    fn progress(&self) -> (u64, Option<u64>) {
        (self.bytes_read, self.total_bytes)
    }
}

/// A live pipe with no start time: waits for the first bytes of `r` and stamps the stream
/// from this host's UTC clock at that moment, less the samples that were already waiting;
/// returns a reader that gives those bytes, then the rest of `r`, and `rec` with that start.
pub fn stamp_on_arrival(
    mut r: impl std::io::Read + Send + 'static,
    rec: &super::Recording,
) -> crate::Result<(Box<dyn std::io::Read + Send>, super::Recording)> {
    use std::io::Read;
    let mut first = vec![0u8; 1 << 16];
    let n = loop {
        match r.read(&mut first) {
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            x => break x.map_err(|e| crate::Error::io(&rec.data_path, e))?,
        }
    };
    let now_us =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_micros() as i64).unwrap_or(0);
    first.truncate(n);
    let waiting_s = (n / rec.datatype.bytes_per_sample()) as f64 / rec.sample_rate_hz;
    let start_us = now_us - (waiting_s * 1e6).round() as i64;
    let reader = std::io::Cursor::new(first).chain(r);
    Ok((Box::new(reader), super::Recording { start_us, ..rec.clone() }))
}

/// Replaces the non-finite values of interleaved `v` (whose first sample is stream sample
/// `first`) by zeros and appends the sample ranges `[start, end)` that held them to
/// `flagged`; returns how many samples were bad.
fn flag_nonfinite(v: &mut [f32], first: u64, flagged: &mut Vec<(u64, u64)>) -> u64 {
    let mut bad = 0u64;
    for (i, pair) in v.chunks_exact_mut(2).enumerate() {
        if !(pair[0].is_finite() && pair[1].is_finite()) {
            pair[0] = 0.0;
            pair[1] = 0.0;
            bad += 1;
            let s = first + i as u64;
            match flagged.last_mut() {
                Some(r) if r.1 == s => r.1 = s + 1,
                _ => flagged.push((s, s + 1)),
            }
        }
    }
    bad
}

#[cfg(test)]
mod tests {
    use super::*;

    fn source(bytes: Vec<u8>, dt: Datatype, chunk: usize) -> FileSource {
        let clock = StreamClock { start_us: 0, sample_rate_hz: 1e3 };
        FileSource::from_reader(Box::new(std::io::Cursor::new(bytes)), "mem".into(), dt, clock, None)
            .with_chunk_samples(chunk)
    }

    #[test]
    fn reads_in_chunks_and_drops_partial_sample() {
        let bytes: Vec<u8> = (0..21u8).collect(); // 10 ci8 samples and one stray byte
        let mut s = source(bytes, Datatype::Ci8, 4);
        let mut c = IqChunk::new(Datatype::Ci8, s.clock());
        let mut firsts = vec![];
        let mut all = vec![];
        while s.read_chunk(&mut c).unwrap() {
            firsts.push(c.first_sample);
            if let IqData::Ci8(v) = &c.data {
                all.extend(v.iter().map(|&x| x as u8));
            }
        }
        assert_eq!(firsts, vec![0, 4, 8]);
        assert_eq!(all, (0..20u8).collect::<Vec<_>>());
        let w = s.take_warnings();
        assert_eq!(w.len(), 1);
        assert!(w[0].contains("byte 21"), "{w:?}");
    }

    #[test]
    fn flags_nonfinite() {
        let vals = [1.0f32, 2.0, f32::NAN, 0.0, 3.0, f32::INFINITY, 5.0, 6.0];
        let bytes: Vec<u8> = bytemuck::cast_slice(&vals).to_vec();
        let mut s = source(bytes, Datatype::Cf32Le, 16);
        let mut c = IqChunk::new(Datatype::Cf32Le, s.clock());
        assert!(s.read_chunk(&mut c).unwrap());
        assert_eq!(c.flagged, vec![(1, 3)]);
        if let IqData::Cf32(v) = &c.data {
            assert!(v.iter().all(|x| x.is_finite()));
            assert_eq!(v[6], 5.0);
        }
        assert_eq!(s.nonfinite_total(), 2);
        assert!(!s.take_warnings().is_empty());
        assert!(!s.read_chunk(&mut c).unwrap());
    }
}

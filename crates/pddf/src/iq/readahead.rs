//! Read-ahead: a source read on its own thread, a few chunks ahead of the estimators.
//!
//! The reading thread fills chunks (the kernel's copy out of the page cache, `cf32`'s NaN
//! scan) while the estimators work on the previous ones; chunks are swapped, never
//! copied, and go back to the reader for reuse, so memory stays at `depth + 2` chunks.

use super::{Datatype, IqChunk, IqSource, StreamClock};
use crate::Result;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};

/// What the reading thread sends for each chunk.
struct Filled {
    result: Result<bool>,
    chunk: IqChunk,
    warnings: Vec<String>,
    progress: (u64, Option<u64>),
}

/// An [`IqSource`] read ahead on a thread (see the module docs).
pub struct ReadAhead {
    clock: StreamClock,
    rx: Receiver<Filled>,
    recycle: SyncSender<IqChunk>,
    warnings: Vec<String>,
    progress: (u64, Option<u64>),
    ended: bool,
}

impl ReadAhead {
    /// Starts reading `src` on a thread, up to `depth` (≥ 1) chunks ahead.
    pub fn new(mut src: Box<dyn IqSource + Send>, depth: usize) -> ReadAhead {
        let clock = src.clock();
        let progress = src.progress();
        let depth = depth.max(1);
        let (tx, rx) = sync_channel::<Filled>(depth);
        let (recycle, spare) = sync_channel::<IqChunk>(depth + 2);
        std::thread::Builder::new()
            .name("pddf-read".into())
            .spawn(move || {
                loop {
                    let mut chunk = spare.try_recv().unwrap_or_else(|_| IqChunk::new(Datatype::Ci8, clock));
                    let result = src.read_chunk(&mut chunk);
                    let more = matches!(result, Ok(true));
                    let msg = Filled { result, chunk, warnings: src.take_warnings(), progress: src.progress() };
                    // The consumer is gone, or the stream ended: stop.
                    if tx.send(msg).is_err() || !more {
                        return;
                    }
                }
            })
            .expect("spawning the reader thread");
        ReadAhead { clock, rx, recycle, warnings: Vec::new(), progress, ended: false }
    }
}

impl IqSource for ReadAhead {
    fn clock(&self) -> StreamClock {
        self.clock
    }

    fn read_chunk(&mut self, chunk: &mut IqChunk) -> Result<bool> {
        if self.ended {
            return Ok(false);
        }
        let Ok(mut f) = self.rx.recv() else {
            self.ended = true;
            return Ok(false);
        };
        self.warnings.append(&mut f.warnings);
        self.progress = f.progress;
        std::mem::swap(chunk, &mut f.chunk);
        // Hand the consumed chunk back for reuse (dropped if the reader has enough).
        let _ = self.recycle.try_send(f.chunk);
        if !matches!(f.result, Ok(true)) {
            self.ended = true;
        }
        f.result
    }

    fn take_warnings(&mut self) -> Vec<String> {
        std::mem::take(&mut self.warnings)
    }

    fn progress(&self) -> (u64, Option<u64>) {
        self.progress
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::iq::{FileSource, IqData};
    use std::path::PathBuf;

    fn bytes(n: usize) -> Vec<u8> {
        (0..n).map(|i| (i * 7 % 251) as u8).collect()
    }

    fn drain(src: &mut dyn IqSource) -> (Vec<i8>, Vec<u64>, Vec<String>) {
        let mut chunk = IqChunk::new(Datatype::Ci8, src.clock());
        let (mut all, mut firsts, mut warns) = (Vec::new(), Vec::new(), Vec::new());
        while src.read_chunk(&mut chunk).unwrap() {
            firsts.push(chunk.first_sample);
            if let IqData::Ci8(v) = &chunk.data {
                all.extend_from_slice(v);
            }
            warns.extend(src.take_warnings());
        }
        warns.extend(src.take_warnings());
        (all, firsts, warns)
    }

    #[test]
    fn gives_the_same_stream_and_warnings_as_the_source() {
        let clock = StreamClock { start_us: 0, sample_rate_hz: 1e6 };
        // An odd byte count: a truncated last sample, with its warning.
        let data = bytes(2 * 10_000 + 1);
        let make = || {
            FileSource::from_reader(
                Box::new(std::io::Cursor::new(data.clone())),
                PathBuf::from("x.cs8"),
                Datatype::Ci8,
                clock,
                Some(data.len() as u64),
            )
            .with_chunk_samples(777)
        };
        let want = drain(&mut make());
        let mut ra = ReadAhead::new(Box::new(make()), 2);
        let got = drain(&mut ra);
        assert_eq!(got.0, want.0);
        assert_eq!(got.1, want.1);
        assert_eq!(got.2, want.2);
        assert!(!want.2.is_empty());
        assert_eq!(ra.progress().0, data.len() as u64);
        // After the end it stays ended.
        let mut c = IqChunk::new(Datatype::Ci8, clock);
        assert!(!ra.read_chunk(&mut c).unwrap());
    }

    #[test]
    fn passes_a_read_error_through() {
        struct Failing(usize);
        impl std::io::Read for Failing {
            fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
                if self.0 == 0 {
                    return Err(std::io::Error::other("disk on fire"));
                }
                let n = buf.len().min(self.0);
                self.0 -= n;
                buf[..n].fill(1);
                Ok(n)
            }
        }
        let clock = StreamClock { start_us: 0, sample_rate_hz: 1e6 };
        let src =
            FileSource::from_reader(Box::new(Failing(5000)), PathBuf::from("bad.cs8"), Datatype::Ci8, clock, None)
                .with_chunk_samples(1000);
        let mut ra = ReadAhead::new(Box::new(src), 3);
        let mut c = IqChunk::new(Datatype::Ci8, clock);
        assert!(ra.read_chunk(&mut c).unwrap());
        assert!(ra.read_chunk(&mut c).unwrap());
        let e = ra.read_chunk(&mut c).unwrap_err().to_string();
        assert!(e.contains("bad.cs8") && e.contains("disk on fire"), "{e}");
        assert!(!ra.read_chunk(&mut c).unwrap());
    }
}

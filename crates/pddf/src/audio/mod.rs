//! Classic Doppler DF audio: a receiver's audio carrying the rotation tone, and the
//! antenna switcher's north (sync) pulse, as a stereo WAV (docs/reference.md, "Doppler audio").
//!
//! ```text
//! WAV (stereo) ─┬─ audio channel ─────────────────┐
//!               └─ north channel → north::NorthDetector (pulse times, sub-sample)
//!                                                 └→ tone::ToneEstimator: the tone's
//!                     phase against the north-locked rotation, its SNR against the
//!                     neighbouring frequencies → bearing, σ, confidence (the IQ
//!                     estimators' semantics) → the same bearings CSV
//! ```
//!
//! A switched array on an FM receiver makes the audio carry a tone at the rotation rate
//! `f_r` whose phase against the switcher's north pulse is the bearing (plus a constant
//! north offset of the unit, the calibration's `bearing_offset_deg`). Between
//! transmissions an open squelch gives receiver hiss: there is no tone, its neighbouring
//! frequencies carry as much as the tone's, and the rows read low confidence.

pub mod north;
pub mod tone;

pub use north::NorthDetector;
pub use tone::{ToneConfig, ToneEstimator, ToneRow};

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// Which channel holds the receiver's audio (the other holds the north pulses).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AudioChannel {
    /// Left (channel 0), as rotaryclub and most units record it.
    #[default]
    Left,
    /// Right (channel 1).
    Right,
}

/// hound's reader over the file (its head perhaps mended: [`open_wav`]).
type Wav = hound::WavReader<Box<dyn std::io::Read + Send>>;

/// A stereo WAV read in blocks of frames, in bounded memory.
pub struct WavSource {
    path: PathBuf,
    reader: Wav,
    /// Sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Frames in the file.
    pub frames: u64,
    scale: f32,
    float: bool,
    audio: AudioChannel,
    read: u64,
    /// What was made of a header that did not say the data's size (`None` when it did).
    pub note: Option<String>,
}

/// Where a WAV's data chunk starts, what its header says of its size, and a frame's
/// bytes, from the RIFF chunks before it (`None` when the head is not a WAV's that can be
/// walked: hound then says why).
fn data_chunk(head: &[u8]) -> Option<(usize, u32, u64)> {
    let u16_at = |i: usize| Some(u16::from_le_bytes(head.get(i..i + 2)?.try_into().ok()?));
    let u32_at = |i: usize| Some(u32::from_le_bytes(head.get(i..i + 4)?.try_into().ok()?));
    if head.get(0..4)? != b"RIFF" || head.get(8..12)? != b"WAVE" {
        return None;
    }
    let (mut i, mut frame) = (12usize, None);
    loop {
        let (id, size) = (head.get(i..i + 4)?, u32_at(i + 4)?);
        if id == b"data" {
            return Some((i + 8, size, frame?));
        }
        if id == b"fmt " {
            let (channels, bits) = (u16_at(i + 10)? as u64, u16_at(i + 22)? as u64);
            frame = Some(bits.div_ceil(8) * channels).filter(|f| *f > 0);
        }
        i = i.checked_add(8 + size as usize + (size as usize & 1))?;
    }
}

/// Opens a WAV with hound; where the header's data size is 0 or past the end of the
/// file, its size field is set to what the file holds (whole frames) first.
fn open_wav(path: &Path) -> Result<(Wav, Option<String>)> {
    use std::io::Read;
    let bad = |e: hound::Error| Error::format(path, format!("not a WAV file: {e}"));
    let mut file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let len = file.metadata().map_err(|e| Error::io(path, e))?.len();
    let mut head = Vec::new();
    file.by_ref().take(1 << 16).read_to_end(&mut head).map_err(|e| Error::io(path, e))?;
    let rest = std::io::BufReader::new(file);
    let whole = |head: Vec<u8>, rest| -> Box<dyn Read + Send> { Box::new(std::io::Cursor::new(head).chain(rest)) };
    let Some((start, declared, frame)) = data_chunk(&head) else {
        return Ok((hound::WavReader::new(whole(head, rest)).map_err(bad)?, None));
    };
    let held = len.saturating_sub(start as u64);
    if (declared > 0 && declared as u64 <= held) || held < frame {
        return Ok((hound::WavReader::new(whole(head, rest)).map_err(bad)?, None));
    }
    // Whole frames, and no more than a size field holds.
    let data = (held - held % frame).min(u32::MAX as u64 / frame * frame);
    head[start - 4..start].copy_from_slice(&(data as u32).to_le_bytes());
    let note = format!(
        "{}: the WAV header says {declared} data bytes, the file holds {held} after the header: read to its end \
         ({} frames; a recorder stopped before it wrote the size, or one that streamed)",
        path.display(),
        data / frame
    );
    let r: Box<dyn Read + Send> = Box::new(std::io::Cursor::new(head).chain(rest).take(start as u64 + data));
    Ok((hound::WavReader::new(r).map_err(bad)?, Some(note)))
}

impl WavSource {
    /// Opens `path`: a stereo WAV of 8–32-bit integer or 32-bit float samples. A header
    /// whose data size is 0 or runs past the end of the file (a recorder that streamed,
    /// or was stopped before it wrote the size: `arecord` killed, `sox -t wav -` to a
    /// pipe) is read to the end of the file instead, with a warning ([`WavSource::note`]).
    pub fn open(path: &Path, audio: AudioChannel) -> Result<WavSource> {
        let (reader, note) = open_wav(path)?;
        let spec = reader.spec();
        if spec.channels != 2 {
            return Err(Error::format(
                path,
                format!(
                    "{} channel(s): a Doppler DF recording is stereo (the receiver's audio and the north pulse)",
                    spec.channels
                ),
            ));
        }
        if !(8_000..=384_000).contains(&spec.sample_rate) {
            return Err(Error::format(path, format!("sample rate {} Hz outside 8–384 kHz", spec.sample_rate)));
        }
        let float = spec.sample_format == hound::SampleFormat::Float;
        if !float && !(8..=32).contains(&spec.bits_per_sample) {
            return Err(Error::format(path, format!("{}-bit samples are not supported", spec.bits_per_sample)));
        }
        let scale = if float { 1.0 } else { 1.0 / (1u64 << (spec.bits_per_sample - 1)) as f32 };
        Ok(WavSource {
            note,
            path: path.to_path_buf(),
            frames: reader.duration() as u64,
            reader,
            sample_rate_hz: spec.sample_rate as f64,
            scale,
            float,
            audio,
            read: 0,
        })
    }

    /// Frames read so far.
    pub fn position(&self) -> u64 {
        self.read
    }

    /// Reads up to `max` frames into `audio` and `north` (cleared first); `false` at the
    /// end of the file. A truncated last frame is dropped; a read error names the file
    /// and the frame.
    pub fn read_block(&mut self, max: usize, audio: &mut Vec<f32>, north: &mut Vec<f32>) -> Result<bool> {
        audio.clear();
        north.clear();
        let (a, n) = match self.audio {
            AudioChannel::Left => (0, 1),
            AudioChannel::Right => (1, 0),
        };
        let mut frame = [0f32; 2];
        let mut k = 0;
        let (float, scale) = (self.float, self.scale);
        let mut samples: Box<dyn Iterator<Item = hound::Result<f32>>> = if float {
            Box::new(self.reader.samples::<f32>())
        } else {
            Box::new(self.reader.samples::<i32>().map(move |s| s.map(|v| v as f32 * scale)))
        };
        while audio.len() < max {
            match samples.next() {
                Some(Ok(v)) => {
                    frame[k] = if v.is_finite() { v } else { 0.0 };
                    k += 1;
                    if k == 2 {
                        audio.push(frame[a]);
                        north.push(frame[n]);
                        k = 0;
                    }
                }
                Some(Err(e)) => {
                    return Err(Error::format(
                        &self.path,
                        format!("cannot read frame {}: {e}", self.read + audio.len() as u64),
                    ));
                }
                None => break,
            }
        }
        drop(samples);
        self.read += audio.len() as u64;
        Ok(!audio.is_empty())
    }
}

/// Runs the north detector and the tone estimator over every block of `src`, applying
/// `cal` (its `bearing_offset_deg` is the unit's north offset), handing each bearing and
/// its tone level to `sink` and calling `tick` after every block. Stops early, keeping everything done,
/// when either returns an error. `start_us` is the UNIX time of the first frame.
pub fn run_audio(
    src: &mut WavSource,
    cfg: &ToneConfig,
    start_us: i64,
    cal: &crate::bearing::Calibration,
    sink: &mut dyn FnMut(&crate::doa::BearingEstimate, f64) -> std::io::Result<()>,
    tick: &mut dyn FnMut(&WavSource, &crate::bearing::RunSummary) -> std::io::Result<()>,
) -> Result<crate::bearing::RunSummary> {
    let clock = crate::iq::StreamClock { start_us, sample_rate_hz: src.sample_rate_hz };
    let mut north = NorthDetector::new(src.sample_rate_hz);
    let mut tone = ToneEstimator::new(cfg.clone(), clock);
    let (mut audio, mut pulse, mut ticks, mut out) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut sum = crate::bearing::RunSummary::default();
    let io = |e: std::io::Error| Error::io("output", e);
    while src.read_block(1 << 14, &mut audio, &mut pulse)? {
        sum.samples += audio.len() as u64;
        ticks.clear();
        north.process(&pulse, &mut ticks);
        tone.process(&audio, &ticks, &mut out);
        for r in out.drain(..) {
            let b = cal.apply(&r.bearing);
            sink(&b, r.tone_level).map_err(io)?;
            sum.bearings += 1;
            sum.confident += (b.confidence >= 0.5) as u64;
        }
        tick(src, &sum).map_err(io)?;
    }
    Ok(sum)
}

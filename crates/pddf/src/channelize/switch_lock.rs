//! The switch phase found blind and kept: a stage between the IQ source and the
//! estimators for streams whose switch offset nobody knows (`pddf live`, a raw stream,
//! metadata without one), and which may drop samples (a HackRF on a busy USB bus).
//!
//! It reads the stream in windows, sums the step energies of each ([`accumulate_steps`])
//! and finds the dwell boundaries from them ([`phase_from_steps`]):
//!
//! - **Lock.** Until locked, a window grows until the steps stand out (contrast ≥
//!   `min_contrast`, after at least `min_lock_s`) or `lock_s` passes; a window without a
//!   lock is handed on flagged (its bearings are dropped: the antennas are not known).
//! - **Renumbering.** Once the offset `o` is known, chunks are handed on with their stream
//!   indices advanced by a *shift* (`o` at first), so that estimators built for switch
//!   offset 0 see antenna `floor(n′/N) mod M` where the hardware had antenna
//!   `floor((n + o)/N) mod M`. The shift is made up at the start of the stream by
//!   flagged zeros, so the estimators' stream stays contiguous from sample 0; their
//!   clock must start `shift/Fs` earlier ([`SwitchLock::clock_start_us`]), and then each
//!   sample's time is the true one.
//! - **Checking.** Every `check_s` the window's offset is compared with the locked one.
//!   A dropped stretch of `d` samples moves it by `d mod N`: that is a slip. The window
//!   that holds it is handed on flagged, preceded by `δ` flagged zeros for the samples
//!   lost (δ = the move, plus whole dwells when the drop size is known to be a whole
//!   number of `transfer_samples`), so every sample after the drop has its true index,
//!   antenna and time again.
//! - **What cannot be seen.** Which dwell is antenna 0 is invisible blind (a whole-dwell
//!   slip reads as a rotation of every bearing by 360°/M): the bearings are ambiguous by
//!   `k·360°/M` unless a calibration says otherwise, and a drop of unknown size may add
//!   such a rotation. `SwitchLock::events` says so each time.
//!
//! A drop late in a window may show only in the next one, so each window is held until
//! the next is decided and a slip flags both: output is delayed by up to two windows
//! (2·`check_s`; `lock_s` before the lock), in bounded memory (their chunks). A lock
//! found after windows without one starts the made-up samples there, so times from then
//! on run late by under a dwell.

use super::switch_phase::{accumulate_steps, phase_from_steps};
use crate::array::ArrayConfig;
use crate::error::Result;
use crate::iq::{IqChunk, IqData, IqSource, StreamClock};
use std::collections::VecDeque;

/// Settings of the blind lock.
#[derive(Debug, Clone, PartialEq)]
pub struct SwitchLockConfig {
    /// Longest wait for a lock in one window, s.
    pub lock_s: f64,
    /// Shortest window a lock is taken from, s.
    pub min_lock_s: f64,
    /// Length of a checking window once locked, s.
    pub check_s: f64,
    /// Step contrast that counts as seen (noise alone gives about 1.1–1.3 over a second).
    pub min_contrast: f64,
    /// Samples per USB transfer, when drops are known to be whole transfers (a HackRF's:
    /// 131072): a slip then resolves its whole dwells too.
    pub transfer_samples: Option<u64>,
}

impl Default for SwitchLockConfig {
    fn default() -> Self {
        SwitchLockConfig { lock_s: 2.0, min_lock_s: 0.2, check_s: 0.5, min_contrast: 2.0, transfer_samples: None }
    }
}

/// What the lock saw, for the user.
#[derive(Debug, Clone, PartialEq)]
pub enum LockEvent {
    /// Locked: the offset found (samples, within a dwell), at the stream sample, with the
    /// contrast.
    Locked {
        /// Offset within a dwell, samples.
        offset_samples: u64,
        /// Input stream sample where the window began.
        at_sample: u64,
        /// Step contrast.
        contrast: f64,
    },
    /// No lock in a window: its bearings were dropped.
    NoLock {
        /// Input stream sample where the window began.
        at_sample: u64,
        /// Best contrast seen.
        contrast: f64,
    },
    /// A slip (dropped samples) inside the window beginning at `at_sample`: the window
    /// was flagged and `inserted` samples made up.
    Slip {
        /// Input stream sample where the window began.
        at_sample: u64,
        /// Old and new offsets within a dwell.
        from: u64,
        /// See `from`.
        to: u64,
        /// Samples inserted for those lost.
        inserted: u64,
        /// Whether the whole dwells of the drop were known (whole transfers).
        resolved: bool,
    },
}

impl std::fmt::Display for LockEvent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LockEvent::Locked { offset_samples, at_sample, contrast } => write!(
                f,
                "switch phase found blind at sample {at_sample}: offset {offset_samples} samples within a dwell \
                 (contrast {contrast:.1}); which dwell is antenna 0 cannot be seen blind, so the bearings are \
                 ambiguous by a multiple of 360°/M unless a calibration fixes it"
            ),
            LockEvent::NoLock { at_sample, contrast } => write!(
                f,
                "no switch phase in the window from sample {at_sample} (contrast {contrast:.1}: no signal strong \
                 enough to show the dwells); its bearings were dropped"
            ),
            LockEvent::Slip { at_sample, from, to, inserted, resolved } => write!(
                f,
                "samples dropped in the window from sample {at_sample}: the switch phase moved from {from} to {to}; \
                 that window's bearings were dropped and {inserted} samples made up{}",
                if *resolved {
                    ""
                } else {
                    " (drop size not known in whole dwells: later bearings may be rotated by a multiple of 360°/M)"
                }
            ),
        }
    }
}

/// Whether the steps `t`, whose phase is `now`, show that the phase `was` no longer
/// holds: the two lie more than 3 samples apart and the steps at `was` stand less than
/// 0.9 as high above the floor (the median) as at `now`. A step's energy falls off as
/// (L − δ)²/L² beside it, so this sees a move of about 5 % of a half-dwell, while the
/// peak's own wander (a few samples, on a plateau) is not one.
fn moved(t: &[f64], now: u64, was: u64) -> bool {
    let n = t.len() as u64;
    if n == 0 {
        return false;
    }
    let d = (now + n - was) % n;
    if d.min(n - d) <= 3 {
        return false;
    }
    let at = |o: u64| t[((n - o % n) % n) as usize];
    let mut v = t.to_vec();
    v.sort_by(f64::total_cmp);
    let floor = v[v.len() / 2];
    let (hi, lo) = (at(now) - floor, at(was) - floor);
    hi > 0.0 && lo < 0.9 * hi
}

/// The stage: an [`IqSource`] over another.
pub struct SwitchLock {
    inner: Box<dyn IqSource>,
    array: ArrayConfig,
    fs: f64,
    tag_offset_hz: f64,
    cfg: SwitchLockConfig,
    /// The offset within a dwell in force, once locked.
    locked: Option<u64>,
    /// Added to every input index on the way out.
    shift: u64,
    /// The window being read: its chunks, their samples, and their step energies.
    window: Vec<IqChunk>,
    window_samples: u64,
    steps: Vec<f64>,
    rotations: u64,
    out: VecDeque<IqChunk>,
    /// The next output index (the stream the estimators see is contiguous from 0).
    next_out: u64,
    ended: bool,
    events: Vec<LockEvent>,
    started: bool,
    /// The last decided window, held until the next is decided.
    held: Vec<IqChunk>,
    /// The shift at the first window (the estimators' clock starts this much earlier).
    clock_shift: u64,
    /// Each window chunk's own step energies and rotations.
    chunk_steps: Vec<(Vec<f64>, u64)>,
    /// Locks found, kept for [`IqSource::take_notes`].
    notes: Vec<LockEvent>,
}

impl SwitchLock {
    /// The stage over `inner`, for `array` (its `switch_offset_samples` is ignored: that
    /// is what is found) at `sample_rate_hz`, the tag `tag_offset_hz` from the centre.
    pub fn new(
        inner: Box<dyn IqSource>,
        array: &ArrayConfig,
        sample_rate_hz: f64,
        tag_offset_hz: f64,
        cfg: SwitchLockConfig,
    ) -> SwitchLock {
        let n = array.dwell_samples as usize;
        SwitchLock {
            inner,
            array: array.clone(),
            fs: sample_rate_hz,
            tag_offset_hz,
            cfg,
            locked: None,
            shift: 0,
            window: Vec::new(),
            window_samples: 0,
            steps: vec![0.0; n],
            rotations: 0,
            out: VecDeque::new(),
            next_out: 0,
            ended: false,
            events: Vec::new(),
            started: false,
            held: Vec::new(),
            clock_shift: 0,
            chunk_steps: Vec::new(),
            notes: Vec::new(),
        }
    }

    /// Reads until the first window is decided (locked or not: at most `lock_s` of
    /// signal) and returns its event; the estimators' clock is then
    /// [`Self::clock_start_us`].
    pub fn lock(&mut self) -> Result<Option<LockEvent>> {
        while !self.started && !self.ended {
            self.pump()?;
        }
        Ok(self.events.first().cloned())
    }

    /// The stage over `inner` for recording `rec`, locked ([`Self::lock`]), and the
    /// recording as the estimators behind it must see it: the switch offset 0 (the stage
    /// makes dwells start at its output's sample 0) and the start time the lock's.
    pub fn locked(
        inner: Box<dyn IqSource>,
        rec: &crate::iq::Recording,
        cfg: SwitchLockConfig,
    ) -> Result<(SwitchLock, crate::iq::Recording)> {
        let mut lock = SwitchLock::new(inner, &rec.array, rec.sample_rate_hz, rec.tag_offset_hz(), cfg);
        lock.lock()?;
        let mut rec = rec.clone();
        rec.array.switch_offset_samples = 0;
        rec.start_us = lock.clock_start_us();
        Ok((lock, rec))
    }

    /// The UNIX µs the estimators' clock must start at: the input's start less the shift
    /// made up at the start of the stream (so each output sample's time is its true one).
    pub fn clock_start_us(&self) -> i64 {
        self.inner.clock().start_us - (self.clock_shift as f64 * 1e6 / self.fs).round() as i64
    }

    /// What happened since the last call.
    pub fn take_events(&mut self) -> Vec<LockEvent> {
        std::mem::take(&mut self.events)
    }

    /// Reads one chunk of the input into the window, and decides the window when it is due.
    fn pump(&mut self) -> Result<()> {
        let mut c = IqChunk::new(crate::iq::Datatype::Ci8, self.inner.clock());
        if !self.inner.read_chunk(&mut c)? {
            self.ended = true;
            if !self.window.is_empty() {
                self.decide(true);
            } else {
                for c in std::mem::take(&mut self.held) {
                    self.emit(c);
                }
            }
            return Ok(());
        }
        let mut own = vec![0.0; self.steps.len()];
        let r = accumulate_steps(&c, &self.array, self.fs, self.tag_offset_hz, &mut own);
        self.steps.iter_mut().zip(&own).for_each(|(a, b)| *a += b);
        self.rotations += r;
        self.chunk_steps.push((own, r));
        self.window_samples += c.len() as u64;
        self.window.push(c);
        let secs = self.window_samples as f64 / self.fs;
        let due = match self.locked {
            None => {
                secs >= self.cfg.lock_s
                    || (secs >= self.cfg.min_lock_s
                        && self.rotations >= 2
                        && phase_from_steps(&self.steps, self.rotations).contrast >= self.cfg.min_contrast)
            }
            Some(_) => secs >= self.cfg.check_s,
        };
        if due {
            self.decide(false);
        }
        Ok(())
    }

    /// Decides the window: lock, check, or slip. The window is held back until the next
    /// one is decided (a drop late in a window shows only in the next), then handed on;
    /// at a slip both are flagged, behind the samples made up for those lost.
    fn decide(&mut self, last: bool) {
        let (insert, flag) = self.judge();
        self.started = true;
        self.release(insert, flag, last);
    }

    /// The window's verdict: the phase it shows (both halves, against the lock), the lock
    /// or slip it makes (an event), and the samples to make up and whether its output is
    /// flagged.
    fn judge(&mut self) -> (u64, bool) {
        let mut p = phase_from_steps(&self.steps, self.rotations);
        let at = self.window.first().map_or(0, |c| c.first_sample);
        let mut seen = self.rotations >= 2 && p.contrast >= self.cfg.min_contrast;
        let n = self.array.dwell_samples.max(1);
        // The two halves of the window must agree: a drop inside it shows as two phases.
        let (first, second, t1, t2) = self.halves();
        let clear = |h: &crate::channelize::SwitchPhase| h.rotations >= 2 && h.contrast >= self.cfg.min_contrast;
        let split = seen
            && clear(&first)
            && clear(&second)
            && (moved(&t2, second.offset_samples, first.offset_samples)
                || moved(&t1, first.offset_samples, second.offset_samples));
        if split {
            // The phase in force at the window's end is the second half's.
            p = second;
            seen = self.locked.is_some() || clear(&second);
        }
        let mut flag = split;
        let mut insert = 0u64;
        match (self.locked, seen) {
            (None, true) => {
                // The shift that makes antenna floor((n + o)/N) read as floor(n′/N).
                insert = (p.offset_samples + n - self.shift % n) % n;
                self.locked = Some(p.offset_samples);
                if !self.started {
                    self.clock_shift = insert;
                }
                self.events.push(LockEvent::Locked {
                    offset_samples: p.offset_samples,
                    at_sample: at,
                    contrast: p.contrast,
                });
            }
            (None, false) => {
                flag = true;
                self.events.push(LockEvent::NoLock { at_sample: at, contrast: p.contrast });
            }
            (Some(o), true) if split && !moved(&self.steps, p.offset_samples, o) && p.offset_samples == o => {
                // The two halves disagree but the window ends where it began: flag it, as a
                // slip made good (a drop of whole rotations leaves no phase move).
                flag = true;
            }
            // A slip needs the old phase to have faded: its steps at most half the new ones'
            // (noise moving the peak between two near-equal positions is not a drop).
            (Some(o), true) if split || moved(&self.steps, p.offset_samples, o) => {
                let (j, resolved) = self.resolve_drop(o, p.offset_samples);
                insert = j;
                flag = true;
                // A resolved drop says exactly where the phase went.
                self.locked = Some(if resolved { (o + insert) % n } else { p.offset_samples });
                self.events.push(LockEvent::Slip {
                    at_sample: at,
                    from: o,
                    to: p.offset_samples,
                    inserted: insert,
                    resolved,
                });
            }
            _ => {}
        }
        (insert, flag)
    }

    /// The samples lost between phase `o` and phase `to`, and whether that is exact: with
    /// drops of whole transfers, the smallest number of them (up to 64) that moves the
    /// phase by δ is the drop (made up whole, times and antennas stay true); within 12
    /// samples, as a window that holds the drop mixes both phases and moves the peak a few
    /// samples off either (6 seen at 25 dB). Otherwise δ itself, known modulo a dwell.
    fn resolve_drop(&self, o: u64, to: u64) -> (u64, bool) {
        let n = self.array.dwell_samples.max(1);
        let delta = (to + n - o) % n;
        let near = |a: u64| {
            let d = (a + n - delta) % n;
            d.min(n - d) <= 12
        };
        let j = self
            .cfg
            .transfer_samples
            .filter(|&t| t > 0)
            .and_then(|t| (1..=64u64).find(|j| near((j * t) % n)).map(|j| j * t));
        (j.unwrap_or(delta), j.is_some())
    }

    /// Sends on the held window, the samples made up (flagged zeros), and holds this
    /// window (flagged when `flag`, else its flagged ranges moved by the shift so far).
    fn release(&mut self, insert: u64, flag: bool, last: bool) {
        if flag && self.locked.is_some() {
            // A slip: the held window may hold the drop too.
            for c in self.held.iter_mut() {
                c.flagged = vec![(0, u64::MAX)];
            }
        }
        // The held window goes out first, then the samples made up, then (held) this one.
        let held = std::mem::take(&mut self.held);
        for c in held {
            self.emit(c);
        }
        if insert > 0 {
            let mut pad = IqChunk::new(crate::iq::Datatype::Ci8, self.window[0].clock);
            pad.data = match &self.window[0].data {
                IqData::Ci8(_) => IqData::Ci8(vec![0; 2 * insert as usize]),
                IqData::Ci16(_) => IqData::Ci16(vec![0; 2 * insert as usize]),
                IqData::Cf32(_) => IqData::Cf32(vec![0.0; 2 * insert as usize]),
            };
            pad.flagged = vec![(0, u64::MAX)];
            self.shift += insert;
            self.emit(pad);
        }
        for mut c in self.window.drain(..) {
            if flag {
                c.flagged = vec![(0, u64::MAX)];
            } else {
                let shift = self.shift;
                for r in c.flagged.iter_mut() {
                    *r = (r.0 + shift, r.1 + shift);
                }
            }
            self.held.push(c);
        }
        if last {
            let held = std::mem::take(&mut self.held);
            for c in held {
                self.emit(c);
            }
        }
        self.window_samples = 0;
        self.rotations = 0;
        self.steps.iter_mut().for_each(|v| *v = 0.0);
        self.chunk_steps.clear();
    }

    /// The switch phase of the window's first and second halves (by chunks), and their
    /// step energies.
    fn halves(&self) -> (crate::channelize::SwitchPhase, crate::channelize::SwitchPhase, Vec<f64>, Vec<f64>) {
        let k = self.chunk_steps.len().div_ceil(2);
        let sum = |part: &[(Vec<f64>, u64)]| {
            let mut t = vec![0.0; self.steps.len()];
            let mut r = 0;
            for (v, rr) in part {
                t.iter_mut().zip(v).for_each(|(a, b)| *a += b);
                r += rr;
            }
            (phase_from_steps(&t, r), t)
        };
        let ((a, ta), (b, tb)) = (sum(&self.chunk_steps[..k]), sum(&self.chunk_steps[k..]));
        (a, b, ta, tb)
    }

    /// Hands a chunk on at the next output index (a whole-chunk flag, `(0, MAX)`, becomes
    /// the chunk's own range).
    fn emit(&mut self, mut c: IqChunk) {
        let len = c.len() as u64;
        c.first_sample = self.next_out;
        if c.flagged.first() == Some(&(0, u64::MAX)) {
            c.flagged = vec![(self.next_out, self.next_out + len)];
        }
        self.next_out += len;
        self.out.push_back(c);
    }
}

impl IqSource for SwitchLock {
    fn clock(&self) -> StreamClock {
        StreamClock { start_us: self.clock_start_us(), sample_rate_hz: self.fs }
    }

    fn read_chunk(&mut self, chunk: &mut IqChunk) -> Result<bool> {
        while self.out.is_empty() && !self.ended {
            self.pump()?;
        }
        match self.out.pop_front() {
            Some(c) => {
                *chunk = c;
                Ok(true)
            }
            None => Ok(false),
        }
    }

    /// The input's warnings, and the slips and windows without a lock (bearings lost).
    fn take_warnings(&mut self) -> Vec<String> {
        let mut w = self.inner.take_warnings();
        let (locks, rest): (Vec<LockEvent>, Vec<LockEvent>) =
            self.take_events().into_iter().partition(|e| matches!(e, LockEvent::Locked { .. }));
        self.notes.extend(locks);
        w.extend(rest.into_iter().map(|e| e.to_string()));
        w
    }

    /// The locks found.
    fn take_notes(&mut self) -> Vec<String> {
        let mut n = self.inner.take_notes();
        let (locks, rest): (Vec<LockEvent>, Vec<LockEvent>) =
            self.take_events().into_iter().partition(|e| matches!(e, LockEvent::Locked { .. }));
        self.events.extend(rest);
        n.extend(std::mem::take(&mut self.notes).into_iter().chain(locks).map(|e| e.to_string()));
        n
    }

    fn progress(&self) -> (u64, Option<u64>) {
        self.inner.progress()
    }
}

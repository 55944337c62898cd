//! The one contract of the streaming stages: `process` a chunk of input (contiguous with
//! the last), appending what it completes to `out`; `finish` at the end of the stream,
//! appending what waited for more input; `reset`, after which the stage runs on as a new
//! one built with the same configuration would. The output never depends on how the
//! input was cut into chunks (`tests/chunking.rs` checks every stage, and that `reset`
//! forgets everything).
//!
//! Configuration and state are apart in each: what `new` is given (and the tables built
//! from it) never changes; what the stream teaches is one state value that `reset`
//! replaces whole (`DwellState`, `FirState`), or the stage is rebuilt from its
//! configuration (the pulse and north detectors), so a reset cannot forget to forget.
//!
//! The stages: [`crate::channelize::DwellIntegrator`] and
//! [`crate::dsp::FreqXlatingFirDecimator`] (IQ → per-dwell sums, or the decimated
//! channel), [`crate::bearing::PulseDetector`] (bearings → pulses) and
//! [`crate::audio::NorthDetector`] (the sync channel → north pulses). The estimators
//! keep their own [`crate::doa::BearingEstimator`] trait (process and finish; a reset
//! is a new estimator, as they hold large tables and, for the doppler chain, a thread).
//! The online localizer ([`crate::localize::online::Online`]) has the same three steps
//! over bearing rows, given the track: `tests/chunking.rs` runs it through the same check.

/// A streaming stage (see the module docs).
pub trait Stage {
    /// What one call consumes (a chunk).
    type Input: ?Sized;
    /// What it produces.
    type Output;
    /// Consumes `input`, appending every output completed to `out`.
    fn process(&mut self, input: &Self::Input, out: &mut Vec<Self::Output>);
    /// At the end of the stream: appends the outputs still waiting for more input.
    fn finish(&mut self, _out: &mut Vec<Self::Output>) {}
    /// Forgets everything the stream taught it (state), keeping its configuration.
    fn reset(&mut self);
}

impl Stage for crate::channelize::DwellIntegrator {
    type Input = crate::iq::IqChunk;
    type Output = crate::channelize::DwellSum;
    fn process(&mut self, input: &Self::Input, out: &mut Vec<Self::Output>) {
        crate::channelize::DwellIntegrator::process(self, input, out)
    }
    fn reset(&mut self) {
        crate::channelize::DwellIntegrator::reset(self)
    }
}

impl Stage for crate::dsp::FreqXlatingFirDecimator {
    type Input = crate::iq::IqChunk;
    type Output = num_complex::Complex32;
    fn process(&mut self, input: &Self::Input, out: &mut Vec<Self::Output>) {
        crate::dsp::FreqXlatingFirDecimator::process(self, input, out)
    }
    /// As new: the next output's window starts at sample 0.
    fn reset(&mut self) {
        crate::dsp::FreqXlatingFirDecimator::reset(self, 0)
    }
}

impl Stage for crate::bearing::PulseDetector {
    type Input = [crate::doa::BearingEstimate];
    type Output = crate::bearing::PulseRecord;
    fn process(&mut self, input: &Self::Input, out: &mut Vec<Self::Output>) {
        for b in input {
            crate::bearing::PulseDetector::process(self, b, out);
        }
    }
    fn finish(&mut self, out: &mut Vec<Self::Output>) {
        crate::bearing::PulseDetector::finish(self, out)
    }
    fn reset(&mut self) {
        crate::bearing::PulseDetector::reset(self)
    }
}

impl Stage for crate::audio::NorthDetector {
    type Input = [f32];
    type Output = f64;
    fn process(&mut self, input: &Self::Input, out: &mut Vec<Self::Output>) {
        crate::audio::NorthDetector::process(self, input, out)
    }
    fn reset(&mut self) {
        crate::audio::NorthDetector::reset(self)
    }
}

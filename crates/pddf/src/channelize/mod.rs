//! Channelizers: from the wideband IQ stream to the tag's channel at 0 Hz.
//!
//! [`DwellIntegrator`] is the coherent estimator's channelizer: it shifts the tag to
//! 0 Hz, removes the receiver's DC offset, and integrates each antenna dwell (minus a
//! guard for the switching transient) in two halves — a boxcar low-pass matched to the
//! dwell, decimated to one value per dwell. The Doppler chain uses the
//! [`crate::dsp::FreqXlatingFirDecimator`] directly, as the paper's flowgraph does.

pub mod dwell;

pub use dwell::{DwellIntegrator, DwellSum};

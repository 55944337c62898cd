//! Channelizers: from the wideband IQ stream to the tag's channel at 0 Hz.
//!
//! [`DwellIntegrator`] is the coherent estimator's channelizer: it shifts the tag to
//! 0 Hz, removes the receiver's DC offset, and integrates each antenna dwell (minus a
//! guard for the switching transient) in two halves — a boxcar low-pass matched to the
//! dwell, decimated to one value per dwell. The Doppler chain uses the
//! [`crate::dsp::FreqXlatingFirDecimator`] directly, as the paper's flowgraph does.
//! [`find_switch_phase`] finds where the dwells start from the signal itself, and
//! [`SwitchLock`] keeps finding it in a stream that may drop samples.

pub mod carrier;
pub mod dwell;
pub mod switch_lock;
pub mod switch_phase;

pub use carrier::{CarrierConfig, CarrierTracker};
pub use dwell::{DwellIntegrator, DwellSum};
pub use switch_lock::{LockEvent, SwitchLock, SwitchLockConfig};
pub use switch_phase::{SwitchPhase, find_switch_phase};

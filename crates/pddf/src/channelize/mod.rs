//! Channelizers: from the wideband IQ stream to the tag's channel at 0 Hz.
//!
//! [`DwellIntegrator`] is the coherent estimator's channelizer: it shifts the tag to
//! 0 Hz, removes the receiver's DC offset, and integrates each antenna dwell (minus a
//! guard for the switching transient) in two halves — a boxcar low-pass matched to the
//! dwell, decimated to one value per dwell. The Doppler chain uses the
//! [`crate::dsp::FreqXlatingFirDecimator`] directly, as the paper's flowgraph does.
//! [`find_switch_phase`] finds where the dwells start from the signal itself, and
//! [`SwitchLock`] keeps finding it in a stream that may drop samples.

pub mod band;
pub mod carrier;
pub mod dwell;
pub mod switch_lock;
pub mod switch_phase;

pub use carrier::{CarrierConfig, CarrierTracker};
pub use dwell::{DwellIntegrator, DwellSum};
pub use switch_lock::{LockEvent, SwitchLock, SwitchLockConfig};
pub use switch_phase::{SwitchPhase, find_switch_phase};

/// What stands between a source and the estimators, chosen from what is known of it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FrontEnd {
    /// Follow the tag's carrier within ±5 kHz ([`CarrierTracker`]).
    pub track_carrier: bool,
    /// No switch offset is known: find it from the signal and keep it ([`SwitchLock`]).
    pub blind: bool,
    /// The source's transfer size, where drops are whole transfers (a radio).
    pub transfer_samples: Option<u64>,
}

/// `src` behind the stages `fe` asks for, and the recording as the estimators behind them
/// must see it; what each stage does is said to `say`.
pub fn front_end(
    src: Box<dyn crate::iq::IqSource>,
    rec: &crate::iq::Recording,
    fe: &FrontEnd,
    say: &mut dyn FnMut(String),
) -> crate::Result<(Box<dyn crate::iq::IqSource>, crate::iq::Recording)> {
    let src: Box<dyn crate::iq::IqSource> = if fe.track_carrier {
        let cfg = CarrierConfig::default();
        say(format!("following the tag's carrier within ±{:.0} Hz of {:.0} Hz", cfg.search_hz, rec.tag_freq_hz));
        Box::new(CarrierTracker::new(src, rec.sample_rate_hz, rec.tag_offset_hz(), cfg))
    } else {
        src
    };
    if !fe.blind {
        return Ok((src, rec.clone()));
    }
    say("no switch offset known (metadata, --switch-offset or a calibration): finding it from the signal".into());
    let cfg = SwitchLockConfig { transfer_samples: fe.transfer_samples, ..Default::default() };
    let (lock, rec) = SwitchLock::locked(src, rec, cfg)?;
    Ok((Box::new(lock), rec))
}

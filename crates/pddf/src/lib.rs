//! # pddf — pseudo-Doppler direction finding for radio-tagged animals
//!
//! The library core. It knows nothing of command lines or plotting. Its stages are
//! synchronous, with two exceptions that each own one helper thread: [`iq::ReadAhead`]
//! reads a file a few chunks ahead of the estimators, and the doppler estimator runs its
//! chain after stage 1 a chunk behind on a second core (`DopplerConfig::threaded`).
//! [`output::live`], the field station's state, is shared between the caller's threads
//! (one lock, a bounded queue per client) but starts none.
//! The modules follow the data flow of `docs/reference.md`:
//!
//! ```text
//! iq (SigMF / raw files, stdin) → dsp primitives → channelize (tag to 0 Hz, per-dwell sums,
//!    the switch phase) → doa estimators (coherent, doppler: where a bearing is computed)
//!    → bearing (records, calibration, pulses) ─┐
//! gps (track CSV, GPX, NMEA, heading CSV; poses) ┴→ localize (the localizer: observe pools
//!    bearings into windows and weighs each row, batch and filter weigh the windows, the
//!    filter's resample–move moves the cloud; clock finds a clock offset) → output
//! ```
//!
//! Where to look first:
//! - a bearing is computed in [`doa`] (`coherent::CoherentEstimator::process`, the
//!   default; `doppler` is the paper's chain), from the per-dwell sums of
//!   [`channelize::dwell`]; a source's front end (blind switch lock, carrier tracking) is
//!   [`channelize::front_end`];
//! - a bearing is weighed in [`localize::observe`] (pooled into windows, each row's
//!   weight) and [`localize::weights`] (each particle's likelihood);
//! - the cloud moves in [`localize::motion`] (in time) and [`localize::mh`] (towards the
//!   posterior); [`localize::job`] is a whole run from files;
//! - what people open: [`output`] (estimates, GeoJSON, KML, the run summary), its
//!   [`output::feeds`] (KrakenSDR, CoT) and [`output::live`] (`pddf serve`'s state).
//!
//! `sim` produces every input from a described scenario so each stage can be tested
//! against truth ([`sim::paper`] holds the paper's experiments, [`sim::files`] writes
//! them as files). [`simd`] is the one SIMD layer: the targets the hot loops are built
//! for and the intrinsics kernels. Radians inside, degrees at the edges; every angle
//! wrap lives in [`angle`].

#![warn(clippy::undocumented_unsafe_blocks, clippy::missing_safety_doc)]

pub mod angle;
pub mod array;
pub mod audio;
pub mod bearing;
pub mod channelize;
pub mod doa;
pub mod dsp;
pub mod error;
pub mod geo;
pub mod gps;
pub mod iq;
pub mod localize;
pub mod output;
pub mod plan;
pub mod sim;
pub mod simd;
pub mod stage;
pub mod units;

pub use error::{Error, Result};

//! # pddf — pseudo-Doppler direction finding for radio-tagged animals
//!
//! The library core. It is synchronous and knows nothing of command lines, plotting or
//! threads. The modules follow the data flow of `DESIGN.md`:
//!
//! ```text
//! iq (SigMF / raw files, stdin) → dsp primitives → channelize (tag to 0 Hz, per-dwell sums)
//!    → doa estimators (coherent, doppler) → bearing records (timestamp, bearing, confidence)
//! ```
//!
//! `sim` produces every input from a described scenario so each stage can be tested
//! against truth. Radians inside, degrees at the edges; every angle wrap lives in
//! [`angle`].

pub mod angle;
pub mod array;
pub mod bearing;
pub mod channelize;
pub mod doa;
pub mod dsp;
pub mod error;
pub mod geo;
pub mod gps;
pub mod iq;
pub mod output;
pub mod sim;
pub mod track;

pub use error::{Error, Result};

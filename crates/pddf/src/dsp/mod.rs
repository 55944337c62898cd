//! DSP primitives: vector kernels, filter design, FIR decimation, biquads, FM demodulation.
//!
//! Pure maths that knows nothing of arrays, bearings or files. Stateful stages follow
//! one pattern: configuration checked in `new`, history and scratch kept in fields,
//! `process` appends what becomes available, `reset` forgets the history.

pub mod approx;
pub mod biquad;
pub mod fir;
pub mod kernels;
pub mod nco;

pub use biquad::Biquad;
pub use fir::{FreqXlatingFirDecimator, design_lowpass};

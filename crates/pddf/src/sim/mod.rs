//! The simulator: every input of the pipeline from a described scenario, with the truth.
//!
//! [`recording`] makes IQ of a switched array receiving a tag, with the impairments a
//! HackRF shows. Seeded and reproducible: the same scenario and seed give the same bytes.

pub mod along_track;
pub mod eval;
pub mod files;
pub mod generator;
pub mod montecarlo;
pub mod paper;
pub mod path;
pub mod platform_eval;
pub mod recording;
pub mod survey;
pub mod tower_eval;
pub mod towers;

pub use recording::{BearingSchedule, Impairments, Multipath, Pulse, RecordingGenerator, RecordingScenario};

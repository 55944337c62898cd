//! The paper's experiments (section IV) as scenarios, shared by `pddf demo`, `pddf
//! evaluate`'s cart case, the benches and the tests.
//!
//! - The anechoic chamber: a 2.4 GHz source, a 4-antenna array of 3 cm radius with
//!   antenna 2 facing the source, rotated 180° halfway ([`chamber_scenario`]).
//! - Data set 1: a cart pulled at walking speed along a straight path, a 150 MHz tag about
//!   90 m from the path, the transmitter off for the middle third.
//! - Data set 2: the cart circling the tag ([`field_sets`]).
//! - Table I's rows: which data set, which starting grid, and the paper's total error
//!   ([`TABLE_I`]).

use super::survey::{PathKind, SurveyScenario};
use super::{BearingSchedule, Impairments, RecordingScenario};
use crate::angle::{diff_deg, wrap_360};

/// The chamber scenario.
pub fn chamber_scenario(quick: bool) -> RecordingScenario {
    let duration = if quick { 1.0 } else { 4.0 };
    RecordingScenario {
        sample_rate_hz: 2e6,
        center_freq_hz: 2.4e9 - 150e3,
        tag_freq_hz: 2.4e9,
        antennas: 4,
        dwell_samples: 1515,
        radius_m: Some(0.03),
        duration_s: duration,
        snr_db_1khz: 30.0,
        seed: 2020,
        // Antenna 2 (at 180°) roughly facing the source, then the array turned ~180°.
        bearing: BearingSchedule::Flip { start_deg: 175.0, by_deg: 180.0, at_s: duration / 2.0 },
        impairments: Impairments::hackrf(),
        ..Default::default()
    }
}

/// One of the paper's outdoor data sets: the survey and the radio that hears it.
pub struct FieldSet {
    /// "1" or "2", as in the paper's Table I.
    pub name: &'static str,
    /// File prefix in the output folder.
    pub key: &'static str,
    /// What it is.
    pub title: &'static str,
    /// The platform, the tag and the physical bearing errors.
    pub survey: SurveyScenario,
    /// The receiver: a HackRF at 2 MS/s, four antennas on the paper's 0.44 m square.
    pub radio: RecordingScenario,
}

/// The radio of both data sets: 150 MHz, 2 MS/s, 1515-sample dwells (330 Hz), HackRF
/// impairments, 15 dB in 1 kHz (about 6° per bearing). Over minutes a warmed-up TCXO
/// drifts slowly: 0.05 Hz/s here (the short-recording preset's 2 Hz/s would walk the
/// carrier 300 Hz in a run).
pub fn field_radio(seed: u64) -> RecordingScenario {
    RecordingScenario {
        sample_rate_hz: 2e6,
        center_freq_hz: 150.0e6 - 150e3,
        tag_freq_hz: 150.0e6,
        antennas: 4,
        dwell_samples: 1515,
        snr_db_1khz: 15.0,
        impairments: Impairments { drift_hz_per_s: 0.05, ..Impairments::hackrf() },
        seed,
        ..Default::default()
    }
}

/// The cart's own bearing errors, beside the radio's: the array flexes (a slow AR(1)
/// error) and rattles on the path (a ripple), and it sits 1.5° off the heading the
/// GPS/compass reports; no white error (the IQ's noise gives it).
pub fn cart() -> SurveyScenario {
    SurveyScenario {
        speed_mps: 1.3,
        corr_deg: 1.5,
        corr_time_s: 3.0,
        ripple_deg: 2.0,
        ripple_hz: 0.8,
        bias_deg: 1.5,
        outlier_rate: 0.0,
        white_deg: 0.0,
        gps_noise_m: 1.0,
        heading_noise_deg: 1.0,
        ..Default::default()
    }
}

/// Data set 1's survey, `duration_s` long.
pub fn data_set_1(duration_s: f64, seed: u64) -> SurveyScenario {
    SurveyScenario {
        seed,
        duration_s,
        path: PathKind::Line,
        // Long enough that the cart goes one way only.
        path_size_m: 1.3 * duration_s + 10.0,
        tag_east_m: 20.0,
        tag_north_m: 90.0,
        off_intervals_s: vec![(duration_s / 3.0, 2.0 * duration_s / 3.0)],
        ..cart()
    }
}

/// Data set 2's survey, `duration_s` long.
pub fn data_set_2(duration_s: f64, seed: u64) -> SurveyScenario {
    SurveyScenario {
        seed,
        duration_s,
        path: PathKind::Circle,
        path_size_m: 30.0,
        tag_east_m: 4.0,
        tag_north_m: -3.0,
        ..cart()
    }
}

/// The two outdoor data sets (60 s instead of 150 s with `quick`).
pub fn field_sets(quick: bool, seed: u64) -> Vec<FieldSet> {
    let d = if quick { 60.0 } else { 150.0 };
    vec![
        FieldSet {
            name: "1",
            key: "ds1",
            title: "data set 1: cart along a straight path, tag 90 m from the path, transmitter off for the middle third",
            survey: data_set_1(d, 101 + seed),
            radio: field_radio(1001 + seed),
        },
        FieldSet {
            name: "2",
            key: "ds2",
            title: "data set 2: cart circling the tag",
            survey: data_set_2(d, 202 + seed),
            radio: field_radio(2002 + seed),
        },
    ]
}

/// One row of the paper's Table I.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableRow {
    /// The data set as the table names it ("1", "2", "2 tuned").
    pub data_set: &'static str,
    /// The data set's key in [`FieldSet::key`].
    pub key: &'static str,
    /// The starting grid as the table names it.
    pub grid: &'static str,
    /// Side of the starting grid, m.
    pub grid_m: f64,
    /// Whether the filters are tuned to the set-up (the paper's "tuned" row).
    pub tuned: bool,
    /// The paper's total error of the final estimate, m.
    pub paper_total_m: f64,
}

/// The rows of Table I.
pub const TABLE_I: [TableRow; 5] = [
    TableRow { data_set: "1", key: "ds1", grid: "200 m", grid_m: 200.0, tuned: false, paper_total_m: 22.37 },
    TableRow { data_set: "1", key: "ds1", grid: "2 km", grid_m: 2000.0, tuned: false, paper_total_m: 22.38 },
    TableRow { data_set: "2", key: "ds2", grid: "200 m", grid_m: 200.0, tuned: false, paper_total_m: 8.84 },
    TableRow { data_set: "2", key: "ds2", grid: "2 km", grid_m: 2000.0, tuned: false, paper_total_m: 8.87 },
    TableRow { data_set: "2 tuned", key: "ds2", grid: "200 m", grid_m: 200.0, tuned: true, paper_total_m: 4.57 },
];

/// The two highest peaks of a 5° histogram at least 90° apart, degrees (bin centres).
pub fn two_peaks(bearings: &[f64]) -> (f64, f64) {
    let h = histogram_5deg(bearings);
    let first = (0..72).max_by_key(|&i| h[i]).unwrap_or(0);
    let second = (0..72)
        .filter(|&i| diff_deg(i as f64 * 5.0, first as f64 * 5.0).abs() >= 90.0)
        .max_by_key(|&i| h[i])
        .unwrap_or(0);
    (first as f64 * 5.0 + 2.5, second as f64 * 5.0 + 2.5)
}

/// Counts of bearings in 72 bins of 5° from 0°.
pub fn histogram_5deg(bearings: &[f64]) -> [usize; 72] {
    let mut h = [0usize; 72];
    for &b in bearings {
        h[(wrap_360(b) / 5.0) as usize % 72] += 1;
    }
    h
}

//! Bearing records.

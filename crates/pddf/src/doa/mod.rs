//! Bearing estimators.

//! Doppler (stub)

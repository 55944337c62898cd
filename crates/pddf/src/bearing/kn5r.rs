//! The KN5R-RDF "C" sentence, for the displays and loggers built for classic Doppler DF
//! units (KR6DD's RPiDDFengine defines the fields, the KN5R-RDF project the layout).
//!
//! 26 characters, fixed width, one per bearing:
//!
//! ```text
//! C AAAA MMM TTT UUUUUUUUUUUUUUU     (no spaces in the sentence)
//!   │    │   │   └ UNIX time of the bearing, ms, 15 digits
//!   │    │   └ tone level, thousandths of full scale, 0–999
//!   │    └ quality: the mean resultant length of the phase, ×999
//!   └ bearing ×10, 0–3599
//! ```
//!
//! The quality is a coherence, 1 when every look agrees: from pddf's σ it is the mean
//! resultant length of a phase scattered by σ, `exp(−σ²/2)` (0 for σ = 180°, pddf's
//! "nothing seen"). The tone level is an
//! absolute amplitude: the rotation tone's for Doppler audio; an IQ estimator has no
//! audio tone and writes 000 (the quality carries the signal's worth). A bearing that
//! is not finite writes no sentence: a fixed-width field cannot say "none".

use crate::doa::BearingEstimate;

/// The "C" sentence of bearing `b` (its UNIX time in `b.timestamp_us`), with the tone
/// level `tone_level` in full-scale units where there is one; `None` for a bearing
/// that is not a number.
pub fn c_sentence(b: &BearingEstimate, tone_level: Option<f64>) -> Option<String> {
    if !b.bearing_deg.is_finite() {
        return None;
    }
    let angle = ((b.bearing_deg.rem_euclid(360.0) * 10.0).round() as u32) % 3600;
    let sigma = b.sigma_deg.to_radians();
    // σ of 180° is pddf's "nothing seen": no coherence at all.
    let quality = if sigma.is_finite() && b.sigma_deg < 180.0 { (-0.5 * sigma * sigma).exp() } else { 0.0 };
    let quality = (quality.clamp(0.0, 1.0) * 999.0).round() as u32;
    let tone =
        tone_level.filter(|t| t.is_finite()).map_or(0, |t| (t.clamp(0.0, 1.0) * 1000.0).round().min(999.0) as u32);
    let ms = b.timestamp_us.div_euclid(1000).clamp(0, 999_999_999_999_999);
    Some(format!("C{angle:04}{quality:03}{tone:03}{ms:015}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_sit_where_a_fixed_width_reader_looks() {
        let b = BearingEstimate {
            timestamp_us: 1_681_128_004_513_250,
            center_sample: 0.0,
            bearing_deg: 287.26,
            confidence: 1.0,
            sigma_deg: 0.0,
            snr_db_1khz: 20.0,
        };
        let s = c_sentence(&b, Some(0.084)).unwrap();
        assert_eq!(s, "C2873999084001681128004513");
        assert_eq!(s.len(), 26);
        // σ of 1 rad scatters the phase to a resultant length of e^(−1/2).
        let s = c_sentence(&BearingEstimate { sigma_deg: 1f64.to_degrees(), bearing_deg: 359.97, ..b }, None).unwrap();
        assert_eq!(&s[1..5], "0000");
        assert_eq!(&s[5..8], format!("{:03}", (999.0 * (-0.5f64).exp()).round() as u32));
        assert_eq!(&s[8..11], "000");
        assert!(c_sentence(&BearingEstimate { bearing_deg: f64::NAN, ..b }, None).is_none());
        let s = c_sentence(&BearingEstimate { sigma_deg: 180.0, ..b }, Some(7.0)).unwrap();
        assert_eq!(&s[5..11], "000999");
    }
}

//! A HackRF One with an Opera Cake as an [`IqSource`] (feature `hackrf`): the radio
//! opened and set up (sample rate, centre frequency, gains, the Opera Cake in time mode
//! over the given ports), then its receive stream, one USB transfer per chunk, stamped
//! from the host's UTC clock at the start. Uses the pure-Rust `waverave-hackrf` driver
//! (nusb: no C USB library). `iq::fake` stands in for it where there is no radio.

use super::{Datatype, IqChunk, IqData, IqSource, StreamClock};
use crate::error::{Error, Result};
use waverave_hackrf::{OperacakeDwell, OperacakeMode, Receive};

/// How to set up the radio.
#[derive(Debug, Clone, PartialEq)]
pub struct HackRfConfig {
    /// Sample rate, S/s.
    pub sample_rate_hz: f64,
    /// Centre frequency, Hz.
    pub center_freq_hz: f64,
    /// The RF amplifier.
    pub amp: bool,
    /// LNA (IF) gain, dB (0–40, steps of 8).
    pub lna_db: u16,
    /// VGA (baseband) gain, dB (0–62, steps of 2).
    pub vga_db: u16,
    /// Samples on each port before the Opera Cake switches to the next.
    pub dwell_samples: u32,
    /// The Opera Cake ports in switching order (0 = A1 … 7 = B4).
    pub ports: Vec<u8>,
}

/// Bytes in one USB transfer (ci8: two bytes a sample).
pub const TRANSFER_BYTES: usize = 1 << 17;

/// The HackRF's receive stream (blocking on each transfer).
pub struct HackRfSource {
    rx: Receive,
    clock: StreamClock,
    next: u64,
    warnings: Vec<String>,
}

impl HackRfSource {
    /// Opens the first HackRF, sets it up as `cfg` says and starts receiving. An error
    /// names what failed: no device (or no permission to open it), no Opera Cake, a
    /// setting the radio refused.
    pub fn open(cfg: &HackRfConfig) -> Result<HackRfSource> {
        let rf = waverave_hackrf::open_hackrf().map_err(|e| {
            Error::Device(format!("no HackRF found ({e}); is it plugged in, and may this user open its USB device?"))
        })?;
        pollster::block_on(async {
            rf.set_sample_rate(cfg.sample_rate_hz).await?;
            rf.set_freq(cfg.center_freq_hz.round() as u64).await?;
            rf.set_amp_enable(cfg.amp).await?;
            rf.set_lna_gain(cfg.lna_db).await?;
            rf.set_vga_gain(cfg.vga_db).await?;
            let boards = rf.operacake_boards().await?;
            let Some(&addr) = boards.first() else {
                return Err(waverave_hackrf::Error::InvalidParameter("no Opera Cake found on the HackRF"));
            };
            let times: Vec<OperacakeDwell> =
                cfg.ports.iter().map(|&port| OperacakeDwell { dwell: cfg.dwell_samples, port }).collect();
            rf.operacake_config_time(&times).await?;
            rf.operacake_set_mode(addr, OperacakeMode::Time).await?;
            Ok(())
        })
        .map_err(|e| Error::Device(format!("configuring the HackRF and its Opera Cake: {e}")))?;
        let start_us = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_micros() as i64)
            .unwrap_or(0);
        let mut rx = pollster::block_on(rf.start_rx(TRANSFER_BYTES))
            .map_err(|e| Error::Device(format!("starting to receive: {e:?}")))?;
        for _ in 0..4 {
            rx.submit();
        }
        Ok(HackRfSource {
            rx,
            clock: StreamClock { start_us, sample_rate_hz: cfg.sample_rate_hz },
            next: 0,
            warnings: Vec::new(),
        })
    }
}

impl IqSource for HackRfSource {
    fn clock(&self) -> StreamClock {
        self.clock
    }

    fn read_chunk(&mut self, chunk: &mut IqChunk) -> Result<bool> {
        chunk.clock = self.clock;
        chunk.flagged.clear();
        chunk.first_sample = self.next;
        let buf = match pollster::block_on(self.rx.next_complete()) {
            Ok(b) => b,
            Err(e) => {
                // Unplugged or failed: end the stream; every row so far is kept.
                self.warnings.push(format!("HackRF stream ended: {e}"));
                return Ok(false);
            }
        };
        self.rx.submit();
        let bytes = buf.bytes();
        let IqData::Ci8(v) = &mut chunk.data else {
            chunk.data = IqData::new(Datatype::Ci8);
            return self.read_chunk(chunk);
        };
        v.clear();
        v.extend(bytes.iter().map(|&x| x as i8));
        self.next += (bytes.len() / 2) as u64;
        Ok(true)
    }

    fn take_warnings(&mut self) -> Vec<String> {
        std::mem::take(&mut self.warnings)
    }

    fn progress(&self) -> (u64, Option<u64>) {
        (self.next * 2, None)
    }
}

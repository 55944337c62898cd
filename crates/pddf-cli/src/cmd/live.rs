//! `pddf live`: bearings from a HackRF One with an Opera Cake, as it records.
//!
//! Opens the first HackRF, sets sample rate, centre frequency and gains, puts the Opera
//! Cake in time (dwell) mode over the given ports, and runs the same pipeline as
//! `pddf bearings` on the stream until Ctrl-C. Built only with `--features hackrf` (the
//! pure-Rust `waverave-hackrf` driver); without it, or without a device, it says so.
//! Without a calibration the switch phase is found blind and kept through dropped
//! transfers (`channelize::SwitchLock`). `--fake REC` runs all of it on a fake HackRF
//! fed from a recording (`iq::fake`), in any build.
//!
//! The stock tools do the same through a pipe:
//!
//! ```text
//! hackrf_operacake -m time -t A1:1515 -t A2:1515 -t A3:1515 -t A4:1515   # 1515 samples a port
//! hackrf_transfer -r - -f 149850000 -s 2000000 -l 24 -g 20 | \
//!     pddf bearings - --datatype cs8 --sample-rate 2e6 --center-freq 149.85e6 \
//!         --tag-freq 150e6 --dwell 1515
//! ```

use super::RecordingArgs;
use super::bearings::{BearingsArgs, PipelineArgs};
use super::rows::Tap;
use anyhow::{Result, bail};
use clap::Args;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Options of `pddf live`.
#[derive(Args, Debug)]
pub struct LiveArgs {
    #[command(flatten)]
    pub pipe: PipelineArgs,
    /// Opera Cake ports in switching order, e.g. A1,A2,A3,A4 (antenna 0 first).
    #[arg(long, default_value = "A1,A2,A3,A4")]
    pub ports: String,
    /// LNA (IF) gain, dB (0–40 in steps of 8).
    #[arg(long, default_value_t = 24)]
    pub lna: u16,
    /// VGA (baseband) gain, dB (0–62 in steps of 2).
    #[arg(long, default_value_t = 20)]
    pub vga: u16,
    /// Switch on the RF amplifier (+14 dB).
    #[arg(long)]
    pub amp: bool,
    /// Radio and array: --center-freq and --tag-freq are needed; --sample-rate (2e6),
    /// --dwell (1515), --antennas (the number of ports) and --radius as for recordings.
    #[command(flatten)]
    pub rec: RecordingArgs,
    /// No hardware: a fake HackRF fed from this recording (SigMF), delivering it as the
    /// driver does, in 65536-sample transfers from a random point of the switch cycle
    /// (its metadata's switch offset is hidden), for trying and testing `pddf live`.
    #[arg(long)]
    pub fake: Option<PathBuf>,
    /// With --fake: the share of transfers lost, as on a busy USB bus.
    #[arg(long, default_value_t = 0.0, value_parser = super::finite_in(0.0, 0.5))]
    pub fake_drops: f64,
    /// With --fake: the seed of the drops and the starting point.
    #[arg(long, default_value_t = 1)]
    pub fake_seed: u64,
    /// With --fake: deliver at the sample rate (with jitter), not as fast as possible.
    #[arg(long)]
    pub fake_realtime: bool,
    /// Serve the field station on this address (as `pddf serve`; loopback unless told
    /// otherwise, port 0 picks a free one), the bearings fused as they are made, in this
    /// process: the position on the page without waiting for the bearings file.
    #[arg(long, requires = "track")]
    pub serve: Option<String>,
    /// With --serve: the platform's track, a CSV, GPX, NMEA file or flight log that may
    /// grow, or a live NMEA source tcp://HOST:PORT.
    #[arg(long, requires = "serve")]
    pub track: Option<PathBuf>,
    #[command(flatten)]
    pub attitude: super::AttitudeArgs,
    /// With --serve: particles of the online localizer.
    #[arg(long, default_value_t = 20_000, value_parser = clap::builder::TypedValueParser::map(clap::value_parser!(u64).range(100..=2_000_000), |v| v as usize))]
    pub particles: usize,
    /// With --serve: the tags' names on the page, in the order of --tag-freq.
    #[arg(long)]
    pub name: Vec<String>,
    /// With --serve: seconds to go on serving once the samples have ended (default:
    /// until Ctrl-C).
    #[arg(long, value_parser = super::finite_in(0.0, 1e7))]
    pub linger: Option<f64>,
    /// With --serve: the planner's next leg on the page and at /plan.json.
    #[command(flatten)]
    pub plan: super::serve::PlanOptions,
}

/// Runs `bearings` (the bearing pipeline, given where its rows also go), with the field
/// station beside it on a thread of its own where `--serve` asks for one: the rows reach
/// the online localizer in memory ([`super::serve::Source::Fed`]), and the bearings CSV is
/// still written. The station ends when the rows do (and `--linger` has passed).
fn with_station(
    a: &LiveArgs,
    tags: &[f64],
    source: &str,
    bearings: impl FnOnce(Option<Tap>) -> Result<()>,
) -> Result<()> {
    let (Some(listen), Some(track)) = (&a.serve, &a.track) else { return bearings(None) };
    let serve = super::serve::ServeArgs {
        replay: None,
        bearings: None,
        track: track.clone(),
        speed: 1.0,
        listen: listen.clone(),
        tiles: None,
        cot: None,
        name: a.name.clone(),
        station: "pddf".into(),
        tag_freq: if tags.len() > 1 { tags.to_vec() } else { Vec::new() },
        bearing_frame: super::locate::FrameArg::Relative,
        attitude: a.attitude.clone(),
        particles: a.particles,
        seed: 1,
        follow_timeout: None,
        linger: a.linger,
        plan: a.plan.clone(),
    };
    let (tx, rx) = std::sync::mpsc::channel();
    let label = format!("pddf live: bearings from {source} as they are made");
    let failed = Arc::new(AtomicBool::new(false));
    let fed = super::serve::Source::Fed { rx, label, failed: failed.clone() };
    let station = std::thread::spawn(move || super::serve::run_from(&serve, fed));
    // The sender goes with the pipeline and is dropped when it ends, which ends the
    // station's input. A pipeline that failed ends the station too (no serving on); a
    // station that failed (its address taken, its NMEA source gone) ends the pipeline,
    // and its error is the one told.
    let made = bearings(Some(tx));
    if made.is_err() {
        failed.store(true, Ordering::Relaxed);
    }
    let served = station.join().map_err(|_| anyhow::anyhow!("the field station's thread panicked"))?;
    served.and(made)
}

/// Opera Cake port names A1–A4, B1–B4 as the driver's numbers 0–7.
pub fn parse_ports(s: &str) -> Result<Vec<u8>> {
    let mut v = Vec::new();
    for p in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let b = p.as_bytes();
        let n = match (b.first().map(u8::to_ascii_uppercase), b.get(1)) {
            (Some(b'A'), Some(d @ b'1'..=b'4')) if b.len() == 2 => d - b'1',
            (Some(b'B'), Some(d @ b'1'..=b'4')) if b.len() == 2 => 4 + d - b'1',
            _ => bail!("--ports: {p:?} is not an Opera Cake port (A1–A4, B1–B4)"),
        };
        v.push(n);
    }
    if !(3..=8).contains(&v.len()) {
        bail!("--ports: {} ports given; a pseudo-Doppler array needs 3 to 8", v.len());
    }
    Ok(v)
}

/// The `pddf bearings` options this live run amounts to.
fn bearings_args(a: &LiveArgs, antennas: usize) -> BearingsArgs {
    let mut rec = a.rec.clone();
    rec.datatype = Some("ci8".into());
    rec.sample_rate = rec.sample_rate.or(Some(2e6));
    rec.dwell = rec.dwell.or(Some(1515));
    rec.antennas = rec.antennas.or(Some(antennas));
    BearingsArgs {
        recording: PathBuf::from("(HackRF)"),
        pipe: a.pipe.clone(),
        chunk: 65536,
        rec,
        audio_channel: super::bearings::AudioChannelArg::Left,
    }
}

/// Runs `pddf live`.
pub fn run(a: LiveArgs) -> Result<()> {
    if let Some(rec) = &a.fake {
        return run_fake(&a, rec);
    }
    let ports = parse_ports(&a.ports)?;
    let b = bearings_args(&a, ports.len());
    if b.rec.center_freq.is_none() || b.rec.tag_freq.is_empty() {
        bail!("pddf live needs --center-freq and --tag-freq (Hz, or with a unit: 150.1M)");
    }
    // The calibration is the one input: never an output.
    let mut inputs: Vec<(&std::path::Path, &str)> =
        b.pipe.calibration.iter().map(|c| (c.as_path(), "calibration")).collect();
    inputs.extend(a.track.iter().map(|t| (t.as_path(), "track")));
    super::rows::check_pipeline_outputs(&b.pipe, &inputs)?;
    device::run(&a, &b, &ports)
}

/// `pddf live --fake REC`: the live pipeline (blind switch lock, drops made up, the
/// bearings CSV) on a fake HackRF fed from a recording.
fn run_fake(a: &LiveArgs, path: &std::path::Path) -> Result<()> {
    use pddf::bearing::Calibration;
    use pddf::iq::fake::{FakeHackRf, FakeHackRfConfig};
    let cal = match &a.pipe.calibration {
        Some(p) => Calibration::load(p)?,
        None => Calibration::default(),
    };
    let mut b = bearings_args(a, 4);
    b.recording = path.to_path_buf();
    // The recording's metadata describes it; only what is given on the command line
    // overrides it, and its switch offset is hidden, as a live radio's is.
    b.rec = a.rec.clone();
    let rec = super::bearings::open_recording(path, &b.rec, &cal)?;
    let mut inputs: Vec<(&std::path::Path, &str)> = vec![(path, "recording"), (&rec.data_path, "recording")];
    if let Some(c) = &a.pipe.calibration {
        inputs.push((c, "calibration"));
    }
    inputs.extend(a.track.iter().map(|t| (t.as_path(), "track")));
    super::rows::check_pipeline_outputs(&b.pipe, &inputs)?;
    let transfer = 1usize << 16;
    let file = pddf::iq::FileSource::open(&rec)?.with_chunk_samples(transfer);
    let cfg = FakeHackRfConfig {
        transfer_samples: transfer,
        drop_rate: a.fake_drops,
        seed: a.fake_seed,
        max_skip: rec.array.rotation_samples(),
        realtime: a.fake_realtime,
    };
    let fake = FakeHackRf::new(Box::new(file), cfg);
    let mut rec = rec.clone();
    rec.start_us = fake.clock().start_us;
    eprintln!(
        "pddf live: a fake HackRF from {} ({} transfers of {transfer} samples{})",
        path.display(),
        if a.fake_realtime { "paced" } else { "accelerated" },
        if a.fake_drops > 0.0 { format!(", {:.1} % lost", 100.0 * a.fake_drops) } else { String::new() }
    );
    let blind = b.rec.switch_offset.is_none() && cal.switch_offset_samples.is_none();
    use pddf::iq::IqSource as _;
    let tags = if b.rec.tag_freq.len() > 1 { b.rec.tag_freq.clone() } else { vec![rec.tag_freq_hz] };
    let source = format!("a fake HackRF ({})", path.display());
    with_station(a, &tags, &source, |tap| {
        super::bearings::run_locked(&b, &cal, &rec, Box::new(fake), blind, Some(transfer as u64), tap)
    })
}

#[cfg(not(feature = "hackrf"))]
mod device {
    use super::*;

    pub fn run(_: &LiveArgs, _: &BearingsArgs, _: &[u8]) -> Result<()> {
        bail!(
            "this pddf was built without HackRF support; rebuild with `cargo build --release --features hackrf`, \
             or pipe `hackrf_transfer -r -` into `pddf bearings -` (see `pddf live --help`)"
        )
    }
}

#[cfg(feature = "hackrf")]
mod device {
    use super::*;
    use crate::cmd::bearings::run_locked;
    use pddf::bearing::Calibration;
    use pddf::iq::hackrf::{HackRfConfig, HackRfSource, TRANSFER_BYTES};
    use pddf::iq::{IqSource, Recording};

    pub fn run(a: &LiveArgs, b: &BearingsArgs, ports: &[u8]) -> Result<()> {
        let cal = match &b.pipe.calibration {
            Some(p) => Calibration::load(p)?,
            None => Calibration::default(),
        };
        let cfg = HackRfConfig {
            sample_rate_hz: b.rec.sample_rate.unwrap_or(2e6),
            center_freq_hz: b.rec.center_freq.unwrap_or_default(),
            amp: a.amp,
            lna_db: a.lna,
            vga_db: a.vga,
            dwell_samples: b.rec.dwell.unwrap_or(1515) as u32,
            ports: ports.to_vec(),
        };
        let src = HackRfSource::open(&cfg)?;
        let mut over = b.rec.params()?;
        over.start_us = Some(src.clock().start_us);
        let rec: Recording = over.resolve(PathBuf::from("(HackRF)"), "pddf live")?;
        eprintln!(
            "pddf live: receiving at {:.0} Hz, {:.0} S/s, ports {}; Ctrl-C ends",
            cfg.center_freq_hz, cfg.sample_rate_hz, a.ports
        );
        // Without a calibration or --switch-offset the switch phase is found from the
        // signal and kept through dropped transfers (whole ones: ci8, two bytes a sample).
        let blind = b.rec.switch_offset.is_none() && cal.switch_offset_samples.is_none();
        let tags = if b.rec.tag_freq.len() > 1 { b.rec.tag_freq.clone() } else { vec![rec.tag_freq_hz] };
        with_station(a, &tags, "the HackRF", |tap| {
            run_locked(b, &cal, &rec, Box::new(src), blind, Some(TRANSFER_BYTES as u64 / 2), tap)
        })
    }
}

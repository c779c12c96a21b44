//! Flags shared by `fringe capture` and `fringe scan`, resolved into a library
//! [`CaptureRequest`] before any device opens.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use fringe_capture::FrameFormat;
use fringe_capture::session::{CaptureRequest, PatternRequest, SimRequest};
use fringe_recon::pipeline::Progress;
use fringe_rig::devices::{CameraBackend, DevicesConfig, ProjectorBackend};
use fringe_sim::rig::{Fault, Pace};

use crate::cmd::patterns::PatternArgs;

/// The pattern flags: those of `fringe patterns`, and the projector gamma to pre-compensate.
#[derive(Debug, Clone, clap::Args)]
pub struct PatternFlags {
    /// Frequencies, steps, orientation, shift, offset, bit depth, Gray code.
    #[command(flatten)]
    pub set: PatternArgs,
    /// Pre-compensate a projector gamma G.
    #[arg(long, allow_hyphen_values = true)]
    pub gamma: Option<f64>,
}

/// `--sim-pace`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PaceArg {
    /// As fast as the host goes (simulated clock).
    Fast,
    /// At the planned wall-clock pace (try an interruption by hand).
    Real,
}

/// Rig, scene and capture-control flags.
#[derive(Debug, Clone, clap::Args)]
pub struct RigFlags {
    /// `sim` (the built-in virtual rig: DLPC350 emulator + simulated camera) or a rig.toml
    /// with a [devices] section.
    #[arg(long, default_value = "sim")]
    pub rig: String,
    /// Virtual rig: the scene (plane, sphere, steps, demo).
    #[arg(long, default_value = "demo")]
    pub scene: String,
    /// Virtual rig: noise seed (the same seed gives the same frames in scan and capture).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Virtual rig: Gaussian camera noise σ, grey levels.
    #[arg(long, default_value_t = 2.0)]
    pub noise: f64,
    /// Virtual rig: camera size WIDTHxHEIGHT.
    #[arg(long, default_value = "1280x1024")]
    pub camera: String,
    /// Attempts after a failed one (a sync fault retries the capture).
    #[arg(long, default_value_t = 2)]
    pub retries: u32,
    /// Inject a fault into the virtual rig, KIND@PATTERN (repeatable): drop-trigger,
    /// duplicate-frame, late-frame, straddle, camera-timeout, projector-nack.
    #[arg(long = "sim-fault")]
    pub sim_fault: Vec<Fault>,
    /// Virtual rig pacing: fast (simulated clock) or real (planned wall-clock pace).
    #[arg(long, value_enum, default_value = "fast")]
    pub sim_pace: PaceArg,
    /// Frame files: png, or bmp (8-bit, cheapest to write).
    #[arg(long, default_value = "png")]
    pub frame_format: String,
}

fn camera_size(s: &str) -> anyhow::Result<[u32; 2]> {
    let bad = || anyhow::anyhow!("--camera must be WIDTHxHEIGHT, e.g. 1280x1024 (got '{s}')");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (u32, u32) =
        (w.trim().parse().map_err(|_| bad())?, h.trim().parse().map_err(|_| bad())?);
    if !(8..=16384).contains(&w) || !(8..=16384).contains(&h) {
        anyhow::bail!("--camera {w}x{h} is out of range: 8..=16384 per side");
    }
    Ok([w, h])
}

impl RigFlags {
    /// The rig part of a request.
    fn sim_request(&self) -> anyhow::Result<SimRequest> {
        let mut req = SimRequest {
            scene: self.scene.clone(),
            seed: self.seed,
            noise: self.noise,
            camera: camera_size(&self.camera)?,
            rig_file: None,
        };
        if self.rig != "sim" {
            let path = PathBuf::from(&self.rig);
            let devices = DevicesConfig::load(&path)?;
            match (devices.projector, &devices.camera.backend) {
                (ProjectorBackend::Emulator, CameraBackend::Sim) => {
                    req.rig_file = Some(path);
                }
                (p, c) => anyhow::bail!(
                    "{}: [devices] projector = \"{}\" with camera backend \"{}\": this build \
                     drives the virtual rig only (projector = \"emulator\", camera.backend = \
                     \"sim\"); see docs/hardware.md for the hardware backends",
                    path.display(),
                    p.name(),
                    c.name()
                ),
            }
        }
        if !self.sim_fault.is_empty() && req.rig_file.is_none() && self.rig != "sim" {
            anyhow::bail!("--sim-fault needs the virtual rig");
        }
        Ok(req)
    }

    /// Pacing.
    pub fn pace(&self) -> Pace {
        match self.sim_pace {
            PaceArg::Fast => Pace::Fast,
            PaceArg::Real => Pace::Real,
        }
    }

    /// Frame format.
    fn format(&self) -> anyhow::Result<FrameFormat> {
        match self.frame_format.as_str() {
            "png" => Ok(FrameFormat::Png),
            "bmp" => Ok(FrameFormat::Bmp),
            other => anyhow::bail!("--frame-format must be png or bmp (got '{other}')"),
        }
    }
}

/// The capture request these flags describe.
pub fn request(p: &PatternFlags, r: &RigFlags) -> anyhow::Result<CaptureRequest> {
    let req = CaptureRequest {
        patterns: PatternRequest {
            width: 912,
            height: 1140,
            orientation: p.set.orientation,
            steps: p.set.steps,
            frequencies: p.set.frequencies.clone(),
            shift: p.set.shift,
            offset: p.set.offset,
            gamma: p.gamma,
            bit_depth: p.set.bit_depth,
            gray: p.set.gray,
            gray_frequency: p.set.gray_frequency,
        },
        rig: r.sim_request()?,
        format: r.format()?,
    };
    Ok(req)
}

/// A terminal progress bar, one per stage.
pub struct Bar(pub indicatif::ProgressBar);

impl Bar {
    /// A new bar.
    pub fn new() -> Self {
        let bar = indicatif::ProgressBar::new(1);
        bar.set_style(
            indicatif::ProgressStyle::with_template("  {msg:24} [{bar:30}] {pos}/{len}")
                .expect("valid template"),
        );
        Self(bar)
    }
}

impl Progress for Bar {
    fn stage(&mut self, name: &str, total: u64) {
        self.0.set_length(total.max(1));
        self.0.set_position(0);
        self.0.set_message(name.to_owned());
    }
    fn set(&mut self, done: u64) {
        self.0.set_position(done);
    }
    fn finish(&mut self) {
        self.0.finish_and_clear();
    }
}

/// Prints what a finished capture did.
pub fn print_capture(done: &fringe_capture::session::Finished) {
    let s = &done.plan.sync;
    let t = done.plan.scan_time(0);
    println!(
        "  captured {} frames in {} attempt(s) ({} written, {} kept) into {}",
        done.plan.frames(),
        done.report.attempts,
        done.report.written,
        done.report.kept,
        done.dir.display()
    );
    println!(
        "  sync: pattern exposure {} µs, period {} µs ({:.1} fps), camera exposure {} µs from {:+.3} µs; one pass {:.1} ms",
        s.exposure_us,
        s.period_us,
        1e6 / f64::from(s.period_us),
        s.camera_exposure_us,
        s.camera_start_ns as f64 / 1000.0,
        t.total_us() as f64 / 1000.0
    );
}

/// Set by SIGINT/SIGTERM: the capture stops after the current frame, leaving OUT.partial/.
pub static INTERRUPTED: AtomicBool = AtomicBool::new(false);

#[cfg(unix)]
extern "C" fn on_signal(_: libc::c_int) {
    INTERRUPTED.store(true, std::sync::atomic::Ordering::Relaxed);
}

/// Routes Ctrl-C and SIGTERM to [`INTERRUPTED`].
pub fn catch_interrupts() {
    #[cfg(unix)]
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
}

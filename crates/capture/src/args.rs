//! Flags shared by `fringe capture` and `fringe scan` (clap flag groups, feature `clap`),
//! resolved into a [`CaptureRequest`] before any device opens. Errors name the flags because
//! these groups define them.

use std::path::PathBuf;

use fringe_rig::devices::{CameraBackend, DevicesConfig, DevicesError, ProjectorBackend};
use fringe_sim::args::CameraSize;
use fringe_sim::pattern_args::PatternArgs;
use fringe_sim::rig::{Fault, Pace};

use crate::FrameFormat;
use crate::session::{CaptureRequest, PatternRequest, SimRequest};

/// What is wrong with the capture flags.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ArgsError {
    /// The rig file could not be read.
    #[error(transparent)]
    Devices(#[from] DevicesError),
    /// The rig file names hardware this build does not drive.
    #[error(
        "{}: [devices] projector = \"{projector}\" with camera backend \"{camera}\": this \
         build drives the virtual rig only (projector = \"emulator\", camera.backend = \"sim\"); \
         see docs/hardware.md for the hardware backends",
        path.display()
    )]
    Hardware {
        /// The rig file.
        path: PathBuf,
        /// Its projector backend.
        projector: String,
        /// Its camera backend.
        camera: String,
    },
    /// Faults are injected into the virtual rig only.
    #[error("--sim-fault needs the virtual rig")]
    FaultNeedsSim,
    /// `--frame-format` is neither png nor bmp.
    #[error("--frame-format must be png or bmp (got '{0}')")]
    FrameFormat(String),
}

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
    pub camera: CameraSize,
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

impl RigFlags {
    /// The rig part of a request.
    fn sim_request(&self) -> Result<SimRequest, ArgsError> {
        let mut req = SimRequest {
            scene: self.scene.clone(),
            seed: self.seed,
            noise: self.noise,
            camera: [self.camera.width, self.camera.height],
            rig_file: None,
        };
        if self.rig != "sim" {
            let path = PathBuf::from(&self.rig);
            let devices = DevicesConfig::load(&path)?;
            match (devices.projector, &devices.camera.backend) {
                (ProjectorBackend::Emulator, CameraBackend::Sim) => {
                    req.rig_file = Some(path);
                }
                (p, c) => {
                    return Err(ArgsError::Hardware {
                        path,
                        projector: p.name().to_owned(),
                        camera: c.name().to_owned(),
                    });
                }
            }
        }
        if !self.sim_fault.is_empty() && req.rig_file.is_none() && self.rig != "sim" {
            return Err(ArgsError::FaultNeedsSim);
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
    fn format(&self) -> Result<FrameFormat, ArgsError> {
        match self.frame_format.as_str() {
            "png" => Ok(FrameFormat::Png),
            "bmp" => Ok(FrameFormat::Bmp),
            other => Err(ArgsError::FrameFormat(other.to_owned())),
        }
    }
}

/// The capture request these flags describe.
pub fn request(p: &PatternFlags, r: &RigFlags) -> Result<CaptureRequest, ArgsError> {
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

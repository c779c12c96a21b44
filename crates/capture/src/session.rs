//! What a capture captures, recorded as `request.json` so that `--resume` needs no flags, and
//! the virtual rig it runs on.
//!
//! A request resolves to a [`Prepared`] capture: the pattern set (and Gray code), the frame
//! file names in display order, and the simulator of the virtual rig. [`start`] and
//! [`resume`] then run the same code: plan, attempts, ground truth, manifest last.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use fringe_firmware::sequence::BitDepth;
use fringe_protocol::Device;
use fringe_recon::capture::{CaptureSpec, ImagesSpec};
use fringe_recon::graycode::GraySpec;
use fringe_recon::patterns::PatternSet;
use fringe_recon::pipeline::Progress;
use fringe_recon::{Orientation, Rig};
use fringe_rig::camera::{Camera, CameraSettings};
use fringe_sim::rig::{Fault, Pace, SimRig};
use fringe_sim::{Scene, SceneKind, SimOptions, Simulator};
use serde::{Deserialize, Serialize};

use crate::CaptureError;
use crate::plan::CapturePlan;
use crate::run::{CaptureOptions, CaptureReport, capture};
use crate::store::{FrameFormat, PartialCapture};

/// Transfer and driver latency a frame of the virtual rig may take beyond readout, µs.
const SIM_DELIVERY_ALLOWANCE_US: u32 = 3_000;

/// The displayed patterns (the flags of `fringe patterns`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PatternRequest {
    /// Pattern width, pixels.
    pub width: u32,
    /// Pattern height, pixels.
    pub height: u32,
    /// Phase axis.
    pub orientation: Orientation,
    /// Phase steps per frequency.
    pub steps: u32,
    /// Frequencies, in capture order.
    pub frequencies: Vec<u32>,
    /// Sign of the phase shift.
    pub shift: i8,
    /// Phase origin, rad.
    pub offset: f64,
    /// Gamma pre-compensation.
    pub gamma: Option<f64>,
    /// Bits per displayed level.
    pub bit_depth: u8,
    /// Add a Gray code.
    pub gray: bool,
    /// Frequency the Gray code numbers (default: the highest).
    pub gray_frequency: Option<u32>,
}

impl PatternRequest {
    /// The pattern set.
    pub fn set(&self) -> PatternSet {
        PatternSet {
            width: self.width,
            height: self.height,
            orientation: self.orientation,
            steps: self.steps,
            frequencies: self.frequencies.clone(),
            shift: self.shift,
            offset: self.offset,
            gamma: self.gamma,
            bit_depth: self.bit_depth,
        }
    }
}

/// The virtual rig: the emulator and the simulated camera looking at a built-in scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimRequest {
    /// Scene name (`plane`, `sphere`, `steps`, `demo`).
    pub scene: String,
    /// Noise seed.
    pub seed: u64,
    /// Gaussian read noise σ, grey levels.
    pub noise: f64,
    /// Camera size (the default rig), ignored with `rig_file`.
    pub camera: [u32; 2],
    /// Geometry from this `rig.toml` instead of the default rig.
    pub rig_file: Option<PathBuf>,
}

/// Everything needed to (re)start a capture.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaptureRequest {
    /// The patterns.
    pub patterns: PatternRequest,
    /// The rig.
    pub rig: SimRequest,
    /// Frame file format.
    pub format: FrameFormat,
}

/// A request resolved.
#[derive(Debug)]
pub struct Prepared {
    /// The pattern set.
    pub set: PatternSet,
    /// The Gray code (frame names already in the chosen format).
    pub gray: Option<GraySpec>,
    /// Frame files in display order: phase frames, then Gray-code frames.
    pub files: Vec<String>,
    /// The virtual rig's simulator.
    pub sim: Arc<Simulator>,
}

fn with_extension(name: &str, ext: &str) -> String {
    match name.rsplit_once('.') {
        Some((stem, _)) => format!("{stem}.{ext}"),
        None => format!("{name}.{ext}"),
    }
}

impl CaptureRequest {
    /// Checks and resolves the request (nothing touches a device or a file).
    pub fn prepare(&self) -> Result<Prepared, CaptureError> {
        let set = self.patterns.set();
        set.check()?;
        BitDepth::new(set.bit_depth).ok_or(CaptureError::BitDepth {
            depth: set.bit_depth,
            min: BitDepth::ONE.bits(),
            max: BitDepth::EIGHT.bits(),
        })?;
        let ext = self.format.extension();
        let gray = match self.patterns.gray {
            true => {
                let mut g = set.gray_spec(self.patterns.gray_frequency)?;
                g.files = g.files.iter().map(|f| with_extension(f, ext)).collect();
                Some(g)
            }
            false => None,
        };
        let mut files: Vec<String> = set
            .frequencies
            .iter()
            .flat_map(|&f| (0..set.steps).map(move |k| CaptureSpec::default_file_name(f, k)))
            .map(|f| with_extension(&f, ext))
            .collect();
        files.extend(gray.iter().flat_map(|g| g.files.iter().cloned()));
        let sim = Arc::new(self.simulator(&set, gray.as_ref())?);
        Ok(Prepared { set, gray, files, sim })
    }

    fn simulator(
        &self,
        set: &PatternSet,
        gray: Option<&GraySpec>,
    ) -> Result<Simulator, CaptureError> {
        let r = &self.rig;
        let kind: SceneKind = r
            .scene
            .parse()
            .map_err(|_: String| CaptureError::UnknownScene { name: r.scene.clone() })?;
        let rig = match &r.rig_file {
            Some(path) => calibration(path)?,
            None => fringe_sim::setup::default_rig(r.camera[0], r.camera[1]),
        };
        let options = SimOptions { noise_sigma: r.noise, seed: r.seed, ..SimOptions::default() };
        options.check()?;
        let scene = Scene::builtin(kind, fringe_sim::setup::REFERENCE_DISTANCE_MM);
        let sim = Simulator::new(scene, rig, set.clone(), options)?;
        Ok(match gray {
            Some(g) => sim.with_gray(g.clone())?,
            None => sim,
        })
    }
}

/// The calibration of a `rig.toml` (its `[devices]` section is left to [`crate`]'s reader).
fn calibration(path: &Path) -> Result<Rig, CaptureError> {
    Ok(Rig::load(path)?)
}

/// Hooks of a capture run.
pub struct Hooks<'a> {
    /// Faults the virtual rig injects (each once).
    pub faults: &'a [Fault],
    /// Wall-clock pacing of the virtual rig.
    pub pace: Pace,
    /// Retries, interruption.
    pub options: CaptureOptions<'a>,
    /// One progress display per stage.
    pub progress: &'a mut dyn Progress,
    /// Messages (failed attempts).
    pub note: &'a mut dyn FnMut(&str),
}

/// A finished capture.
#[derive(Debug)]
pub struct Finished {
    /// The capture folder.
    pub dir: PathBuf,
    /// What the attempts did.
    pub report: CaptureReport,
    /// The plan it ran.
    pub plan: CapturePlan,
}

impl std::fmt::Display for Finished {
    /// What the capture did: frames, attempts and the sync it ran with.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (p, r) = (&self.plan, &self.report);
        writeln!(
            f,
            "  captured {} frames in {} attempt(s) ({} written, {} kept) into {}",
            p.frames(),
            r.attempts,
            r.written,
            r.kept,
            self.dir.display()
        )?;
        let s = &p.sync;
        writeln!(
            f,
            "  sync: pattern exposure {} µs, period {} µs ({:.1} fps), camera exposure {} µs from {:+.3} µs; one pass {:.1} ms",
            s.exposure_us,
            s.period_us,
            1e6 / f64::from(s.period_us),
            s.camera_exposure_us,
            s.camera_start_ns as f64 / 1000.0,
            p.scan_time(0).total_us() as f64 / 1000.0
        )
    }
}

/// Starts a capture of `request` into `target` (through `target.partial/`).
pub fn start(
    request: &CaptureRequest,
    target: &Path,
    hooks: Hooks<'_>,
) -> Result<Finished, CaptureError> {
    let prepared = request.prepare()?;
    let json = serde_json::to_string_pretty(request).expect("requests serialise");
    let store = PartialCapture::create(target, prepared.files.clone(), &json)?;
    run(request, prepared, store, hooks)
}

/// Completes the interrupted capture `partial` (`DIR.partial/`), re-capturing only frames
/// that are missing or were not verified.
pub fn resume(partial: &Path, hooks: Hooks<'_>) -> Result<Finished, CaptureError> {
    let (mut store, json) = PartialCapture::resume(partial)?;
    let request: CaptureRequest = serde_json::from_str(&json).map_err(|source| {
        CaptureError::UnreadableRequest { partial: partial.to_owned(), source }
    })?;
    let prepared = request.prepare()?;
    store.set_files(prepared.files.clone());
    run(&request, prepared, store, hooks)
}

fn run(
    request: &CaptureRequest,
    prepared: Prepared,
    mut store: PartialCapture,
    hooks: Hooks<'_>,
) -> Result<Finished, CaptureError> {
    let depth = BitDepth::new(prepared.set.bit_depth).expect("checked in prepare");
    let SimRig { projector, mut camera } =
        SimRig::new(prepared.sim.clone(), hooks.faults, hooks.pace);
    let mut projector = Device::new(projector);
    let plan = CapturePlan::new(
        prepared.files.clone(),
        depth,
        camera.info(),
        &CameraSettings::default(),
        SIM_DELIVERY_ALLOWANCE_US,
    )?;
    let report = capture(
        &mut projector,
        &mut camera,
        &plan,
        &mut store,
        &hooks.options,
        hooks.progress,
        hooks.note,
    )?;
    let sim = &prepared.sim;
    let truth = sim.truth();
    sim.write_truth(store.dir(), &truth, &sim.truth_info(&truth))?;
    let manifest = manifest(request, &prepared, &plan, camera.info(), store.attempts());
    let dir = store.finish(&manifest)?;
    Ok(Finished { dir, report, plan })
}

/// `capture.toml`: `[pattern]`, `[images]`, `[camera]`, `[sync]`, `[source]` (+ `[gray]`).
fn manifest(
    request: &CaptureRequest,
    p: &Prepared,
    plan: &CapturePlan,
    info: &fringe_rig::camera::CameraInfo,
    attempts: u32,
) -> String {
    let n = p.set.frame_count();
    let spec = CaptureSpec {
        pattern: p.set.pattern_spec(),
        images: ImagesSpec { files: p.files[..n].to_vec() },
        gray: p.gray.clone(),
    };
    let c = &plan.camera;
    let s = &plan.sync;
    format!(
        "{}\n[camera]\nvendor = {:?}\nmodel = {:?}\nserial = {:?}\npixel_format = \"{}\"\nbit_depth = {}\n\
         exposure_us = {:?}\ngain_db = {:?}\n\n[sync]\npattern_exposure_us = {}\nperiod_us = {}\n\
         trig_out1_rising = {}\ncamera_start_ns = {}\nattempts = {attempts}\nformat = \"{}\"\n\n{}",
        spec.to_toml(),
        info.vendor,
        info.model,
        info.serial,
        c.pixel_format.name(),
        c.pixel_format.bits(),
        c.exposure_us,
        c.gain_db,
        s.exposure_us,
        s.period_us,
        s.trig_out_rising,
        s.camera_start_ns,
        request.format.extension(),
        p.sim.source_toml()
    )
}

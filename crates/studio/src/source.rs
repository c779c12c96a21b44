//! Where live frames come from: the [`FrameSource`] trait, the simulated camera and a recorded
//! capture folder.
//!
//! The studio only needs "give me the camera frame while pattern *k* is shown" and the camera's
//! exposure and gain, so that is all the trait asks. A real camera of the rig plugs in as one
//! more implementation of the same trait.

use std::path::{Path, PathBuf};

use fringe_recon::Grid;
use fringe_recon::frames::{FrameData, load_frames};
use fringe_recon::patterns::PatternSet;
use fringe_recon::{CaptureSpec, Orientation};
use fringe_sim::{SceneKind, SimOptions, Simulator};
use serde::{Deserialize, Serialize};

use crate::error::StudioError;

/// One camera frame, 8-bit grey, row-major.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// The pixels.
    pub pixels: Vec<u8>,
    /// Index of the pattern shown while it was taken.
    pub pattern: usize,
}

/// Exposure and gain of the camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraSettings {
    /// Exposure time, ms (0.1–100).
    pub exposure_ms: f64,
    /// Analogue gain, dB (0–24).
    pub gain_db: f64,
}

impl Default for CameraSettings {
    fn default() -> Self {
        Self { exposure_ms: 10.0, gain_db: 0.0 }
    }
}

impl CameraSettings {
    /// Checks the ranges.
    pub fn check(&self) -> Result<(), StudioError> {
        if !(self.exposure_ms.is_finite() && (0.1..=100.0).contains(&self.exposure_ms)) {
            return Err(StudioError::param(
                "exposure_ms",
                format!("must be 0.1..=100 ms (got {})", self.exposure_ms),
            ));
        }
        if !(self.gain_db.is_finite() && (0.0..=24.0).contains(&self.gain_db)) {
            return Err(StudioError::param(
                "gain_db",
                format!("must be 0..=24 dB (got {})", self.gain_db),
            ));
        }
        Ok(())
    }

    /// Linear factor relative to 10 ms at 0 dB.
    pub fn factor(&self) -> f64 {
        self.exposure_ms / 10.0 * 10f64.powf(self.gain_db / 20.0)
    }
}

/// What a source is, for the page.
#[derive(Debug, Clone, Serialize)]
pub struct SourceInfo {
    /// `simulated camera` or `capture folder`.
    pub kind: String,
    /// Frame width.
    pub width: usize,
    /// Frame height.
    pub height: usize,
    /// Number of patterns in the sequence.
    pub patterns: usize,
    /// Frequencies of the sequence.
    pub frequencies: Vec<u32>,
    /// Steps per frequency.
    pub steps: u32,
    /// Frame rate the source delivers at most, Hz.
    pub max_fps: f64,
    /// Whether exposure and gain can be changed.
    pub adjustable: bool,
}

/// A camera that delivers a frame for each pattern of the projected sequence.
pub trait FrameSource: Send {
    /// Size, sequence and abilities.
    fn info(&self) -> SourceInfo;
    /// The frame taken while pattern `pattern` (0-based, frequency-major) is shown.
    fn grab(&mut self, pattern: usize) -> Result<Frame, StudioError>;
    /// Sets exposure and gain (checked first).
    fn set_camera(&mut self, settings: CameraSettings) -> Result<(), StudioError>;
    /// The current exposure and gain.
    fn camera(&self) -> CameraSettings;
    /// The projector image of pattern `pattern`, when known.
    fn pattern_image(&self, pattern: usize) -> Option<Grid<u8>>;
}

/// The parameters of the simulated rig a student can change.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimParams {
    /// Built-in scene: plane, sphere, steps or demo.
    pub scene: String,
    /// Camera width, pixels.
    pub width: u32,
    /// Camera height, pixels.
    pub height: u32,
    /// Gaussian read noise, grey levels (0–100).
    pub noise: f64,
    /// Projector gamma (0.2–5).
    pub gamma: f64,
    /// Fringe frequencies (periods across the projector).
    pub frequencies: Vec<u32>,
    /// Phase steps per frequency (1 for FTP).
    pub steps: u32,
    /// Noise seed.
    pub seed: u64,
}

impl Default for SimParams {
    fn default() -> Self {
        Self {
            scene: "demo".into(),
            width: 1280,
            height: 1024,
            noise: 2.0,
            gamma: 1.0,
            frequencies: vec![73, 64, 56],
            steps: 4,
            seed: 1,
        }
    }
}

impl SimParams {
    /// Checks every value against its limit.
    pub fn check(&self) -> Result<SceneKind, StudioError> {
        let scene: SceneKind =
            self.scene.parse().map_err(|m: String| StudioError::param("scene", m))?;
        if !(64..=4096).contains(&self.width) || !(64..=4096).contains(&self.height) {
            return Err(StudioError::param(
                "camera",
                format!("{}x{} is out of range: 64..=4096 per side", self.width, self.height),
            ));
        }
        if !(self.gamma.is_finite() && (0.2..=5.0).contains(&self.gamma)) {
            return Err(StudioError::param(
                "gamma",
                format!("must be 0.2..=5 (got {})", self.gamma),
            ));
        }
        if !(1..=16).contains(&self.steps) || self.steps == 2 {
            return Err(StudioError::param(
                "steps",
                format!("must be 1 (FTP) or 3..=16 (got {})", self.steps),
            ));
        }
        if self.frequencies.is_empty() || self.frequencies.len() > 6 {
            return Err(StudioError::param(
                "frequencies",
                format!("need 1..=6 frequencies (got {})", self.frequencies.len()),
            ));
        }
        if let Some(f) = self.frequencies.iter().find(|f| !(1..=200).contains(*f)) {
            return Err(StudioError::param("frequencies", format!("{f} is out of range 1..=200")));
        }
        Ok(scene)
    }

    /// The pattern set these parameters project on the DLP4500.
    pub fn pattern_set(&self) -> PatternSet {
        PatternSet {
            steps: self.steps,
            frequencies: self.frequencies.clone(),
            orientation: Orientation::Vertical,
            ..PatternSet::default()
        }
    }

    /// Traces the scene: the simulator for these parameters and camera settings.
    pub fn simulator(&self, camera: CameraSettings) -> Result<Simulator, StudioError> {
        let kind = self.check()?;
        camera.check()?;
        let options = SimOptions {
            noise_sigma: self.noise,
            gamma: self.gamma,
            seed: self.seed,
            gain: SimOptions::default().gain * camera.factor(),
            ..SimOptions::default()
        };
        Ok(fringe_sim::builtin(kind, self.width, self.height, self.pattern_set(), options)?)
    }
}

/// The simulated camera on the virtual rig, frames rendered by the simulator.
#[derive(Debug)]
pub struct SimSource {
    params: SimParams,
    camera: CameraSettings,
    sim: Simulator,
    /// Rendered frames by pattern. The simulator's noise is seeded per frame, so a frame is
    /// the same every time it is rendered: kept until the rig or the camera changes.
    cache: Vec<Option<Vec<u8>>>,
}

impl SimSource {
    /// Traces the scene for `params`.
    pub fn new(params: SimParams, camera: CameraSettings) -> Result<Self, StudioError> {
        let sim = params.simulator(camera)?;
        let cache = vec![None; sim.frame_count()];
        Ok(Self { params, camera, sim, cache })
    }

    /// The simulator (for writing a scan's capture folder).
    pub fn simulator(&self) -> &Simulator {
        &self.sim
    }

    /// The rig parameters.
    pub fn params(&self) -> &SimParams {
        &self.params
    }
}

impl FrameSource for SimSource {
    fn info(&self) -> SourceInfo {
        SourceInfo {
            kind: "simulated camera".into(),
            width: self.params.width as usize,
            height: self.params.height as usize,
            patterns: self.sim.frame_count(),
            frequencies: self.params.frequencies.clone(),
            steps: self.params.steps,
            max_fps: 30.0,
            adjustable: true,
        }
    }

    fn grab(&mut self, pattern: usize) -> Result<Frame, StudioError> {
        let n = self.sim.frame_count();
        if pattern >= n {
            return Err(StudioError::param("pattern", format!("{pattern} is out of range 0..{n}")));
        }
        let (width, height) = (self.params.width as usize, self.params.height as usize);
        let pixels = match &self.cache[pattern] {
            Some(p) => p.clone(),
            None => {
                let g = self.sim.render(pattern);
                self.cache[pattern] = Some(g.data.clone());
                g.data
            }
        };
        Ok(Frame { width, height, pixels, pattern })
    }

    fn set_camera(&mut self, settings: CameraSettings) -> Result<(), StudioError> {
        settings.check()?;
        if settings != self.camera {
            self.sim = self.params.simulator(settings)?;
            self.cache = vec![None; self.sim.frame_count()];
            self.camera = settings;
        }
        Ok(())
    }

    fn camera(&self) -> CameraSettings {
        self.camera
    }

    fn pattern_image(&self, pattern: usize) -> Option<Grid<u8>> {
        let set = self.sim.patterns();
        let steps = set.steps as usize;
        let f = *set.frequencies.get(pattern / steps.max(1))?;
        Some(set.render(f, (pattern % steps.max(1)) as u32))
    }
}

/// The frames of a recorded capture folder, replayed in sequence order.
#[derive(Debug)]
pub struct CaptureSource {
    dir: PathBuf,
    spec: CaptureSpec,
    frames: Vec<Vec<u8>>,
    width: usize,
    height: usize,
}

impl CaptureSource {
    /// Loads every frame of `dir` (16-bit frames are shown scaled to 8 bits).
    pub fn open(dir: &Path) -> Result<Self, StudioError> {
        let spec = CaptureSpec::load(dir)?;
        let set = load_frames(dir, &spec, |_| {})?;
        let frames = match set.data {
            FrameData::U8(f) => f,
            FrameData::U16(f) => {
                f.into_iter().map(|v| v.into_iter().map(|s| (s >> 8) as u8).collect()).collect()
            }
        };
        Ok(Self { dir: dir.to_owned(), spec, frames, width: set.width, height: set.height })
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

impl FrameSource for CaptureSource {
    fn info(&self) -> SourceInfo {
        SourceInfo {
            kind: "capture folder".into(),
            width: self.width,
            height: self.height,
            patterns: self.frames.len(),
            frequencies: self.spec.pattern.frequencies.clone(),
            steps: self.spec.pattern.steps,
            max_fps: 30.0,
            adjustable: false,
        }
    }

    fn grab(&mut self, pattern: usize) -> Result<Frame, StudioError> {
        let n = self.frames.len();
        let pixels = self.frames.get(pattern).ok_or_else(|| {
            StudioError::param("pattern", format!("{pattern} is out of range 0..{n}"))
        })?;
        Ok(Frame { width: self.width, height: self.height, pixels: pixels.clone(), pattern })
    }

    fn set_camera(&mut self, _settings: CameraSettings) -> Result<(), StudioError> {
        Err(StudioError::param("camera", "a recorded capture has fixed exposure and gain"))
    }

    fn camera(&self) -> CameraSettings {
        CameraSettings::default()
    }

    fn pattern_image(&self, pattern: usize) -> Option<Grid<u8>> {
        let set = PatternSet::from_spec(&self.spec.pattern);
        let steps = set.steps.max(1) as usize;
        let f = *set.frequencies.get(pattern / steps)?;
        Some(set.render(f, (pattern % steps) as u32))
    }
}

/// Histogram of a frame (256 bins) and the fraction of pixels at full scale.
pub fn histogram(pixels: &[u8]) -> ([u32; 256], f64) {
    let mut h = [0u32; 256];
    for &p in pixels {
        h[p as usize] += 1;
    }
    let sat = f64::from(h[255]) / pixels.len().max(1) as f64;
    (h, sat)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simulated_camera_frames_match_the_simulator_and_follow_exposure() {
        let params = SimParams { width: 128, height: 100, ..SimParams::default() };
        let mut src = SimSource::new(params.clone(), CameraSettings::default()).unwrap();
        let fresh = params.simulator(CameraSettings::default()).unwrap();
        for k in [0, 5, 0] {
            assert_eq!(src.grab(k).unwrap().pixels, fresh.render(k).data, "pattern {k}");
        }
        assert!(src.grab(12).is_err());
        let mean = |p: &[u8]| p.iter().map(|&v| f64::from(v)).sum::<f64>() / p.len() as f64;
        let dim = mean(&src.grab(0).unwrap().pixels);
        src.set_camera(CameraSettings { exposure_ms: 20.0, gain_db: 0.0 }).unwrap();
        let bright = mean(&src.grab(0).unwrap().pixels);
        assert!(bright > 1.6 * dim, "doubling the exposure: mean {dim:.1} -> {bright:.1}");
        let (h, sat) = histogram(&src.grab(0).unwrap().pixels);
        assert_eq!(h.iter().sum::<u32>(), 128 * 100);
        assert!((0.0..=1.0).contains(&sat));
        assert!(src.set_camera(CameraSettings { exposure_ms: 0.0, gain_db: 0.0 }).is_err());
    }
}

//! Host overhead per frame of a capture: receive, verify, write — everything but the
//! exposure and (on the virtual rig) the rendering.
//!
//! A camera hands over frames prepared before the clock starts (as a driver hands over a
//! filled buffer); the capture loop receives each, verifies it against the plan and writes
//! it into a partial capture folder, exactly as [`crate::capture`] does.

use std::path::Path;
use std::time::{Duration, Instant};

use fringe_firmware::sequence::BitDepth;
use fringe_recon::pipeline::Progress;
use fringe_rig::camera::{Camera, CameraError, CameraInfo, CameraSettings, Frame, PixelFormat};
use fringe_rig::projector::{ProjectorError, SequenceProjector};

use crate::CaptureError;
use crate::plan::CapturePlan;
use crate::run::{CaptureOptions, capture};
use crate::store::{FrameFormat, PartialCapture};

/// A camera replaying prepared frames on the plan's schedule.
struct Prepared {
    info: CameraInfo,
    frames: Vec<Option<Frame>>,
    next: usize,
    clock: u64,
}

impl Camera for Prepared {
    fn info(&self) -> &CameraInfo {
        &self.info
    }
    fn configure(&mut self, _: &CameraSettings) -> Result<(), CameraError> {
        Ok(())
    }
    fn start(&mut self) -> Result<(), CameraError> {
        Ok(())
    }
    fn stop(&mut self) -> Result<(), CameraError> {
        Ok(())
    }
    fn next_frame(&mut self, timeout_ms: u32) -> Result<Frame, CameraError> {
        let f = self.frames.get_mut(self.next).and_then(Option::take);
        self.next += 1;
        f.ok_or(CameraError::Timeout { timeout_ms })
    }
    fn host_time_ns(&self) -> u64 {
        self.clock
    }
}

/// A projector that plays instantly.
struct Instant0;

impl SequenceProjector for Instant0 {
    fn play(
        &mut self,
        _: &fringe_firmware::sequence::plan::SequencePlan,
    ) -> Result<(), ProjectorError> {
        Ok(())
    }
    fn stop(&mut self) -> Result<(), ProjectorError> {
        Ok(())
    }
}

struct Quiet;

impl Progress for Quiet {
    fn stage(&mut self, _: &str, _: u64) {}
    fn set(&mut self, _: u64) {}
    fn finish(&mut self) {}
}

/// A prepared overhead measurement: `frames` Mono8 frames of `width × height` made up front,
/// captured (received, verified, written) into a partial capture folder under `dir` on each
/// [`OverheadBench::run`].
pub struct OverheadBench {
    info: CameraInfo,
    plan: CapturePlan,
    master: Vec<Frame>,
    format: FrameFormat,
    target: std::path::PathBuf,
}

impl OverheadBench {
    /// Prepares the frames and the plan.
    pub fn new(
        width: u32,
        height: u32,
        frames: usize,
        format: FrameFormat,
        dir: &Path,
    ) -> Result<Self, CaptureError> {
        let info = CameraInfo {
            vendor: "bench".into(),
            model: "prepared frames".into(),
            serial: "0".into(),
            firmware: "0".into(),
            width,
            height,
            exposure_range_us: (20.0, 1_000_000.0),
            gain_range_db: (0.0, 0.0),
            pixel_formats: vec![PixelFormat::Mono8],
            readout_us: 10_000,
            trigger_latency_ns: 2_000,
        };
        let files = (0..frames).map(|i| format!("f{i:03}.{}", format.extension())).collect();
        let plan = CapturePlan::new(files, BitDepth::EIGHT, &info, &CameraSettings::default(), 0)?;
        let p = plan.period_ns() as u64;
        let master = (0..frames)
            .map(|i| Frame {
                frame_id: i as u64,
                timestamp_ns: 1_000_000_000 + i as u64 * p,
                arrival_ns: i as u64 * p,
                exposure_us: plan.camera.exposure_us,
                width,
                height,
                format: PixelFormat::Mono8,
                data: (0..(width * height) as usize).map(|k| (k * 7 + i) as u8).collect(),
            })
            .collect();
        std::fs::create_dir_all(dir)
            .map_err(|source| CaptureError::Io { path: dir.to_owned(), source })?;
        Ok(Self { info, plan, master, format, target: dir.join("bench-capture") })
    }

    /// Frames per run.
    pub fn frames(&self) -> usize {
        self.master.len()
    }

    /// One capture of every frame (the partial folder is removed again afterwards). Each
    /// frame is handed over as a fresh buffer, as a driver does.
    pub fn run(&mut self) -> Result<(), CaptureError> {
        let mut camera = Prepared {
            info: self.info.clone(),
            frames: self.master.iter().cloned().map(Some).collect(),
            next: 0,
            clock: 0,
        };
        let partial = crate::store::partial_path(&self.target);
        let _ = std::fs::remove_dir_all(&partial);
        let mut store = PartialCapture::create(&self.target, self.plan.files.clone(), "{}")?;
        let opts = CaptureOptions { format: self.format, ..CaptureOptions::default() };
        capture(
            &mut Instant0,
            &mut camera,
            &self.plan,
            &mut store,
            &opts,
            &mut Quiet,
            &mut |_| {},
        )?;
        let _ = std::fs::remove_dir_all(&partial);
        Ok(())
    }
}

/// Mean host time per frame of one [`OverheadBench`] run.
pub fn overhead_per_frame(
    width: u32,
    height: u32,
    frames: usize,
    format: FrameFormat,
    dir: &Path,
) -> Result<Duration, CaptureError> {
    let mut b = OverheadBench::new(width, height, frames, format, dir)?;
    let t = Instant::now();
    b.run()?;
    Ok(t.elapsed() / frames.max(1) as u32)
}

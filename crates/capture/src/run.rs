//! One capture: attempts until every pattern has a verified frame.
//!
//! An attempt stops both devices, configures and arms the camera, plays the sequence and
//! receives one frame per pattern, each verified ([`crate::verify`]) before it is written.
//! After the last pattern one more period is watched for an extra frame. A fault ends the
//! attempt (named in the output and in `frames.jsonl`); the next attempt replays the whole
//! sequence (the timing chain needs it) and writes only frames still missing, so a retried
//! or resumed capture holds exactly the frames an undisturbed one would.

use std::sync::atomic::{AtomicBool, Ordering};

use fringe_recon::pipeline::Progress;
use fringe_rig::camera::{Camera, CameraError, Frame};
use fringe_rig::projector::{ProjectorError, SequenceProjector};

use crate::CaptureError;
use crate::plan::CapturePlan;
use crate::store::{FrameFormat, PartialCapture};
use crate::verify::{SyncFault, SyncVerifier};

/// How a capture runs.
#[derive(Debug, Default)]
pub struct CaptureOptions<'a> {
    /// Attempts after the first one that may fail.
    pub retries: u32,
    /// Frame file format.
    pub format: FrameFormat,
    /// Stop (as if interrupted) once this many frames were written by this call.
    pub stop_after_frames: Option<usize>,
    /// Set from outside (Ctrl-C) to stop after the current frame.
    pub interrupt: Option<&'a AtomicBool>,
}

/// A failed attempt.
#[derive(Debug, Clone, PartialEq)]
pub struct AttemptFailure {
    /// The attempt (1-based).
    pub attempt: u32,
    /// The pattern whose frame was wrong (`None`: before the first frame).
    pub pattern: Option<usize>,
    /// The frame's file.
    pub file: Option<String>,
    /// What was wrong.
    pub fault: SyncFault,
}

impl std::fmt::Display for AttemptFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "attempt {}: ", self.attempt)?;
        match (self.pattern, &self.file) {
            (Some(p), Some(file)) => write!(f, "pattern {p} ({file}): ")?,
            _ => write!(f, "loading the sequence: ")?,
        }
        write!(f, "{} [{}]", self.fault, self.fault.name())
    }
}

/// What a capture did.
#[derive(Debug, Clone, Default)]
pub struct CaptureReport {
    /// Attempts made by this call.
    pub attempts: u32,
    /// The attempts that failed, in order.
    pub failures: Vec<AttemptFailure>,
    /// Frames written by this call.
    pub written: usize,
    /// Frames already captured before this call (resume).
    pub kept: usize,
}

enum Outcome {
    Done,
    Failed(AttemptFailure),
}

/// Runs attempts until `store` holds every frame or the retries are used up.
pub fn capture(
    projector: &mut dyn SequenceProjector,
    camera: &mut dyn Camera,
    plan: &CapturePlan,
    store: &mut PartialCapture,
    opts: &CaptureOptions<'_>,
    progress: &mut dyn Progress,
    note: &mut dyn FnMut(&str),
) -> Result<CaptureReport, CaptureError> {
    let mut report =
        CaptureReport { kept: plan.frames() - store.missing().len(), ..Default::default() };
    for _ in 0..=opts.retries {
        if store.missing().is_empty() {
            break;
        }
        report.attempts += 1;
        let attempt = store.next_attempt();
        let outcome =
            run_attempt(projector, camera, plan, store, attempt, opts, &mut report, progress);
        let _ = camera.stop();
        let _ = projector.stop();
        match outcome? {
            Outcome::Done => {}
            Outcome::Failed(f) => {
                note(&f.to_string());
                report.failures.push(f);
            }
        }
    }
    progress.finish();
    if store.missing().is_empty() {
        return Ok(report);
    }
    let last = report.failures.last().cloned();
    Err(CaptureError::SyncFailed {
        attempts: report.attempts,
        message: last.map_or_else(|| "no attempt made".into(), |f| f.to_string()),
        failures: report.failures,
    })
}

fn camera_err(e: CameraError) -> CaptureError {
    CaptureError::Camera(e)
}

#[allow(clippy::too_many_arguments)]
fn run_attempt(
    projector: &mut dyn SequenceProjector,
    camera: &mut dyn Camera,
    plan: &CapturePlan,
    store: &mut PartialCapture,
    attempt: u32,
    opts: &CaptureOptions<'_>,
    report: &mut CaptureReport,
    progress: &mut dyn Progress,
) -> Result<Outcome, CaptureError> {
    let _ = camera.stop();
    projector.stop().map_err(CaptureError::Projector)?;
    camera.configure(&plan.camera).map_err(camera_err)?;
    let size = camera.info().frame_size(&plan.camera);
    camera.start().map_err(camera_err)?;
    let fail = |pattern: Option<usize>, fault: SyncFault| {
        let file = pattern.map(|p| plan.files[p].clone());
        Outcome::Failed(AttemptFailure { attempt, pattern, file, fault })
    };
    match projector.play(&plan.sequence) {
        Ok(()) => {}
        Err(ProjectorError::Nack(m)) => {
            store.record_fault(attempt, 0, None, "projector-nack", &m)?;
            return Ok(fail(None, SyncFault::ProjectorNack(m)));
        }
        Err(e) => return Err(CaptureError::Projector(e)),
    }
    let start = camera.host_time_ns();
    let mut verifier = SyncVerifier::new(plan, size, start);
    progress.stage(&format!("capture (attempt {attempt})"), plan.frames() as u64);
    for i in 0..plan.frames() {
        let stop_now = opts.stop_after_frames.is_some_and(|n| report.written >= n)
            || opts.interrupt.is_some_and(|f| f.load(Ordering::Relaxed));
        if stop_now && !store.missing().is_empty() {
            return Err(CaptureError::Interrupted { partial: store.dir().to_owned() });
        }
        let frame = match receive(camera, plan.timeout_ms)? {
            Ok(f) => f,
            Err(fault) => {
                store.record_fault(attempt, i, None, fault.name(), &fault.to_string())?;
                return Ok(fail(Some(i), fault));
            }
        };
        if let Err(fault) = verifier.check(i, &frame) {
            store.record_fault(attempt, i, Some(&frame), fault.name(), &fault.to_string())?;
            return Ok(fail(Some(i), fault));
        }
        if !store.has(i) {
            let arrival = frame.arrival_ns.saturating_sub(start);
            store.write_frame(i, &frame, arrival, attempt, opts.format)?;
            report.written += 1;
        }
        progress.set(i as u64 + 1);
    }
    // One more period: nothing may follow the last pattern.
    let watch = (plan.period_ns() / 1_000_000 + 1) as u32;
    if let Ok(extra) = receive(camera, watch)? {
        let fault = SyncFault::ExtraFrame { frame_id: extra.frame_id };
        let last = plan.frames() - 1;
        store.record_fault(attempt, last, Some(&extra), fault.name(), &fault.to_string())?;
        return Ok(fail(Some(last), fault));
    }
    Ok(Outcome::Done)
}

/// A frame, a sync fault (timeout), or a device error that ends the capture.
fn receive(
    camera: &mut dyn Camera,
    timeout_ms: u32,
) -> Result<Result<Frame, SyncFault>, CaptureError> {
    match camera.next_frame(timeout_ms) {
        Ok(f) => Ok(Ok(f)),
        Err(CameraError::Timeout { timeout_ms }) => {
            Ok(Err(SyncFault::CameraTimeout { timeout_ms }))
        }
        Err(e) => Err(CaptureError::Camera(e)),
    }
}

//! Sync verification: every frame is checked against the plan before it is assigned to a
//! pattern. Frame `i` must
//!
//! 1. have the planned size and pixel format;
//! 2. carry the device frame ID after the previous frame's (a repeat is a duplicate, a jump a
//!    frame lost between camera and host);
//! 3. have a device timestamp `ts₀ + i·P` within the planner's window tolerance (a whole
//!    number of periods late: triggers were missed; otherwise the exposure straddles two
//!    patterns);
//! 4. arrive no later than `start + i·P +` the plan's arrival budget (a late frame cannot be
//!    trusted to be the one of its pattern).
//!
//! Timestamps are compared with the first frame's: the device clock is not the host's.

use fringe_rig::camera::Frame;

use crate::plan::CapturePlan;

/// What was wrong with a frame or an attempt.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SyncFault {
    /// Timestamp a whole number of periods late: the camera missed trigger(s).
    #[error("trigger missed: timestamp {periods} period(s) late ({offset_us:.1} µs)")]
    DropTrigger {
        /// Periods missed.
        periods: i64,
        /// Offset from the schedule, µs.
        offset_us: f64,
    },
    /// The previous frame again (same device frame ID).
    #[error("duplicate frame: frame ID {frame_id} delivered twice")]
    DuplicateFrame {
        /// The repeated ID.
        frame_id: u64,
    },
    /// Frame IDs jumped: frames were lost between camera and host.
    #[error("frame lost: frame ID {got} follows {previous}")]
    FrameIdJump {
        /// Previous ID.
        previous: u64,
        /// This ID.
        got: u64,
    },
    /// Arrived after its budget.
    #[error("late frame: arrived {late_us:.0} µs after its deadline")]
    LateFrame {
        /// How late, µs.
        late_us: f64,
    },
    /// Timestamp off schedule by more than the window allows: light of two patterns.
    #[error(
        "straddle: exposure started {offset_us:+.1} µs off schedule, the window allows \
         −{early_us:.1}…+{late_us:.1} µs; it saw the light of two patterns"
    )]
    Straddle {
        /// Offset, µs.
        offset_us: f64,
        /// Early tolerance, µs.
        early_us: f64,
        /// Late tolerance, µs.
        late_us: f64,
    },
    /// Nothing arrived.
    #[error("camera timeout: no frame within {timeout_ms} ms")]
    CameraTimeout {
        /// The timeout.
        timeout_ms: u32,
    },
    /// A frame after the last pattern.
    #[error("extra frame: frame ID {frame_id} after the last pattern")]
    ExtraFrame {
        /// Its ID.
        frame_id: u64,
    },
    /// The projector NACKed while loading or starting the sequence.
    #[error("projector NACK: {0}")]
    ProjectorNack(String),
    /// Wrong size or pixel format.
    #[error("wrong image: {0}")]
    WrongImage(String),
}

impl SyncFault {
    /// Short machine-readable name (`drop-trigger`, `duplicate-frame`, `late-frame`,
    /// `straddle`, `camera-timeout`, `projector-nack`, `frame-lost`, `extra-frame`,
    /// `wrong-image`), as in `frames.jsonl`.
    pub fn name(&self) -> &'static str {
        match self {
            SyncFault::DropTrigger { .. } => "drop-trigger",
            SyncFault::DuplicateFrame { .. } => "duplicate-frame",
            SyncFault::FrameIdJump { .. } => "frame-lost",
            SyncFault::LateFrame { .. } => "late-frame",
            SyncFault::Straddle { .. } => "straddle",
            SyncFault::CameraTimeout { .. } => "camera-timeout",
            SyncFault::ExtraFrame { .. } => "extra-frame",
            SyncFault::ProjectorNack(_) => "projector-nack",
            SyncFault::WrongImage(_) => "wrong-image",
        }
    }
}

/// Checks the frames of one attempt in order.
#[derive(Debug)]
pub struct SyncVerifier<'a> {
    plan: &'a CapturePlan,
    size: (u32, u32),
    start_ns: u64,
    first_ts: Option<u64>,
    previous_id: Option<u64>,
}

impl<'a> SyncVerifier<'a> {
    /// A verifier for frames of `width × height`, the projector started at host time
    /// `start_ns`.
    pub fn new(plan: &'a CapturePlan, size: (u32, u32), start_ns: u64) -> Self {
        Self { plan, size, start_ns, first_ts: None, previous_id: None }
    }

    /// Checks that `frame` is the frame of pattern `i` (call for i = 0, 1, … in order).
    pub fn check(&mut self, i: usize, frame: &Frame) -> Result<(), SyncFault> {
        let expected = self.plan.camera.pixel_format;
        if (frame.width, frame.height) != self.size || frame.format != expected {
            return Err(SyncFault::WrongImage(format!(
                "{}x{} {} instead of {}x{} {}",
                frame.width,
                frame.height,
                frame.format.name(),
                self.size.0,
                self.size.1,
                expected.name()
            )));
        }
        if let Some(prev) = self.previous_id {
            if frame.frame_id == prev {
                return Err(SyncFault::DuplicateFrame { frame_id: prev });
            }
            if frame.frame_id != prev.wrapping_add(1) {
                return Err(SyncFault::FrameIdJump { previous: prev, got: frame.frame_id });
            }
        }
        let p = self.plan.period_ns();
        let first = *self.first_ts.get_or_insert(frame.timestamp_ns);
        let offset = frame.timestamp_ns as i64 - first as i64 - i as i64 * p;
        if offset > self.plan.late_tolerance_ns || offset < -self.plan.early_tolerance_ns {
            let periods = (offset as f64 / p as f64).round() as i64;
            let rest = offset - periods * p;
            return Err(if periods >= 1 && rest.abs() <= self.plan.late_tolerance_ns.max(1000) {
                SyncFault::DropTrigger { periods, offset_us: offset as f64 / 1000.0 }
            } else {
                SyncFault::Straddle {
                    offset_us: offset as f64 / 1000.0,
                    early_us: self.plan.early_tolerance_ns as f64 / 1000.0,
                    late_us: self.plan.late_tolerance_ns as f64 / 1000.0,
                }
            });
        }
        let deadline = self.start_ns + i as u64 * p as u64 + self.plan.arrival_budget_ns;
        if frame.arrival_ns > deadline {
            return Err(SyncFault::LateFrame {
                late_us: (frame.arrival_ns - deadline) as f64 / 1000.0,
            });
        }
        self.previous_id = Some(frame.frame_id);
        Ok(())
    }
}

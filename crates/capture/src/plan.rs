//! Camera timing and the projector sequence of one capture, from the planner.
//!
//! The camera's limits ([`CameraInfo`]) become a [`CameraTiming`]; [`plan_camera`] picks the
//! pattern exposure, the period and the TRIG_OUT_1 delay so every camera exposure sees one
//! pattern's light only; the sequence planner lays the patterns into the pattern LUT (internal
//! timer, played once, TRIG_OUT_1 on every pattern). The same numbers give the verifier its
//! tolerances: how far a frame's timestamp may drift before its window leaves its pattern.

use fringe_firmware::sequence::BitDepth;
use fringe_firmware::sequence::plan::{PlanRequest, ScanTime, SequencePlan, plan};
use fringe_firmware::sequence::timing::{
    CameraSync, CameraTiming, TRIG_OUT_ZERO, WORST_CASE_IMAGE_LOAD_US, plan_camera,
};
use fringe_rig::camera::{CameraInfo, CameraSettings};

use crate::CaptureError;

/// Everything a capture needs to run and to check itself.
#[derive(Debug, Clone)]
pub struct CapturePlan {
    /// Frame file names, in display order.
    pub files: Vec<String>,
    /// Bit depth of the displayed patterns.
    pub depth: BitDepth,
    /// The projector sequence (exposure, period, LUT, TRIG_OUT_1 delay).
    pub sequence: SequencePlan,
    /// The planner's projector/camera sync.
    pub sync: CameraSync,
    /// The camera settings (exposure from the sync, hardware trigger on).
    pub camera: CameraSettings,
    /// How far a timestamp may come late before the window leaves its pattern, ns.
    pub late_tolerance_ns: i64,
    /// How far a timestamp may come early, ns.
    pub early_tolerance_ns: i64,
    /// Latest arrival of frame `i` after the start: `i·P + this`, ns.
    pub arrival_budget_ns: u64,
    /// Receive timeout per frame, ms.
    pub timeout_ms: u32,
}

impl CapturePlan {
    /// Plans `files.len()` patterns of `depth` for a camera with limits `info`, starting from
    /// `base` settings (gain, format, ROI, trigger source). `delivery_allowance_us` is the
    /// time a frame may take from readout end to the host (transfer and driver latency).
    pub fn new(
        files: Vec<String>,
        depth: BitDepth,
        info: &CameraInfo,
        base: &CameraSettings,
        delivery_allowance_us: u32,
    ) -> Result<Self, CaptureError> {
        let timing = CameraTiming {
            exposure_min_us: info.exposure_range_us.0.ceil() as u32,
            exposure_max_us: info.exposure_range_us.1.min(f64::from(u32::MAX)) as u32,
            readout_us: info.readout_us,
            trigger_delay_ns: info.trigger_latency_ns
                + (base.trigger.delay_us * 1000.0).round() as u32,
        };
        let sync = plan_camera(depth, &timing, None, None)?;
        let req = PlanRequest {
            period_us: Some(sync.period_us),
            ..PlanRequest::new(files.len(), depth, sync.exposure_us)
        };
        let mut sequence: SequencePlan = plan(&req)?;
        sequence.trig_out1 = Some((sync.trig_out_rising, TRIG_OUT_ZERO));
        let camera =
            CameraSettings { exposure_us: f64::from(sync.camera_exposure_us), ..base.clone() };
        info.check(&camera)?;
        let (p, e) = (i64::from(sync.period_us) * 1000, i64::from(sync.exposure_us) * 1000);
        let (s, c) = (sync.camera_start_ns, i64::from(sync.camera_exposure_us) * 1000);
        let (late, early) = if depth.bits() == 1 {
            // The window lies inside the light [0, E).
            (e - (s + c), s)
        } else {
            // The window covers the light and ends before the next pattern.
            ((-s).min(p - (s + c)), (s + (p - e)).min(s + c - e))
        };
        let arrival_budget_ns = (s + c).max(0) as u64
            + u64::from(info.readout_us) * 1000
            + u64::from(delivery_allowance_us) * 1000;
        let timeout_ms = ((2 * p as u64 + arrival_budget_ns) / 1_000_000 + 1) as u32;
        Ok(Self {
            files,
            depth,
            sequence,
            sync,
            camera,
            late_tolerance_ns: late.max(0),
            early_tolerance_ns: early.max(0),
            arrival_budget_ns,
            timeout_ms,
        })
    }

    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.files.len()
    }

    /// Period, ns.
    pub fn period_ns(&self) -> i64 {
        i64::from(self.sync.period_us) * 1000
    }

    /// Planned duration of one pass with `load_us` per flash image load (stalls included).
    pub fn scan_time(&self, load_us: u32) -> ScanTime {
        self.sequence.scan_time(load_us)
    }

    /// Planned duration with the LightCrafter's worst-case 200 ms image load.
    pub fn worst_case_scan_time(&self) -> ScanTime {
        self.scan_time(WORST_CASE_IMAGE_LOAD_US)
    }
}

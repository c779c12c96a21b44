//! The virtual rig behind `--rig sim`: the DLPC350 emulator as the projector and a simulated
//! camera wired to its TRIG_OUT_1, both on one simulated clock.
//!
//! ```text
//!  host ──HID reports──► SharedEmulator ──► Emulator (LUT, exposure, period, start)
//!                                              │ RunningSequence: lit [kP, kP+E), TRIG_OUT_1 at kP+d
//!  host ◄──frames── SimCamera ◄── edge k ──────┘
//!        exposes [edge + latency + TriggerDelay, … + ExposureTime), renders the light that
//!        fell into that window through the Simulator (noise seeded by (seed, pattern) only)
//! ```
//!
//! Nothing sleeps unless [`Pace::Real`] is asked for: the camera's clock jumps from frame to
//! frame. [`Fault`]s make the rig misbehave once each (a lost trigger, a duplicated block, a
//! late delivery, a window straddling two patterns, a camera that stops answering, a projector
//! that NACKs a LUT entry), so the host's sync verification can be tested against them.

use std::str::FromStr;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Instant;

use fringe_protocol::{Flags, MessageAssembler, REPORT_LEN, Transport};
use fringe_recon::grid::Grid;
use fringe_rig::camera::{Camera, CameraError, CameraInfo, CameraSettings, Frame, PixelFormat};
use fringe_rig::emulator::state::Mailbox;
use fringe_rig::sequencer_clock::RunningSequence;
use fringe_rig::{Emulator, TransportError};

use crate::render::Simulator;

/// Offset of the simulated camera's device clock from the host clock (a device clock never
/// agrees with the host's; only its spacing is used).
const DEVICE_CLOCK_OFFSET_NS: u64 = 7_000_000_000;
/// USB3 Vision payload rate of the simulated link, bytes per µs (≈ 350 MB/s).
const LINK_BYTES_PER_US: u64 = 350;
/// Mailbox data command (pattern-LUT entries).
const MAILBOX_DATA: u16 = 0x1A34;

/// A fault the virtual rig can inject, once, at a pattern.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FaultKind {
    /// The camera never sees TRIG_OUT_1 for the pattern (loose wire, noise filter).
    DropTrigger,
    /// The camera delivers the pattern's frame twice (same block ID).
    DuplicateFrame,
    /// The pattern's frame reaches the host a period late (a stalled USB transfer).
    LateFrame,
    /// The exposure window starts half a period late and sees two patterns.
    Straddle,
    /// The camera stops delivering frames from the pattern on.
    CameraTimeout,
    /// The projector NACKs the pattern's LUT entry while the sequence is loaded.
    ProjectorNack,
}

impl FaultKind {
    /// All kinds, in documentation order.
    pub const ALL: [FaultKind; 6] = [
        FaultKind::DropTrigger,
        FaultKind::DuplicateFrame,
        FaultKind::LateFrame,
        FaultKind::Straddle,
        FaultKind::CameraTimeout,
        FaultKind::ProjectorNack,
    ];

    /// The command-line name (`drop-trigger`, …).
    pub const fn name(self) -> &'static str {
        match self {
            FaultKind::DropTrigger => "drop-trigger",
            FaultKind::DuplicateFrame => "duplicate-frame",
            FaultKind::LateFrame => "late-frame",
            FaultKind::Straddle => "straddle",
            FaultKind::CameraTimeout => "camera-timeout",
            FaultKind::ProjectorNack => "projector-nack",
        }
    }
}

/// `KIND@PATTERN`, e.g. `drop-trigger@3`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Fault {
    /// What goes wrong.
    pub kind: FaultKind,
    /// At which pattern (display order, 0-based).
    pub pattern: usize,
}

impl FromStr for Fault {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let names: Vec<_> = FaultKind::ALL.iter().map(|k| k.name()).collect();
        let bad =
            || format!("fault '{s}' must be KIND@PATTERN with KIND one of {}", names.join(", "));
        let (kind, pattern) = s.split_once('@').ok_or_else(bad)?;
        let kind = *FaultKind::ALL.iter().find(|k| k.name() == kind.trim()).ok_or_else(bad)?;
        let pattern = pattern.trim().parse().map_err(|_| bad())?;
        Ok(Self { kind, pattern })
    }
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}@{}", self.kind.name(), self.pattern)
    }
}

/// Faults not yet fired, shared by the rig's projector and camera.
#[derive(Debug, Default)]
struct Faults(Mutex<Vec<Fault>>);

impl Faults {
    /// Removes and reports the pending fault of `kind` at `pattern`.
    fn fire(&self, kind: FaultKind, pattern: usize) -> bool {
        let mut f = self.0.lock().unwrap_or_else(|e| e.into_inner());
        match f.iter().position(|x| x.kind == kind && x.pattern == pattern) {
            Some(i) => {
                f.remove(i);
                true
            }
            None => false,
        }
    }
    fn pending(&self, kind: FaultKind) -> Vec<usize> {
        let f = self.0.lock().unwrap_or_else(|e| e.into_inner());
        f.iter().filter(|x| x.kind == kind).map(|x| x.pattern).collect()
    }
}

/// Wall-clock pacing of the simulated camera.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Pace {
    /// No sleeping: the simulated clock jumps (tests, CI).
    #[default]
    Fast,
    /// Frames are delivered at the planned wall-clock times (to try an interruption by hand).
    Real,
}

fn lock(e: &Mutex<Emulator>) -> MutexGuard<'_, Emulator> {
    e.lock().unwrap_or_else(|p| p.into_inner())
}

/// The emulator as a transport shared with the camera, injecting `projector-nack` faults.
#[derive(Debug, Clone)]
pub struct SharedEmulator {
    emulator: Arc<Mutex<Emulator>>,
    faults: Arc<Faults>,
    outgoing: MessageAssembler,
    nack_seq: Option<u8>,
}

impl SharedEmulator {
    /// The pattern whose LUT entry `payload` (a mailbox-data write) carries, if a
    /// `projector-nack` fault waits for it.
    fn nack_target(&self, code: u16, payload_len: usize) -> Option<usize> {
        if code != MAILBOX_DATA {
            return None;
        }
        let emu = lock(&self.emulator);
        let s = emu.state();
        if s.mailbox != Mailbox::PatternLut {
            return None;
        }
        let first = s.mailbox_offset;
        let entries = first..first + payload_len / 3;
        self.faults.pending(FaultKind::ProjectorNack).into_iter().find(|p| entries.contains(p))
    }
}

impl Transport for SharedEmulator {
    type Error = TransportError;

    fn write_report(&mut self, report: &[u8; REPORT_LEN]) -> Result<(), Self::Error> {
        if let Ok(Some(frame)) = self.outgoing.push(report)
            && let Some(p) = self.nack_target(frame.code(), frame.payload().len())
            && self.faults.fire(FaultKind::ProjectorNack, p)
        {
            self.nack_seq = Some(frame.seq());
        }
        lock(&self.emulator).write_report(report)
    }

    fn read_report(
        &mut self,
        report: &mut [u8; REPORT_LEN],
        timeout_ms: u32,
    ) -> Result<bool, Self::Error> {
        let got = lock(&self.emulator).read_report(report, timeout_ms)?;
        if got && self.nack_seq == Some(report[1]) {
            report[0] |= Flags::NACK;
            self.nack_seq = None;
        }
        Ok(got)
    }

    fn reconnect(&mut self) -> Result<(), Self::Error> {
        lock(&self.emulator).reconnect()
    }

    fn delay_ms(&mut self, ms: u32) {
        lock(&self.emulator).delay_ms(ms)
    }
}

/// The simulated camera's sensor and timing.
pub fn sim_camera_info(width: u32, height: u32) -> CameraInfo {
    CameraInfo {
        vendor: "fringe".into(),
        model: "simulated global-shutter camera".into(),
        serial: "SIM0001".into(),
        firmware: env!("CARGO_PKG_VERSION").into(),
        width,
        height,
        exposure_range_us: (20.0, 1_000_000.0),
        gain_range_db: (0.0, 0.0),
        pixel_formats: vec![PixelFormat::Mono8],
        // 70 fps at the planner's shortest 8-bit exposure: 14 286 µs per frame.
        readout_us: 10_000,
        trigger_latency_ns: 2_000,
    }
}

#[derive(Debug)]
struct Stream {
    origin_ns: i64,
    next_edge: u64,
    frame_id: u64,
    clock_ns: u64,
    duplicate: Option<Frame>,
    dead: bool,
    wall: Instant,
}

/// A camera on the virtual rig (see the module docs).
#[derive(Debug)]
pub struct SimCamera {
    sim: Arc<Simulator>,
    emulator: Arc<Mutex<Emulator>>,
    faults: Arc<Faults>,
    info: CameraInfo,
    settings: CameraSettings,
    pace: Pace,
    stream: Option<Stream>,
}

/// The virtual rig's two devices.
#[derive(Debug)]
pub struct SimRig {
    /// The projector's transport (wrap it in a `fringe_protocol::Device`).
    pub projector: SharedEmulator,
    /// The camera wired to TRIG_OUT_1.
    pub camera: SimCamera,
}

impl SimRig {
    /// A rig whose camera sees the scene of `sim`, with `faults` armed.
    pub fn new(sim: Arc<Simulator>, faults: &[Fault], pace: Pace) -> Self {
        let emulator = Arc::new(Mutex::new(Emulator::new().with_images(64)));
        let faults = Arc::new(Faults(Mutex::new(faults.to_vec())));
        let cam = &sim.rig().camera;
        let info = sim_camera_info(cam.width, cam.height);
        let camera = SimCamera {
            sim: sim.clone(),
            emulator: emulator.clone(),
            faults: faults.clone(),
            info,
            settings: CameraSettings::default(),
            pace,
            stream: None,
        };
        let projector =
            SharedEmulator { emulator, faults, outgoing: MessageAssembler::new(), nack_seq: None };
        Self { projector, camera }
    }
}

impl SimCamera {
    fn emulator_ns(&self) -> u64 {
        lock(&self.emulator).clock() * 1_000_000
    }

    /// Renders display pattern `p` (phase frames, then Gray-code frames).
    fn render(&self, p: usize) -> Grid<u8> {
        let n = self.sim.frame_count();
        if p < n { self.sim.render(p) } else { self.sim.render_gray(p - n) }
    }

    /// The image the sensor integrates over a window receiving `light` (`(pattern, lit ns)`).
    fn expose(&self, light: &[(usize, i64)], exposure_ns: i64) -> Vec<u8> {
        let px = (self.info.width * self.info.height) as usize;
        let total = self.sim.frame_count() + self.sim.gray_frame_count();
        let light: Vec<_> = light.iter().filter(|(p, _)| *p < total).collect();
        match light[..] {
            [&(p, lit)] if lit >= exposure_ns => self.render(p).data,
            _ => {
                let mut acc = vec![0.0f64; px];
                for &&(p, lit) in &light {
                    let w = lit as f64 / exposure_ns.max(1) as f64;
                    for (a, &v) in acc.iter_mut().zip(&self.render(p).data) {
                        *a += w * f64::from(v);
                    }
                }
                acc.iter().map(|&a| a.round().clamp(0.0, 255.0) as u8).collect()
            }
        }
    }

    fn wait_wall(&self, stream: &Stream, at_ns: u64) {
        if self.pace == Pace::Real {
            let due =
                std::time::Duration::from_nanos(at_ns.saturating_sub(stream.origin_ns as u64));
            if let Some(left) = due.checked_sub(stream.wall.elapsed()) {
                std::thread::sleep(left);
            }
        }
    }

    fn timeout(&mut self, timeout_ms: u32) -> CameraError {
        if let Some(s) = self.stream.as_mut() {
            s.clock_ns += u64::from(timeout_ms) * 1_000_000;
        }
        CameraError::Timeout { timeout_ms }
    }
}

impl Camera for SimCamera {
    fn info(&self) -> &CameraInfo {
        &self.info
    }

    fn configure(&mut self, settings: &CameraSettings) -> Result<(), CameraError> {
        if self.stream.is_some() {
            return Err(CameraError::State("streaming; stop it before configuring"));
        }
        self.info.check(settings)?;
        if settings.roi.is_some_and(|r| (r.width, r.height) != (self.info.width, self.info.height))
        {
            return Err(CameraError::invalid("ROI", "a sub-window", "the full sensor (simulated)"));
        }
        self.settings = settings.clone();
        Ok(())
    }

    fn start(&mut self) -> Result<(), CameraError> {
        let now = self.emulator_ns();
        self.stream = Some(Stream {
            origin_ns: -1,
            next_edge: 0,
            frame_id: 0,
            clock_ns: now,
            duplicate: None,
            dead: false,
            wall: Instant::now(),
        });
        Ok(())
    }

    fn stop(&mut self) -> Result<(), CameraError> {
        self.stream = None;
        Ok(())
    }

    fn next_frame(&mut self, timeout_ms: u32) -> Result<Frame, CameraError> {
        let Some(mut stream) = self.stream.take() else {
            return Err(CameraError::State("not streaming"));
        };
        let result = self.next_in(&mut stream, timeout_ms);
        self.stream = Some(stream);
        result.map_err(|()| self.timeout(timeout_ms))
    }

    fn host_time_ns(&self) -> u64 {
        let emu = self.emulator_ns();
        self.stream.as_ref().map_or(emu, |s| s.clock_ns.max(emu))
    }
}

impl SimCamera {
    /// The next frame of `stream`; `Err(())` on a timeout.
    fn next_in(&self, stream: &mut Stream, timeout_ms: u32) -> Result<Frame, ()> {
        if let Some(dup) = stream.duplicate.take() {
            return Ok(dup);
        }
        if stream.dead
            || self.settings.trigger.enabled
                && self.settings.trigger.source == fringe_rig::camera::TriggerSource::Software
        {
            return Err(());
        }
        stream.clock_ns = stream.clock_ns.max(self.emulator_ns());
        let seq = RunningSequence::of(&lock(&self.emulator)).ok_or(())?;
        if stream.origin_ns < 0 {
            stream.origin_ns = self.emulator_ns() as i64;
        }
        let exposure_ns = (self.settings.exposure_us * 1000.0).round() as i64;
        let deadline = stream.clock_ns + u64::from(timeout_ms) * 1_000_000;
        loop {
            let k = stream.next_edge;
            let edge = seq.trig_out1_ns(k).ok_or(())?;
            let pattern = seq.pattern_of(k);
            stream.next_edge += 1;
            if self.faults.fire(FaultKind::DropTrigger, pattern) {
                continue;
            }
            if self.faults.fire(FaultKind::CameraTimeout, pattern) {
                stream.dead = true;
                return Err(());
            }
            let mut start = edge
                + i64::from(self.info.trigger_latency_ns)
                + (self.settings.trigger.delay_us * 1000.0).round() as i64;
            if self.faults.fire(FaultKind::Straddle, pattern) {
                start += seq.period_ns() / 2;
            }
            let data = self.expose(&seq.light_in(start, start + exposure_ns), exposure_ns);
            let transfer_ns = (data.len() as u64 / LINK_BYTES_PER_US) * 1000;
            let mut arrival = (stream.origin_ns + start + exposure_ns) as u64
                + u64::from(self.info.readout_us) * 1000
                + transfer_ns;
            if self.faults.fire(FaultKind::LateFrame, pattern) {
                arrival += seq.period_ns() as u64;
            }
            if arrival > deadline.max(stream.clock_ns) {
                // Not here in time: the host gives up; the frame is lost with this attempt.
                stream.clock_ns = deadline;
                return Err(());
            }
            self.wait_wall(stream, arrival);
            stream.clock_ns = stream.clock_ns.max(arrival);
            let frame = Frame {
                frame_id: stream.frame_id,
                timestamp_ns: (stream.origin_ns + start) as u64 + DEVICE_CLOCK_OFFSET_NS,
                arrival_ns: arrival,
                exposure_us: self.settings.exposure_us,
                width: self.info.width,
                height: self.info.height,
                format: PixelFormat::Mono8,
                data,
            };
            stream.frame_id += 1;
            if self.faults.fire(FaultKind::DuplicateFrame, pattern) {
                stream.duplicate = Some(frame.clone());
            }
            return Ok(frame);
        }
    }
}

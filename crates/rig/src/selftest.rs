//! The first thing to run on a new projector: harmless reads (status, versions, firmware tag,
//! images in flash, flash IDs), then a two-pattern internal-trigger sequence uploaded,
//! validated, started and stopped, each step's result in plain words.
//!
//! The flash IDs are only readable from the bootloader: the self-test enters programming
//! mode, reads the manufacturer and device ID and leaves it again (the controller reboots
//! twice; nothing is erased or written). The sequence shows 1-bit patterns G0 and G1 of flash
//! image 0 for 100 ms each with TI's SDK bring-up ([`SendOptions::ti_sdk`]).

use fringe_firmware::sequence::BitDepth;
use fringe_firmware::sequence::plan::{PlanRequest, SequencePlan, plan};
use fringe_firmware::sequence::send::{SendOptions, setup_messages};
use fringe_protocol::command::bootloader::{
    BootloaderInfo, EnterProgrammingMode, ExitProgrammingMode, InfoSelector,
};
use fringe_protocol::prelude::*;
use fringe_protocol::{Device, Transport};

/// Exposure of each self-test pattern (µs).
pub const PATTERN_US: u32 = 100_000;

/// Waits around the reboots of programming mode (ms).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SelftestTiming {
    /// After entering or leaving programming mode, before reconnecting.
    pub reboot_ms: u32,
    /// After reconnecting.
    pub settle_ms: u32,
}

impl SelftestTiming {
    /// TI's updater's waits (2 s for the reboot, 1 s after re-opening).
    pub const fn ti() -> Self {
        Self { reboot_ms: 2000, settle_ms: 1000 }
    }
    /// No waiting (emulator, dry run).
    pub const fn none() -> Self {
        Self { reboot_ms: 0, settle_ms: 0 }
    }
}

/// One step's result.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StepResult {
    /// What was done ("hardware status", "validate", …).
    pub step: &'static str,
    /// `Ok(what was found)` or `Err(what went wrong)`, in plain words.
    pub outcome: Result<String, String>,
}

/// Every step's result, in order.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SelftestReport {
    /// The steps.
    pub steps: Vec<StepResult>,
}

impl SelftestReport {
    /// True when every step passed.
    pub fn passed(&self) -> bool {
        self.steps.iter().all(|s| s.outcome.is_ok())
    }

    /// The first failed step.
    pub fn first_failure(&self) -> Option<&StepResult> {
        self.steps.iter().find(|s| s.outcome.is_err())
    }

    fn push(&mut self, step: &'static str, outcome: Result<String, String>) -> bool {
        let ok = outcome.is_ok();
        self.steps.push(StepResult { step, outcome });
        ok
    }
}

impl std::fmt::Display for SelftestReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for s in &self.steps {
            match &s.outcome {
                Ok(m) => writeln!(f, "ok    {}: {m}", s.step)?,
                Err(m) => writeln!(f, "FAIL  {}: {m}", s.step)?,
            }
        }
        let failed = self.steps.iter().filter(|s| s.outcome.is_err()).count();
        match failed {
            0 => write!(f, "self-test passed ({} steps)", self.steps.len()),
            n => write!(f, "self-test FAILED: {n} of {} steps", self.steps.len()),
        }
    }
}

/// The self-test's sequence: patterns G0 and G1 of image 0, 1-bit, internal trigger, played
/// once.
pub fn selftest_plan() -> SequencePlan {
    let depth = BitDepth::new(1).unwrap_or(BitDepth::EIGHT);
    let req = PlanRequest { period_us: Some(PATTERN_US), ..PlanRequest::new(2, depth, PATTERN_US) };
    // Two in-range 1-bit patterns always plan.
    plan(&req).unwrap_or_else(|_| {
        SequencePlan::empty(PatternSource::Flash, TriggerMode::InternalOrExternal)
    })
}

/// Runs the self-test on `dev` (steps in the module docs). Never stops at a failed read; the
/// sequence steps after a failed one are reported as not run.
pub fn selftest<T: Transport>(dev: &mut Device<T>, timing: SelftestTiming) -> SelftestReport
where
    T::Error: std::fmt::Display,
{
    let mut r = SelftestReport::default();
    let plain = |e: fringe_protocol::DeviceError<T::Error>| plain_error(&e);
    let hw = dev.read(&GetHardwareStatus).map_err(plain);
    r.push("hardware status", hw.map(|s| describe_hardware(s.0)).and_then(|d| d));
    let sys = dev.read(&GetSystemStatus).map_err(plain);
    r.push(
        "system status",
        sys.and_then(|s| {
            if s.memory_test_ok() {
                Ok(format!("0x{:02x}: internal memory test passed", s.0))
            } else {
                Err(format!("0x{:02x}: internal memory test failed", s.0))
            }
        }),
    );
    let main = dev.read(&GetMainStatus).map_err(plain);
    r.push("main status", main.map(|s| describe_main(s.0)));
    let ver = dev.read(&GetVersion).map_err(plain);
    r.push(
        "versions",
        ver.map(|v| {
            let rev = |x: Revision| format!("{}.{}.{}", x.major(), x.minor(), x.patch());
            format!(
                "application {}, API {}, software config {}, sequence config {}",
                rev(v.application),
                rev(v.api),
                rev(v.sw_config),
                rev(v.seq_config)
            )
        }),
    );
    let tag = dev.read(&GetFirmwareTag).map_err(plain);
    r.push(
        "firmware tag",
        tag.map(|t| format!("\"{}\"", t.as_str().unwrap_or("(not text)").trim_end_matches('\0'))),
    );
    let images = dev.read(&GetImageCount).map_err(plain);
    r.push("images in flash", images.map(|n| format!("{} images", n.0)));
    r.push("flash IDs", flash_ids(dev, timing));
    sequence_steps(dev, &mut r);
    r
}

/// Plain words for a device error: NACKs and timeouts say what the projector did.
fn plain_error<E: std::fmt::Display>(e: &fringe_protocol::DeviceError<E>) -> String {
    if e.is_nack() {
        format!("the projector refused the command ({e})")
    } else {
        format!("no valid answer from the projector ({e})")
    }
}

fn describe_hardware(b: u8) -> Result<String, String> {
    let s = HardwareStatus(b);
    let mut faults = Vec::new();
    if s.dmd_error() {
        faults.push("DMD error");
    }
    if s.swap_error() {
        faults.push("buffer swap error");
    }
    if s.sequencer_abort() {
        faults.push("sequencer aborted");
    }
    if s.sequencer_error() {
        faults.push("sequencer error");
    }
    match (s.init_ok(), faults.is_empty()) {
        (true, true) => Ok(format!("0x{b:02x}: initialised, no errors")),
        (false, true) => Err(format!("0x{b:02x}: initialisation did not complete")),
        (_, false) => Err(format!("0x{b:02x}: {}", faults.join(", "))),
    }
}

fn describe_main(b: u8) -> String {
    let s = MainStatus(b);
    format!(
        "0x{b:02x}: DMD {}, sequencer {}, frame buffer {}",
        if s.dmd_parked() { "parked" } else { "active" },
        if s.sequencer_running() { "running" } else { "stopped" },
        if s.buffer_frozen() { "frozen" } else { "not frozen" }
    )
}

/// Enters programming mode, reads the flash IDs, leaves it (two reboots, nothing written).
fn flash_ids<T: Transport>(dev: &mut Device<T>, timing: SelftestTiming) -> Result<String, String>
where
    T::Error: std::fmt::Display,
{
    let reboot = |dev: &mut Device<T>, what: &str| -> Result<(), String> {
        dev.delay_ms(timing.reboot_ms);
        dev.reconnect().map_err(|e| format!("the projector did not come back {what} ({e})"))?;
        dev.delay_ms(timing.settle_ms);
        Ok(())
    };
    dev.write(&EnterProgrammingMode).map_err(|e| plain_error(&e))?;
    reboot(dev, "in programming mode")?;
    let ids = (|| {
        let man = dev.read(&BootloaderInfo(InfoSelector::ManufacturerId))?;
        let devid = dev.read(&BootloaderInfo(InfoSelector::DeviceId))?;
        Ok::<_, fringe_protocol::DeviceError<T::Error>>((man.manufacturer_id(), devid.device_id()))
    })();
    // Leave programming mode whatever the reads gave.
    let left = dev.write(&ExitProgrammingMode).map_err(|e| plain_error(&e));
    let back = left.and_then(|()| reboot(dev, "after leaving programming mode"));
    let ids = ids.map_err(|e| plain_error(&e))?;
    back?;
    match ids {
        (Some(m), Some(d)) => {
            let part = crate::flash::FlashPart::lookup(m, d)
                .map(|p| format!(" ({})", p.name))
                .unwrap_or_else(|| " (not a known LightCrafter 4500 part)".into());
            Ok(format!("manufacturer 0x{m:04X}, device 0x{d:X}{part}"))
        }
        _ => Err("the bootloader's ID replies are too short".into()),
    }
}

/// Upload, validate, start, stop of the two-pattern sequence.
fn sequence_steps<T: Transport>(dev: &mut Device<T>, r: &mut SelftestReport)
where
    T::Error: std::fmt::Display,
{
    let plan = selftest_plan();
    let opts = SendOptions { check_loads: false, ..SendOptions::ti_sdk() };
    let upload = setup_messages(&plan, &opts, |m| dev.send(&m).map(|_| ()));
    let steps = ["validate", "start", "stop"];
    let not_run = |r: &mut SelftestReport, from: usize| {
        for s in &steps[from..] {
            r.push(s, Err("not run (an earlier step failed)".into()));
        }
    };
    let uploaded = upload
        .map(|()| "two 1-bit patterns (G0, G1 of image 0), internal trigger, 100 ms each".into())
        .map_err(|e| format!("the sequence could not be sent: {e}"));
    if !r.push("upload sequence", uploaded) {
        return not_run(r, 0);
    }
    if !r.push("validate", validate(dev)) {
        return not_run(r, 1);
    }
    let started = dev.write(&PatternDisplay::Start).map_err(|e| plain_error(&e)).and_then(|()| {
        match dev.read(&GetMainStatus) {
            Ok(s) if s.sequencer_running() => Ok("sequencer running".into()),
            Ok(s) => Err(format!("main status 0x{:02x}: the sequencer did not start", s.0)),
            Err(e) => Err(plain_error(&e)),
        }
    });
    r.push("start", started);
    let stopped = dev.write(&PatternDisplay::Stop).map_err(|e| plain_error(&e)).and_then(|()| {
        match dev.read(&GetMainStatus) {
            Ok(s) if !s.sequencer_running() => Ok("sequencer stopped".into()),
            Ok(s) => Err(format!("main status 0x{:02x}: the sequencer is still running", s.0)),
            Err(e) => Err(plain_error(&e)),
        }
    });
    r.push("stop", stopped);
}

fn validate<T: Transport>(dev: &mut Device<T>) -> Result<String, String>
where
    T::Error: std::fmt::Display,
{
    dev.write(&ValidateSequence).map_err(|e| plain_error(&e))?;
    for _ in 0..100 {
        let s = dev.read(&GetValidationStatus).map_err(|e| plain_error(&e))?;
        if s.busy() {
            dev.delay_ms(10);
            continue;
        }
        return if s.is_ok() {
            Ok(format!("status 0x{:02x}: the device accepts the sequence", s.0))
        } else {
            let why: Vec<String> = s.reasons().map(|x| x.to_string()).collect();
            Err(format!(
                "status 0x{:02x}: the device rejects the sequence: {}",
                s.0,
                why.join("; ")
            ))
        };
    }
    Err("validation still running after 100 status reads".into())
}

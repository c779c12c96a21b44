//! Sending a plan: the messages in the order of PROTOCOL.md §3.5, validation and start.
//!
//! Order (fixed exposure, TI's API as its recordings show, [`SendOptions::ti`]): stop
//! (`0x1A24` = 0) → display mode pattern (`0x1A1B` = 1) → data source (`0x1A22`) → pattern
//! config (`0x1A31`) → trigger mode (`0x1A23`) → exposure/period (`0x1A29`) → [TRIG_OUT_1
//! delays (`0x1A1D`) when camera-planned] → image LUT (mailbox 1: open, offset 0, data,
//! close) → pattern LUT (mailbox 2: open, offset(s), data, close) → validate (`0x1A1A` write,
//! then read until bit 7 clears) → start (`0x1A24` = 2).
//!
//! With TI's SDK bring-up ([`SendOptions::ti_sdk`], what `fringe dlp sequence` does): power
//! normal (`0x0200` = 0) → stop → [image-load timing measured, `0x1A3A`, see
//! [`super::loads`]] → display mode → status → data source → TRIG_OUT_1 (`0x1A1D`) and
//! TRIG_OUT_2 (`0x1A1E`) → status → LEDs under sequencer control (`0x1A07` bit 3) → LUT
//! configuration (pattern config, trigger mode, exposure/period) → mailboxes → validate →
//! status → start → status. "Status" reads hardware, system and main status (`0x1A0A`–`0x1A0C`,
//! TI's `DLPC350_GetStatus`) and turns error bits into [`SendError::DeviceFault`]. Power comes
//! first because a device in standby refuses everything else.
//!
//! Variable exposure (trigger modes 3/4): there is no pattern config and no global exposure;
//! the image LUT goes through mailbox 1 positioned with `0x1A3F`; each pattern entry is
//! `0x1A3F` offset + `0x1A3E` data inside mailbox 3; and the var-exp configuration (`0x1A40`)
//! comes after both LUTs, the order of TI's SDK (`lcr4500.cpp`, `CreateSendStartSequenceLut`:
//! pattern source, trigger mode 3, `DLPC350_SendVarExpImageLut`, `DLPC350_SendVarExpPatLut`,
//! then `DLPC350_SetVarExpPatternConfig`, then validation).
//!
//! The image LUT is sent in display order except for TI's quirk (S1 `SendImageLut` and the S2
//! firmware builder): a LUT of exactly two entries goes out reversed (`06 05` for images
//! `[5, 6]`, transcript `ti_dlpc350_api-seq_1bit_32pat`). TI's code is the vendor's reference
//! for the device, so [`SendOptions::ti_image_swap`] is on by default.
//!
//! [`execute`] (and [`run`], which also reports the tightest image load) runs the whole thing
//! over any [`Link`] (USB HID [`Device`] or [`crate::i2c::I2cDlpc350`]) after refusing plans
//! the offline validator rejects.

use fringe_protocol::command::display::DisplayMode;
use fringe_protocol::command::display::{GetImageLoadTime, ImageLoadTiming};
use fringe_protocol::command::led::LedEnable;
use fringe_protocol::command::pattern::{
    ExposurePeriod, GetValidationStatus, MailboxAddress, MailboxControl, MailboxData,
    PatternConfig, PatternDisplay, PatternSource, TrigOut1, TrigOut2, ValidateSequence,
};
use fringe_protocol::command::system::{
    GetHardwareStatus, GetMainStatus, GetSystemStatus, HardwareStatus, MainStatus, PowerControl,
    SystemStatus,
};
use fringe_protocol::command::varexp::{VarExpConfig, VarExpLutData, VarExpLutOffset};
use fringe_protocol::lut::{PatternLutEntry, ValidationStatus};
use fringe_protocol::{Device, DeviceError, Message, Transport};

use super::loads::{LoadError, Swap, check_loads, load_ticks_to_us, needs_loads};
use super::plan::SequencePlan;
use super::validate::{Finding, validate};

/// Trigger-output delay code of 0 µs (PROTOCOL.md §2.4: 0xBB = 0).
const NO_DELAY: u8 = 0xBB;

/// Formats an optional first finding as `": reason"`.
struct DisplayFirst<'a>(&'a Option<Finding>);

impl core::fmt::Display for DisplayFirst<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self.0 {
            Some(finding) => write!(f, ": {finding}"),
            None => Ok(()),
        }
    }
}

/// How pattern-LUT entries are split into mailbox messages (content is the same).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LutStyle {
    /// TI (S1): offset 0, all entries in one message (split into reports when long).
    Bulk,
    /// pycrafter4500 / QDSpy: offset then one 3-byte entry per message.
    PerEntry,
}

/// Sending options.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SendOptions {
    /// Pattern-LUT message split.
    pub lut_style: LutStyle,
    /// Reverse a two-entry image LUT as TI does.
    pub ti_image_swap: bool,
    /// Send even when the offline validator reports warnings (b2–b4).
    pub allow_warnings: bool,
    /// Validation status reads before giving up.
    pub max_polls: u32,
    /// Wait between status reads (ms).
    pub poll_interval_ms: u32,
    /// Bring the device up as TI's SDK does before a sequence (`lcr4500.cpp`): after the
    /// stop, power normal (a device left in standby would ignore the upload), then after the
    /// display mode TRIG_OUT_1 and TRIG_OUT_2 set explicitly (0xBB = no delay unless the
    /// plan gives TRIG_OUT_1 delays) and the LEDs handed to the sequencer (0x1A07 bit 3);
    /// after validation and after the start the hardware status is read, and sequencer
    /// abort/error or DMD/swap-error bits become [`SendError::DeviceFault`]. Off in
    /// [`SendOptions::ti`] (TI's API sends none of these, as its recordings show).
    /// Order in the module docs.
    pub bring_up: bool,
    /// Before configuring anything, measure the load time of every image of a plan that
    /// loads while it plays (`0x1A3A`, [`Link::image_load_us`]) and refuse the plan with
    /// [`SendError::Loads`] when a load does not fit ([`super::loads`]). Skipped when the
    /// link cannot measure.
    pub check_loads: bool,
}

impl SendOptions {
    /// TI's style: bulk LUT, two-entry image swap, warnings refused, 100 polls 10 ms apart.
    pub const fn ti() -> Self {
        Self {
            lut_style: LutStyle::Bulk,
            ti_image_swap: true,
            allow_warnings: false,
            max_polls: 100,
            poll_interval_ms: 10,
            bring_up: false,
            check_loads: false,
        }
    }

    /// [`SendOptions::ti`] with TI's SDK bring-up ([`SendOptions::bring_up`]) and the
    /// image-load check ([`SendOptions::check_loads`]).
    pub const fn ti_sdk() -> Self {
        Self { bring_up: true, check_loads: true, ..Self::ti() }
    }
}

impl Default for SendOptions {
    fn default() -> Self {
        Self::ti()
    }
}

/// Anything a plan can be sent over.
pub trait Link {
    /// Failure of one exchange.
    type Error;
    /// Sends one write message.
    fn send(&mut self, msg: &Message) -> Result<(), Self::Error>;
    /// Reads the validation status byte (`0x1A1A` read).
    fn validation_status(&mut self) -> Result<ValidationStatus, Self::Error>;
    /// Waits.
    fn delay_ms(&mut self, ms: u32);
    /// Checks, without sending, that `msg` can be sent (e.g. it has an I2C sub-address).
    fn check(&mut self, msg: &Message) -> Result<(), Self::Error> {
        let _ = msg;
        Ok(())
    }
    /// Reads the hardware status byte (`0x1A0A`); `None` when the link cannot (default).
    fn hardware_status(&mut self) -> Result<Option<HardwareStatus>, Self::Error> {
        Ok(None)
    }
    /// Reads hardware, system and main status (TI's `DLPC350_GetStatus`); by default only
    /// the hardware status ([`Link::hardware_status`]).
    fn status(&mut self) -> Result<Option<DeviceStatus>, Self::Error> {
        Ok(self.hardware_status()?.map(|hardware| DeviceStatus {
            hardware,
            system: None,
            main: None,
        }))
    }
    /// Measures how long flash image `image` takes to load (µs): `0x1A3A` written with
    /// (image, 1), then read. `None` when the link cannot (default).
    fn image_load_us(&mut self, image: u8) -> Result<Option<u32>, Self::Error> {
        let _ = image;
        Ok(None)
    }
}

/// The three status bytes of the DLPC350.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DeviceStatus {
    /// Hardware status (`0x1A0A`).
    pub hardware: HardwareStatus,
    /// System status (`0x1A0B`), if read.
    pub system: Option<SystemStatus>,
    /// Main status (`0x1A0C`), if read.
    pub main: Option<MainStatus>,
}

impl DeviceStatus {
    /// True when a bit reports a fault: sequencer abort or error, DMD or swap error in the
    /// hardware status, or a failed internal memory test in the system status.
    pub fn is_fault(&self) -> bool {
        let h = self.hardware;
        h.sequencer_abort()
            || h.sequencer_error()
            || h.dmd_error()
            || h.swap_error()
            || self.system.is_some_and(|s| !s.memory_test_ok())
    }
}

impl<T: Transport> Link for Device<T> {
    type Error = DeviceError<T::Error>;
    fn send(&mut self, msg: &Message) -> Result<(), Self::Error> {
        Device::send(self, msg).map(|_| ())
    }
    fn validation_status(&mut self) -> Result<ValidationStatus, Self::Error> {
        self.read(&GetValidationStatus)
    }
    fn hardware_status(&mut self) -> Result<Option<HardwareStatus>, Self::Error> {
        self.read(&GetHardwareStatus).map(Some)
    }
    fn status(&mut self) -> Result<Option<DeviceStatus>, Self::Error> {
        Ok(Some(DeviceStatus {
            hardware: self.read(&GetHardwareStatus)?,
            system: Some(self.read(&GetSystemStatus)?),
            main: Some(self.read(&GetMainStatus)?),
        }))
    }
    fn image_load_us(&mut self, image: u8) -> Result<Option<u32>, Self::Error> {
        Device::send(self, &ImageLoadTiming { start: image, count: 1 }.into())?;
        Ok(Some(load_ticks_to_us(self.read(&GetImageLoadTime)?.0)))
    }
    fn delay_ms(&mut self, ms: u32) {
        Device::delay_ms(self, ms)
    }
}

/// Why a plan was not (completely) sent.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SendError<E> {
    /// The offline validator refused the plan; nothing was sent. [`validate`] gives every
    /// reason; `first` is the first one.
    #[error("sequence refused before sending (validate status 0x{:02x}){}", status.0,
        DisplayFirst(first))]
    Refused {
        /// The status byte the device would report.
        status: ValidationStatus,
        /// The first reason.
        first: Option<Finding>,
    },
    /// A message could not be built (a limit of the command); nothing or part was sent.
    #[error(transparent)]
    Protocol(#[from] fringe_protocol::Error),
    /// The link failed.
    #[error("link failed: {0}")]
    Link(E),
    /// The device's validation reported errors; the sequence was not started.
    #[error("device validation failed with status 0x{:02x}", .0.0)]
    DeviceRejected(ValidationStatus),
    /// A status read during bring-up reports a fault.
    #[error(
        "hardware status 0x{:02x} after {after}: {}{}{}{}(hardware bits: 2 DMD error, 3 swap \
         error, 6 sequencer abort, 7 sequencer error; system bit 0 memory test passed)",
        .status.0,
        if .status.sequencer_abort() { "sequencer aborted; " } else { "" },
        if .status.sequencer_error() { "sequencer error; " } else { "" },
        if .status.dmd_error() || .status.swap_error() { "DMD or swap error; " } else { "" },
        if .system.is_some_and(|s| !s.memory_test_ok()) { "internal memory test failed; " } else { "" }
    )]
    DeviceFault {
        /// The hardware status byte.
        status: HardwareStatus,
        /// The system status byte, if read.
        system: Option<SystemStatus>,
        /// The step it was read after ("display mode", "trigger outputs", "validation",
        /// "start").
        after: &'static str,
    },
    /// The measured image loads cannot keep up with the plan's timing; nothing was
    /// configured (only power normal, stop and the measurements were sent).
    #[error(transparent)]
    Loads(LoadError),
    /// Validation kept running.
    #[error("device validation still running after {0} status reads")]
    ValidationTimeout(u32),
}

/// One step of sending a plan: a message, or a point where the bring-up reads the status
/// or measures image loads.
// A step lives only while it is handed to the emitter; boxing the message would need alloc.
#[allow(clippy::large_enum_variant)]
enum Step {
    /// Send this message.
    Send(Message),
    /// Read the status (bring-up); the name of the step just done.
    Status(&'static str),
    /// Measure the image loads and check them ([`SendOptions::check_loads`]).
    Loads,
}

/// Calls `emit` with every setup message of `plan` in send order (everything before the
/// validate command; order in the module docs).
pub fn setup_messages<const N: usize, const I: usize, E>(
    plan: &SequencePlan<N, I>,
    opts: &SendOptions,
    mut emit: impl FnMut(Message) -> Result<(), E>,
) -> Result<(), SendError<E>> {
    setup_steps(plan, opts, |step| match step {
        Step::Send(m) => emit(m).map_err(SendError::Link),
        Step::Status(_) | Step::Loads => Ok(()),
    })
}

/// The setup steps of `plan` in send order (module docs).
fn setup_steps<const N: usize, const I: usize, E>(
    plan: &SequencePlan<N, I>,
    opts: &SendOptions,
    mut emit: impl FnMut(Step) -> Result<(), SendError<E>>,
) -> Result<(), SendError<E>> {
    let steps = plan.steps();
    let entries = steps.len() as u32;
    let flash = plan.source == PatternSource::Flash;
    let images = plan.images();
    let image_count = if flash { images.len().max(1) as u32 } else { 1 };
    // Built before the first message, so that a plan the command cannot carry sends nothing.
    let var_exp_config = if plan.is_var_exp() {
        Some(VarExpConfig::new(entries, u32::from(plan.patterns), image_count, plan.repeat)?)
    } else {
        None
    };

    if opts.bring_up {
        emit(Step::Send(PowerControl::Normal.into()))?;
    }
    emit(Step::Send(PatternDisplay::Stop.into()))?;
    if opts.check_loads {
        emit(Step::Loads)?;
    }
    emit(Step::Send(DisplayMode::Pattern.into()))?;
    if opts.bring_up {
        emit(Step::Status("display mode"))?;
    }
    emit(Step::Send(plan.source.into()))?;
    if opts.bring_up {
        let (rising, falling) = plan.trig_out1.unwrap_or((NO_DELAY, NO_DELAY));
        emit(Step::Send(TrigOut1::new(false, rising, falling)?.into()))?;
        emit(Step::Send(TrigOut2 { invert: false, rising: NO_DELAY }.into()))?;
        emit(Step::Status("trigger outputs"))?;
        emit(Step::Send(LedEnable::SEQUENCER.into()))?;
    }
    if plan.is_var_exp() {
        emit(Step::Send(plan.trigger_mode.into()))?;
    } else {
        emit(Step::Send(
            PatternConfig::new(entries, plan.repeat, u32::from(plan.patterns), image_count)?.into(),
        ))?;
        emit(Step::Send(plan.trigger_mode.into()))?;
        emit(Step::Send(ExposurePeriod::new(plan.exposure_us, plan.period_us)?.into()))?;
    }
    if let Some((rising, falling)) = plan.trig_out1.filter(|_| !opts.bring_up) {
        emit(Step::Send(TrigOut1::new(false, rising, falling)?.into()))?;
    }
    if flash && !images.is_empty() {
        let mut lut = [0u8; 256];
        let n = images.len().min(lut.len());
        lut[..n].copy_from_slice(&images[..n]);
        if n == 2 && opts.ti_image_swap {
            lut.swap(0, 1);
        }
        emit(Step::Send(MailboxControl::ImageLut.into()))?;
        if plan.is_var_exp() {
            emit(Step::Send(VarExpLutOffset::new(0)?.into()))?;
        } else {
            emit(Step::Send(MailboxAddress::new(0)?.into()))?;
        }
        emit(Step::Send(MailboxData::new(&lut[..n])?.into()))?;
        emit(Step::Send(MailboxControl::Close.into()))?;
    }
    if plan.is_var_exp() {
        emit(Step::Send(MailboxControl::VarExpLut.into()))?;
        for (i, s) in steps.iter().enumerate() {
            emit(Step::Send(VarExpLutOffset::new(i as u32)?.into()))?;
            emit(Step::Send(VarExpLutData::new(s.entry, s.exposure_us, s.period_us)?.into()))?;
        }
    } else {
        emit(Step::Send(MailboxControl::PatternLut.into()))?;
        match opts.lut_style {
            LutStyle::Bulk => {
                // PatternConfig::new above refused more than 128 entries.
                let list: heapless::Vec<PatternLutEntry, 128> =
                    steps.iter().take(128).map(|s| s.entry).collect();
                emit(Step::Send(MailboxAddress::new(0)?.into()))?;
                emit(Step::Send(MailboxData::patterns(&list)?.into()))?;
            }
            LutStyle::PerEntry => {
                for (i, s) in steps.iter().enumerate() {
                    emit(Step::Send(MailboxAddress::new(i as u32)?.into()))?;
                    emit(Step::Send(MailboxData::patterns(&[s.entry])?.into()))?;
                }
            }
        }
    }
    emit(Step::Send(MailboxControl::Close.into()))?;
    if let Some(config) = var_exp_config {
        // After both LUTs, as TI's SDK sends it (module docs).
        emit(Step::Send(config.into()))?;
    }
    Ok(())
}

/// What [`run`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Sent {
    /// The device's validation status byte.
    pub status: ValidationStatus,
    /// The tightest image-load swap, when loads were measured and the plan loads while it
    /// plays ([`super::loads::check_loads`]).
    pub tightest: Option<Swap>,
    /// True when the image loads were measured on the device.
    pub loads_measured: bool,
}

/// Validates `plan` offline, sends it, lets the device validate it (polling until done) and
/// starts it. Refuses before the first byte when the offline validator reports an error (or a
/// warning, unless [`SendOptions::allow_warnings`]). Returns the device's status byte.
pub fn execute<L: Link, const N: usize, const I: usize>(
    link: &mut L,
    plan: &SequencePlan<N, I>,
    opts: &SendOptions,
) -> Result<ValidationStatus, SendError<L::Error>> {
    run(link, plan, opts).map(|s| s.status)
}

/// [`execute`], also reporting the image-load check ([`Sent`]).
pub fn run<L: Link, const N: usize, const I: usize>(
    link: &mut L,
    plan: &SequencePlan<N, I>,
    opts: &SendOptions,
) -> Result<Sent, SendError<L::Error>> {
    let offline = validate(plan);
    if !offline.is_ok() || (!opts.allow_warnings && !offline.is_clean()) {
        return Err(SendError::Refused {
            status: offline.status,
            first: offline.findings.first().copied(),
        });
    }
    // Build and check every message before sending the first, so a construction error or a
    // message the link cannot carry sends nothing.
    setup_messages(plan, opts, |m| link.check(&m))?;
    for m in [ValidateSequence.into(), PatternDisplay::Start.into()] {
        link.check(&m).map_err(SendError::Link)?;
    }
    let mut tightest = None;
    let mut loads_measured = false;
    setup_steps(plan, opts, |step| match step {
        Step::Send(m) => link.send(&m).map_err(SendError::Link),
        Step::Status(after) => check_status(link, after),
        Step::Loads => {
            if let Some(t) = measure_and_check(link, plan)? {
                loads_measured = true;
                tightest = t;
            }
            Ok(())
        }
    })?;
    link.send(&ValidateSequence.into()).map_err(SendError::Link)?;
    let mut polls = 0;
    let status = loop {
        let s = link.validation_status().map_err(SendError::Link)?;
        polls += 1;
        if !s.busy() {
            break s;
        }
        if polls >= opts.max_polls {
            return Err(SendError::ValidationTimeout(polls));
        }
        link.delay_ms(opts.poll_interval_ms);
    };
    if !status.is_ok() {
        return Err(SendError::DeviceRejected(status));
    }
    if opts.bring_up {
        check_status(link, "validation")?;
    }
    link.send(&PatternDisplay::Start.into()).map_err(SendError::Link)?;
    if opts.bring_up {
        check_status(link, "start")?;
    }
    Ok(Sent { status, tightest, loads_measured })
}

/// Measures the load time of every flash image of `plan` (each once) with
/// [`Link::image_load_us`]; calls `f(image, µs)` for each. Returns `false` (having measured
/// nothing more) when the link cannot measure.
pub fn measure_loads<L: Link, const N: usize, const I: usize>(
    link: &mut L,
    plan: &SequencePlan<N, I>,
    mut f: impl FnMut(u8, u32),
) -> Result<bool, L::Error> {
    let mut done = [false; 256];
    for &image in plan.images() {
        if core::mem::replace(&mut done[usize::from(image)], true) {
            continue;
        }
        match link.image_load_us(image)? {
            Some(us) => f(image, us),
            None => return Ok(false),
        }
    }
    Ok(true)
}

/// Measures the loads of a plan that loads while it plays and checks them: `Ok(None)` when
/// nothing was measured (no loads needed, or the link cannot measure), else the tightest swap.
fn measure_and_check<L: Link, const N: usize, const I: usize>(
    link: &mut L,
    plan: &SequencePlan<N, I>,
) -> Result<Option<Option<Swap>>, SendError<L::Error>> {
    if !needs_loads(plan) {
        return Ok(None);
    }
    let mut load = [0u32; 256];
    if !measure_loads(link, plan, |image, us| load[usize::from(image)] = us)
        .map_err(SendError::Link)?
    {
        return Ok(None);
    }
    check_loads(plan, |image| load[usize::from(image)]).map(Some).map_err(SendError::Loads)
}

/// Reads the status (as TI's SDK does after each step) and turns sequencer-abort,
/// sequencer-error, DMD-error, swap-error and memory-test bits into an error.
fn check_status<L: Link>(link: &mut L, after: &'static str) -> Result<(), SendError<L::Error>> {
    match link.status().map_err(SendError::Link)? {
        Some(s) if s.is_fault() => {
            Err(SendError::DeviceFault { status: s.hardware, system: s.system, after })
        }
        _ => Ok(()),
    }
}

//! Sending a plan: the messages in the order of PROTOCOL.md §3.5, validation and start.
//!
//! Order (fixed exposure): stop (`0x1A24` = 0) → display mode pattern (`0x1A1B` = 1) → data
//! source (`0x1A22`) → pattern config (`0x1A31`) → trigger mode (`0x1A23`) → exposure/period
//! (`0x1A29`) → [TRIG_OUT_1 delays (`0x1A1D`) when camera-planned] → image LUT (mailbox 1:
//! open, offset 0, data, close) → pattern LUT (mailbox 2: open, offset(s), data, close) →
//! validate (`0x1A1A` write, then read until bit 7 clears) → start (`0x1A24` = 2).
//!
//! Variable exposure (trigger modes 3/4): var-exp config (`0x1A40`) replaces the pattern
//! config and there is no global exposure; the image LUT goes through mailbox 1 positioned
//! with `0x1A3F`; each pattern entry is `0x1A3F` offset + `0x1A3E` data inside mailbox 3.
//!
//! The image LUT is sent in display order except for TI's quirk (S1 `SendImageLut` and the S2
//! firmware builder): a LUT of exactly two entries goes out reversed (`06 05` for images
//! `[5, 6]`, transcript `ti_dlpc350_api-seq_1bit_32pat`). TI's code is the vendor's reference
//! for the device, so [`SendOptions::ti_image_swap`] is on by default.
//!
//! [`execute`] runs the whole thing over any [`Link`] (USB HID [`Device`] or
//! [`crate::i2c::I2cDlpc350`]) after refusing plans the offline validator rejects.

use fringe_protocol::command::display::DisplayMode;
use fringe_protocol::command::led::LedEnable;
use fringe_protocol::command::pattern::{
    ExposurePeriod, GetValidationStatus, MailboxAddress, MailboxControl, MailboxData,
    PatternConfig, PatternDisplay, PatternSource, TrigOut1, TrigOut2, ValidateSequence,
};
use fringe_protocol::command::system::{GetHardwareStatus, HardwareStatus, PowerControl};
use fringe_protocol::command::varexp::{VarExpConfig, VarExpLutData, VarExpLutOffset};
use fringe_protocol::lut::{PatternLutEntry, ValidationStatus};
use fringe_protocol::{Device, DeviceError, Message, Transport};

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
    /// abort/error or DMD/swap-error bits become [`SendError::DeviceFault`]. Off in [`SendOptions::ti`] (TI's API sends none of these, as its recordings show).
    pub bring_up: bool,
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
        }
    }

    /// [`SendOptions::ti`] with TI's SDK bring-up ([`SendOptions::bring_up`]).
    pub const fn ti_sdk() -> Self {
        Self { bring_up: true, ..Self::ti() }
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
    /// The hardware status read after validation or start reports a fault.
    #[error(
        "hardware status 0x{:02x} after {after}: {}{}{}(bits: 2 DMD error, 3 swap error, 6 sequencer abort, 7 sequencer error)",
        .status.0,
        if .status.sequencer_abort() { "sequencer aborted; " } else { "" },
        if .status.sequencer_error() { "sequencer error; " } else { "" },
        if .status.dmd_error() || .status.swap_error() { "DMD or swap error; " } else { "" }
    )]
    DeviceFault {
        /// The status byte.
        status: HardwareStatus,
        /// The step it was read after ("validation", "start").
        after: &'static str,
    },
    /// Validation kept running.
    #[error("device validation still running after {0} status reads")]
    ValidationTimeout(u32),
}

/// Calls `emit` with every setup message of `plan` in send order (everything before the
/// validate command).
pub fn setup_messages<const N: usize, const I: usize, E>(
    plan: &SequencePlan<N, I>,
    opts: &SendOptions,
    mut emit: impl FnMut(Message) -> Result<(), E>,
) -> Result<(), SendError<E>> {
    let mut out = |m: Message| emit(m).map_err(SendError::Link);
    let steps = plan.steps();
    let entries = steps.len() as u32;
    let flash = plan.source == PatternSource::Flash;
    let images = plan.images();
    let image_count = if flash { images.len().max(1) as u32 } else { 1 };

    out(PatternDisplay::Stop.into())?;
    if opts.bring_up {
        out(PowerControl::Normal.into())?;
    }
    out(DisplayMode::Pattern.into())?;
    if opts.bring_up {
        let (rising, falling) = plan.trig_out1.unwrap_or((NO_DELAY, NO_DELAY));
        out(TrigOut1::new(false, rising, falling)?.into())?;
        out(TrigOut2 { invert: false, rising: NO_DELAY }.into())?;
        out(LedEnable::SEQUENCER.into())?;
    }
    out(plan.source.into())?;
    if plan.is_var_exp() {
        out(VarExpConfig::new(entries, u32::from(plan.patterns), image_count, plan.repeat)?.into())?;
        out(plan.trigger_mode.into())?;
    } else {
        out(
            PatternConfig::new(entries, plan.repeat, u32::from(plan.patterns), image_count)?.into()
        )?;
        out(plan.trigger_mode.into())?;
        out(ExposurePeriod::new(plan.exposure_us, plan.period_us)?.into())?;
    }
    if let Some((rising, falling)) = plan.trig_out1.filter(|_| !opts.bring_up) {
        out(TrigOut1::new(false, rising, falling)?.into())?;
    }
    if flash && !images.is_empty() {
        let mut lut = [0u8; 256];
        let n = images.len().min(lut.len());
        lut[..n].copy_from_slice(&images[..n]);
        if n == 2 && opts.ti_image_swap {
            lut.swap(0, 1);
        }
        out(MailboxControl::ImageLut.into())?;
        if plan.is_var_exp() {
            out(VarExpLutOffset::new(0)?.into())?;
        } else {
            out(MailboxAddress::new(0)?.into())?;
        }
        out(MailboxData::new(&lut[..n])?.into())?;
        out(MailboxControl::Close.into())?;
    }
    if plan.is_var_exp() {
        out(MailboxControl::VarExpLut.into())?;
        for (i, s) in steps.iter().enumerate() {
            out(VarExpLutOffset::new(i as u32)?.into())?;
            out(VarExpLutData::new(s.entry, s.exposure_us, s.period_us)?.into())?;
        }
    } else {
        out(MailboxControl::PatternLut.into())?;
        match opts.lut_style {
            LutStyle::Bulk => {
                // PatternConfig::new above refused more than 128 entries.
                let list: heapless::Vec<PatternLutEntry, 128> =
                    steps.iter().take(128).map(|s| s.entry).collect();
                out(MailboxAddress::new(0)?.into())?;
                out(MailboxData::patterns(&list)?.into())?;
            }
            LutStyle::PerEntry => {
                for (i, s) in steps.iter().enumerate() {
                    out(MailboxAddress::new(i as u32)?.into())?;
                    out(MailboxData::patterns(&[s.entry])?.into())?;
                }
            }
        }
    }
    out(MailboxControl::Close.into())?;
    Ok(())
}

/// Validates `plan` offline, sends it, lets the device validate it (polling until done) and
/// starts it. Refuses before the first byte when the offline validator reports an error (or a
/// warning, unless [`SendOptions::allow_warnings`]). Returns the device's status byte.
pub fn execute<L: Link, const N: usize, const I: usize>(
    link: &mut L,
    plan: &SequencePlan<N, I>,
    opts: &SendOptions,
) -> Result<ValidationStatus, SendError<L::Error>> {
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
    setup_messages(plan, opts, |m| link.send(&m))?;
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
        check_hardware(link, "validation")?;
    }
    link.send(&PatternDisplay::Start.into()).map_err(SendError::Link)?;
    if opts.bring_up {
        check_hardware(link, "start")?;
    }
    Ok(status)
}

/// Reads the hardware status (as TI's SDK does after each step) and turns sequencer-abort,
/// sequencer-error, DMD-error and swap-error bits into an error.
fn check_hardware<L: Link>(link: &mut L, after: &'static str) -> Result<(), SendError<L::Error>> {
    match link.hardware_status().map_err(SendError::Link)? {
        Some(s)
            if s.sequencer_abort() || s.sequencer_error() || s.dmd_error() || s.swap_error() =>
        {
            Err(SendError::DeviceFault { status: s, after })
        }
        _ => Ok(()),
    }
}

//! The emulator's command handling, one module per command family of
//! `fringe_protocol::command` (bootloader, display, led, pattern, system, varexp).
//!
//! Each family's `handle` returns `None` for a message of another family, else the
//! command's outcome: reply data for a read, nothing for an accepted write, or the typed
//! [`Nack`] that the emulator records and answers with the NACK flag.

pub(super) mod bootloader;
mod display;
mod led;
mod pattern;
mod system;
mod varexp;

use fringe_protocol::command::message::ReplyData;
use fringe_protocol::prelude::*;

use super::nack::Nack;
use super::state::{AppState, Sequencer};
use super::{Emulator, Mode};

/// Outcome of one command: `Ok(Some)` reply data, `Ok(None)` ACK, `Err` NACK.
pub(super) type Outcome = Result<Option<ReplyData>, Nack>;

/// An accepted message: its reply data, and a loss the device accepted silently.
#[derive(Debug, Default)]
pub(super) struct Accepted {
    /// Reply data of a read.
    pub data: Option<ReplyData>,
    /// Recorded but not refused (download bytes beyond the announced size).
    pub dropped: Option<Nack>,
}

impl From<Option<ReplyData>> for Accepted {
    fn from(data: Option<ReplyData>) -> Self {
        Accepted { data, dropped: None }
    }
}

/// Executes one decoded message in the device's current mode.
pub(super) fn handle(emu: &mut Emulator, msg: &Message) -> Result<Accepted, Nack> {
    let code = msg.code();
    let is_bootloader = code < 0x0100 || code == EnterProgrammingMode::CODE;
    match emu.mode {
        Mode::Bootloader if !is_bootloader => {
            Err(Nack::ApplicationCommandInProgrammingMode { code })
        }
        Mode::Bootloader => bootloader::handle(emu, msg),
        Mode::Application if is_bootloader && code != EnterProgrammingMode::CODE => {
            Err(Nack::BootloaderCommandInApplicationMode { code })
        }
        Mode::Application => application(emu, msg).map(Accepted::from),
    }
}

/// An application-mode message: standby rule, then the family that owns the command.
fn application(emu: &mut Emulator, msg: &Message) -> Outcome {
    let code = msg.code();
    let read = msg.direction() == Direction::Read;
    if emu.app.power == PowerControl::Standby
        && !read
        && !matches!(msg, Message::PowerControl(_) | Message::SoftwareReset(_))
    {
        return Err(Nack::Standby { code });
    }
    if let Message::EnterProgrammingMode(_) = msg {
        return bootloader::enter(emu);
    }
    system::handle(emu, msg)
        .or_else(|| display::handle(emu, msg))
        .or_else(|| led::handle(&mut emu.app, msg))
        .or_else(|| pattern::handle(emu, msg))
        .or_else(|| varexp::handle(emu, msg))
        .unwrap_or(Err(Nack::NotApplicationCommand { code }))
}

/// A sequence configuration write: [`config_change`], then `apply` to the stored state.
fn configure(emu: &mut Emulator, code: u16, apply: impl FnOnce(&mut AppState)) -> Outcome {
    config_change(emu, code)?;
    apply(&mut emu.app);
    Ok(None)
}

/// The rule for every sequence configuration write: refused unless the sequencer is stopped;
/// an accepted change invalidates the last validation.
fn config_change(emu: &mut Emulator, code: u16) -> Result<(), Nack> {
    let s = &mut emu.app;
    if s.sequencer != Sequencer::Stopped {
        return Err(Nack::SequenceNotStopped { code, sequencer: s.sequencer });
    }
    s.validation = None;
    s.validation_polls_left = 0;
    Ok(())
}

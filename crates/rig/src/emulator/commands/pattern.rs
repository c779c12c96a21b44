//! Pattern family: sequencer start/pause/stop, pattern source and trigger mode, exposure,
//! the fixed-exposure LUT configuration and mailbox, validation, and the trigger ports.
//!
//! Every configuration write is refused unless the sequencer is stopped and clears the last
//! validation; start needs pattern mode and a validation without error bits since then.

use fringe_protocol::command::message::ReplyData;
use fringe_protocol::lut::{
    MAX_IMAGE_LUT_ENTRIES, MAX_PATTERN_LUT_ENTRIES, MAX_VAR_EXP_IMAGE_ENTRIES,
};
use fringe_protocol::prelude::*;

use super::{Outcome, config_change, configure};
use crate::emulator::nack::Nack;
use crate::emulator::state::{AppState, Mailbox, Sequencer};
use crate::emulator::{Emulator, VALIDATION_POLLS, validate};

/// A pattern-family message, `None` for another family's.
pub(super) fn handle(emu: &mut Emulator, msg: &Message) -> Option<Outcome> {
    let code = msg.code();
    Some(match msg {
        Message::PatternDisplay(action) => display(&mut emu.app, code, *action),
        Message::PatternSource(v) => configure(emu, code, |s| s.pattern_source = *v),
        Message::TriggerMode(v) => configure(emu, code, |s| s.trigger_mode = *v),
        Message::ExposurePeriod(v) => configure(emu, code, |s| s.exposure = *v),
        Message::PatternConfig(v) => configure(emu, code, |s| s.pattern_config = *v),
        Message::MailboxControl(v) => configure(emu, code, |s| {
            s.mailbox = match v {
                MailboxControl::Close => Mailbox::Closed,
                MailboxControl::ImageLut => Mailbox::ImageLut,
                MailboxControl::PatternLut => Mailbox::PatternLut,
                MailboxControl::VarExpLut => Mailbox::VarExpLut,
            };
            s.mailbox_offset = 0;
        }),
        Message::MailboxAddress(v) => {
            configure(emu, code, |s| s.mailbox_offset = v.offset() as usize)
        }
        Message::MailboxData(d) => {
            config_change(emu, code).and_then(|()| mailbox_write(&mut emu.app, code, d.as_bytes()))
        }
        Message::ValidateSequence(_) => start_validation(emu, code),
        Message::InvertData(v) => configure(emu, code, |s| s.invert_data = v.0),
        Message::TrigOut1(v) => configure(emu, code, |s| s.trig_out1 = *v),
        Message::TrigOut2(v) => configure(emu, code, |s| s.trig_out2 = *v),
        Message::TrigIn1Delay(v) => configure(emu, code, |s| s.trig_in1_delay = *v),
        Message::TrigIn2Polarity(v) => configure(emu, code, |s| s.trig_in2 = *v),
        Message::GetMailboxData(_) => mailbox_read(&emu.app, code),
        Message::GetValidationStatus(_) => validation_status(&mut emu.app, code),
        _ => return read(&emu.app, msg).map(|d| Ok(Some(d))),
    })
}

/// `0x1A24`: stop, pause (only a running sequence), start (pattern mode, validated).
fn display(s: &mut AppState, code: u16, action: PatternDisplay) -> Outcome {
    match action {
        PatternDisplay::Stop => s.sequencer = Sequencer::Stopped,
        PatternDisplay::Pause => {
            if s.sequencer == Sequencer::Running {
                s.sequencer = Sequencer::Paused;
            }
        }
        PatternDisplay::Start => {
            if s.display_mode != DisplayMode::Pattern {
                return Err(Nack::StartInVideoMode { code });
            }
            if s.sequencer == Sequencer::Stopped {
                // A validation still running has finished by now.
                s.validation_polls_left = 0;
                match s.validation {
                    Some(v) if v.0 & ValidationStatus::ERRORS == 0 => {}
                    Some(v) => {
                        let errors = v.0 & ValidationStatus::ERRORS;
                        return Err(Nack::StartFailedValidation { code, status: v.0, errors });
                    }
                    None => return Err(Nack::StartNotValidated { code }),
                }
            }
            s.sequencer = Sequencer::Running;
        }
    }
    Ok(None)
}

/// `0x1A1A`: validates the stored sequence; status reads report busy for
/// [`VALIDATION_POLLS`] polls.
fn start_validation(emu: &mut Emulator, code: u16) -> Outcome {
    let sequencer = emu.app.sequencer;
    if sequencer != Sequencer::Stopped {
        return Err(Nack::ValidateWhileRunning { code, sequencer });
    }
    let v = validate::validate(&emu.app, emu.images_in_flash());
    emu.app.validation = Some(v);
    emu.app.validation_polls_left = VALIDATION_POLLS;
    Ok(None)
}

/// `0x1A1A` read: busy while polls are left, then the validation's bits.
fn validation_status(s: &mut AppState, code: u16) -> Outcome {
    let v = match s.validation {
        None => return Err(Nack::NoValidation { code }),
        Some(_) if s.validation_polls_left > 0 => {
            s.validation_polls_left -= 1;
            ValidationStatus(ValidationStatus::BUSY)
        }
        Some(v) => v,
    };
    Ok(Some(ReplyData::GetValidationStatus(v)))
}

/// `0x1A34` write: entries of the open LUT from the mailbox offset, which advances.
fn mailbox_write(s: &mut AppState, code: u16, bytes: &[u8]) -> Outcome {
    match s.mailbox {
        Mailbox::Closed => return Err(Nack::MailboxClosed { code }),
        Mailbox::ImageLut => write_images(s, code, bytes)?,
        Mailbox::PatternLut => write_patterns(s, code, bytes)?,
        Mailbox::VarExpLut => return Err(Nack::VarExpLutThroughMailbox { code }),
    }
    Ok(None)
}

/// Image-LUT bytes, one flash image index each (64 entries, 256 in var-exp trigger modes).
fn write_images(s: &mut AppState, code: u16, bytes: &[u8]) -> Result<(), Nack> {
    let offset = s.mailbox_offset;
    let max =
        if s.trigger_mode.is_var_exp() { MAX_VAR_EXP_IMAGE_ENTRIES } else { MAX_IMAGE_LUT_ENTRIES };
    let end = offset + bytes.len();
    if end > max {
        return Err(Nack::ImageLutOverflow { code, offset, entries: bytes.len(), max });
    }
    if s.image_lut.len() < end {
        s.image_lut.resize(end, 0);
    }
    s.image_lut[offset..end].copy_from_slice(bytes);
    s.mailbox_offset = end;
    Ok(())
}

/// Pattern-LUT bytes, 3 per entry (128 entries); nothing is stored when one entry is bad.
fn write_patterns(s: &mut AppState, code: u16, bytes: &[u8]) -> Result<(), Nack> {
    if !bytes.len().is_multiple_of(3) {
        return Err(Nack::PatternLutPartialEntry { code, bytes: bytes.len() });
    }
    let (offset, n) = (s.mailbox_offset, bytes.len() / 3);
    let max = MAX_PATTERN_LUT_ENTRIES;
    if offset + n > max {
        return Err(Nack::PatternLutOverflow { code, offset, entries: n, max });
    }
    let entries =
        bytes
            .chunks(3)
            .enumerate()
            .map(|(index, c)| {
                PatternLutEntry::from_bytes([c[0], c[1], c[2]])
                    .map_err(|error| Nack::PatternLutEntry { code, index, error })
            })
            .collect::<Result<Vec<_>, _>>()?;
    if s.pattern_lut.len() < offset + n {
        s.pattern_lut.resize(offset + n, entries[0]);
    }
    s.pattern_lut[offset..offset + n].copy_from_slice(&entries);
    s.mailbox_offset = offset + n;
    Ok(())
}

/// `0x1A34` read: the open LUT's entries from the mailbox offset.
fn mailbox_read(s: &AppState, code: u16) -> Outcome {
    let (bytes, entries): (Vec<u8>, usize) = match s.mailbox {
        Mailbox::Closed => return Err(Nack::MailboxClosed { code }),
        Mailbox::ImageLut => {
            (s.image_lut.iter().skip(s.mailbox_offset).copied().collect(), s.image_lut.len())
        }
        Mailbox::PatternLut => {
            let bytes =
                s.pattern_lut.iter().skip(s.mailbox_offset).flat_map(|e| e.to_bytes()).collect();
            (bytes, s.pattern_lut.len())
        }
        Mailbox::VarExpLut => return Err(Nack::VarExpLutThroughMailbox { code }),
    };
    let offset = s.mailbox_offset;
    let data =
        MailboxData::new(&bytes).map_err(|_| Nack::MailboxEmpty { code, offset, entries })?;
    Ok(Some(ReplyData::GetMailboxData(data)))
}

/// The family's register reads.
fn read(s: &AppState, msg: &Message) -> Option<ReplyData> {
    Some(match msg {
        Message::GetPatternDisplay(_) => ReplyData::GetPatternDisplay(match s.sequencer {
            Sequencer::Stopped => PatternDisplay::Stop,
            Sequencer::Paused => PatternDisplay::Pause,
            Sequencer::Running => PatternDisplay::Start,
        }),
        Message::GetPatternSource(_) => ReplyData::GetPatternSource(s.pattern_source),
        Message::GetTriggerMode(_) => ReplyData::GetTriggerMode(s.trigger_mode),
        Message::GetExposurePeriod(_) => ReplyData::GetExposurePeriod(s.exposure),
        Message::GetPatternConfig(_) => ReplyData::GetPatternConfig(s.pattern_config),
        Message::GetTrigOut1(_) => ReplyData::GetTrigOut1(s.trig_out1),
        Message::GetTrigOut2(_) => ReplyData::GetTrigOut2(s.trig_out2),
        Message::GetTrigIn1Delay(_) => ReplyData::GetTrigIn1Delay(s.trig_in1_delay),
        Message::GetTrigIn2Polarity(_) => ReplyData::GetTrigIn2Polarity(s.trig_in2),
        _ => return None,
    })
}

//! System family: power, reset, buffer freeze, DMD park, gamma, and the status, version,
//! firmware-tag and image-count reads.

use fringe_protocol::command::message::ReplyData;
use fringe_protocol::prelude::*;

use super::Outcome;
use crate::emulator::nack::Nack;
use crate::emulator::state::Sequencer;
use crate::emulator::{Emulator, Mode};

/// The firmware revisions the emulator reports (`0x0205`).
const VERSION: Version = Version {
    application: Revision::new(4, 4, 0),
    api: Revision::new(2, 1, 0),
    sw_config: Revision::new(3, 0, 0),
    seq_config: Revision::new(1, 0, 0),
};

/// A system-family message, `None` for another family's.
pub(super) fn handle(emu: &mut Emulator, msg: &Message) -> Option<Outcome> {
    let code = msg.code();
    let s = &mut emu.app;
    let reply = match msg {
        Message::PowerControl(p) => {
            if *p == PowerControl::Standby {
                s.sequencer = Sequencer::Stopped;
            }
            s.power = *p;
            None
        }
        Message::SoftwareReset(_) => {
            emu.reboot(Mode::Application);
            None
        }
        Message::BufferFreeze(BufferFreeze(b)) => {
            s.buffer_frozen = *b;
            None
        }
        Message::DmdPark(DmdPark(b)) => {
            s.dmd_parked = *b;
            None
        }
        Message::GammaCorrection(g) => {
            s.gamma = g.enable;
            None
        }
        Message::MemoryWrite(_) | Message::MemoryRead(_) => {
            return Some(Err(Nack::NotModelled { code, command: msg.name() }));
        }
        _ => return read(emu, msg).map(|d| Ok(Some(d))),
    };
    Some(Ok(reply))
}

/// The family's reads (none of them can be refused).
fn read(emu: &Emulator, msg: &Message) -> Option<ReplyData> {
    let s = &emu.app;
    Some(match msg {
        Message::GetPowerControl(_) => ReplyData::GetPowerControl(s.power),
        Message::GetHardwareStatus(_) => ReplyData::GetHardwareStatus(HardwareStatus(0x01)),
        Message::GetSystemStatus(_) => ReplyData::GetSystemStatus(SystemStatus(0x01)),
        Message::GetMainStatus(_) => ReplyData::GetMainStatus(s.main_status()),
        Message::GetVersion(_) => ReplyData::GetVersion(VERSION),
        Message::GetFirmwareTag(_) => {
            let tag = emu.flash.firmware_tag().unwrap_or_else(|| b"DLP\0".to_vec());
            let tag = FirmwareTag(heapless::Vec::from_slice(&tag).unwrap_or_default());
            ReplyData::GetFirmwareTag(tag)
        }
        Message::GetImageCount(_) => {
            ReplyData::GetImageCount(ImageCount(emu.images_in_flash().min(255) as u8))
        }
        Message::GetVideoSignalStatus(_) => {
            ReplyData::GetVideoSignalStatus(VideoSignalStatus([0; 28]))
        }
        _ => return None,
    })
}

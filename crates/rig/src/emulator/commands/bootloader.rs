//! Bootloader family (`0x00xx`, and `0x3001` from application mode): programming mode, flash
//! identification, erase, download and checksum, with the busy times of the module docs.

use fringe_protocol::command::message::ReplyData;
use fringe_protocol::prelude::*;

use super::{Accepted, Outcome};
use crate::emulator::flash::{
    BOOTLOADER_SIZE, DEVICE_ID, FLASH_SIZE, MANUFACTURER_ID, SECTOR_SIZE,
};
use crate::emulator::nack::Nack;
use crate::emulator::state::Sequencer;
use crate::emulator::{BootloaderTouch, CHECKSUM_BYTES_PER_MS, ERASE_MS, Emulator, Mode};

/// The only flash type the M29W128GL parts answer to (`0x002F`).
const FLASH_TYPE: u8 = 0;

/// `0x3001` in application mode: stop the sequencer, re-enumerate in programming mode.
pub(in crate::emulator) fn enter(emu: &mut Emulator) -> Outcome {
    emu.app.sequencer = Sequencer::Stopped;
    emu.reboot(Mode::Bootloader);
    Ok(None)
}

/// A message in programming mode.
pub(super) fn handle(emu: &mut Emulator, msg: &Message) -> Result<Accepted, Nack> {
    let code = msg.code();
    if !emu.busy()
        && let Some(sum) = emu.bl.pending_checksum.take()
    {
        emu.bl.checksum = sum;
    }
    match msg {
        Message::DownloadData(d) => return download(emu, code, d.as_bytes()),
        Message::EnterProgrammingMode(_) => {}
        Message::BootloaderInfo(BootloaderInfo(sel)) => return Ok(info(emu, *sel).into()),
        Message::GetBootloaderStatus(_) => return Err(Nack::BootloaderStatusReadback { code }),
        Message::SetFlashType(SetFlashType(t)) => {
            if *t != FLASH_TYPE {
                return Err(Nack::FlashTypeUnsupported { code, flash_type: *t, supported: 0 });
            }
            emu.bl.flash_type = Some(*t);
        }
        Message::SetFlashAddress(a) => {
            emu.bl.address = a.address() as usize;
            emu.bl.pointer = emu.bl.address;
        }
        Message::SetDownloadSize(s) => {
            emu.bl.size = s.size() as usize;
            emu.bl.remaining = emu.bl.size;
            emu.bl.pointer = emu.bl.address;
        }
        Message::SectorErase(_) => erase(emu, code)?,
        Message::ComputeChecksum(_) => checksum(emu, code)?,
        Message::ExitProgrammingMode(_) => {
            ready(emu, code)?;
            emu.reboot(Mode::Application);
        }
        Message::BlSplMode(_) => {
            return Err(Nack::NotModelled { code, command: BlSplMode::NAME });
        }
        _ => return Err(Nack::NotBootloaderCommand { code }),
    }
    Ok(Accepted::default())
}

/// Refuses a command while an erase or checksum runs.
fn ready(emu: &Emulator, code: u16) -> Result<(), Nack> {
    if emu.busy() {
        return Err(Nack::FlashBusy {
            code,
            now_ms: emu.clock_ms,
            busy_until_ms: emu.bl.busy_until,
        });
    }
    Ok(())
}

/// `0x0015`: busy flag, and the checksum or a flash ID.
fn info(emu: &Emulator, sel: InfoSelector) -> Option<ReplyData> {
    let mut d = [0u8; 16];
    d[0] = if emu.busy() { BootloaderReply::BUSY } else { 0 };
    match sel {
        InfoSelector::Checksum => d[6..10].copy_from_slice(&emu.bl.checksum.to_le_bytes()),
        InfoSelector::ManufacturerId => d[6..8].copy_from_slice(&MANUFACTURER_ID.to_le_bytes()),
        InfoSelector::DeviceId => d[6..8].copy_from_slice(&DEVICE_ID.to_le_bytes()),
    }
    let reply = BootloaderReply(heapless::Vec::from_slice(&d).unwrap_or_default());
    Some(ReplyData::BootloaderInfo(reply))
}

/// `0x0028`: erases the sector holding the flash address; busy for [`ERASE_MS`].
fn erase(emu: &mut Emulator, code: u16) -> Result<(), Nack> {
    ready(emu, code)?;
    let start = emu.bl.address / SECTOR_SIZE * SECTOR_SIZE;
    emu.bl.busy_until = emu.clock_ms + ERASE_MS;
    if start < BOOTLOADER_SIZE {
        let at_ms = emu.clock_ms;
        emu.touches.push(BootloaderTouch { kind: "erase", offset: start, len: SECTOR_SIZE, at_ms });
    }
    emu.flash.erase_sector(start);
    Ok(())
}

/// `0x0025`: programs at the download pointer; bytes beyond the announced size are dropped
/// (the device still ACKs).
fn download(emu: &mut Emulator, code: u16, bytes: &[u8]) -> Result<Accepted, Nack> {
    let (now_ms, busy_until_ms) = (emu.clock_ms, emu.bl.busy_until);
    if emu.busy() {
        return Err(Nack::DownloadWhileBusy { code, bytes: bytes.len(), now_ms, busy_until_ms });
    }
    let bl = &mut emu.bl;
    let n = bytes.len().min(bl.remaining);
    let dropped = (n < bytes.len()).then(|| Nack::DownloadOverrun {
        code,
        bytes: bytes.len(),
        dropped: bytes.len() - n,
        remaining: bl.remaining,
        size: bl.size,
    });
    let at = bl.pointer;
    bl.pointer += n;
    bl.remaining -= n;
    if at < BOOTLOADER_SIZE && n > 0 {
        let len = n.min(BOOTLOADER_SIZE - at);
        emu.touches.push(BootloaderTouch { kind: "program", offset: at, len, at_ms: now_ms });
    }
    emu.flash.program(at, &bytes[..n]);
    Ok(Accepted { data: None, dropped })
}

/// `0x0026`: sums [address, address + size); busy for the modelled checksum time.
fn checksum(emu: &mut Emulator, code: u16) -> Result<(), Nack> {
    ready(emu, code)?;
    let bl = &mut emu.bl;
    let len = bl.size.min(FLASH_SIZE.saturating_sub(bl.address));
    bl.pending_checksum = Some(emu.flash.checksum(bl.address, len));
    bl.busy_until = emu.clock_ms + (len as u64).div_ceil(CHECKSUM_BYTES_PER_MS);
    if bl.busy_until == emu.clock_ms {
        bl.checksum = bl.pending_checksum.take().unwrap_or(0);
    }
    Ok(())
}

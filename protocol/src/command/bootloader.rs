//! Programming-mode (bootloader) commands (PROTOCOL.md §2.7, §5). TI lineage only.
//!
//! Flow: [`EnterProgrammingMode`] in application mode → the device re-enumerates (same
//! VID/PID) → [`BootloaderInfo`] reads, [`SetFlashType`], per sector [`SetFlashAddress`] +
//! [`SectorErase`] polling the busy bit, [`SetFlashAddress`] + [`SetDownloadSize`], ≤ 504-byte
//! [`DownloadData`] messages (address auto-increments), [`ComputeChecksum`] polling busy, read
//! the checksum, [`ExitProgrammingMode`].

use super::{Fixed, Payload, empty_write, fixed_command, read_request};
use crate::error::{Error, Result, check_buf, check_range};

empty_write! {
    /// Enter programming mode `0x3001` (application mode, no ACK). The length field is 2:
    /// TI's code puts a 1 in its buffer but its table length is 0, so no payload byte is sent
    /// (transcripts confirm); this type sends none.
    EnterProgrammingMode, 0x3001, None, "Enter programming mode", ack = false
}

/// Selector of the bootloader info read `0x0015`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum InfoSelector {
    /// 0x00: status; after a checksum computation the checksum is at data[6..10].
    Checksum = 0x00,
    /// 0x0C: flash manufacturer ID at data[6..8].
    ManufacturerId = 0x0C,
    /// 0x0D: flash device ID at data[6..10] | data[12..16] << 32.
    DeviceId = 0x0D,
}

/// Bootloader info read `0x0015` (1 parameter byte). Byte 0 of every reply's data is the
/// bootloader status (bit 3 = flash busy).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct BootloaderInfo(pub InfoSelector);
impl Fixed<1> for BootloaderInfo {
    fn to_array(&self) -> [u8; 1] {
        [self.0 as u8]
    }
    fn from_array(b: [u8; 1]) -> Result<Self> {
        Ok(BootloaderInfo(match b[0] {
            0x00 => InfoSelector::Checksum,
            0x0C => InfoSelector::ManufacturerId,
            0x0D => InfoSelector::DeviceId,
            v => {
                return Err(Error::InvalidValue {
                    field: "BootloaderInfo.selector",
                    value: v as u32,
                });
            }
        }))
    }
}
fixed_command!(BootloaderInfo, 1, 0x0015, None, "Bootloader info read", Read);
impl super::Read for BootloaderInfo {
    type Reply = BootloaderReply;
}

/// Reply data of a bootloader read (1…60 bytes kept raw, with accessors).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct BootloaderReply(pub heapless::Vec<u8, 60>);
impl BootloaderReply {
    /// Busy bit (bit 3 of the status byte).
    pub const BUSY: u8 = 0x08;

    /// The status byte (`data[0]`).
    pub fn status(&self) -> u8 {
        self.0.first().copied().unwrap_or(0)
    }
    /// Flash busy (erase or checksum running).
    pub fn busy(&self) -> bool {
        self.status() & Self::BUSY != 0
    }
    fn u32_at(&self, i: usize) -> Option<u32> {
        let b = self.0.get(i..i + 4)?;
        Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    /// Checksum (data[6..10] u32 LE) of a [`InfoSelector::Checksum`] read.
    pub fn checksum(&self) -> Option<u32> {
        self.u32_at(6)
    }
    /// Manufacturer ID (data[6..8] LE) of a [`InfoSelector::ManufacturerId`] read.
    pub fn manufacturer_id(&self) -> Option<u16> {
        let b = self.0.get(6..8)?;
        Some(u16::from_le_bytes([b[0], b[1]]))
    }
    /// Device ID (data[6..10] | data[12..16] << 32) of a [`InfoSelector::DeviceId`] read;
    /// TI's updater compares only the low 16 bits.
    pub fn device_id(&self) -> Option<u64> {
        Some(self.u32_at(6)? as u64 | (self.u32_at(12)? as u64) << 32)
    }
}
impl Payload for BootloaderReply {
    fn encode(&self, out: &mut [u8]) -> Result<usize> {
        check_buf(out, self.0.len())?;
        out[..self.0.len()].copy_from_slice(&self.0);
        Ok(self.0.len())
    }
    fn decode(b: &[u8]) -> Result<Self> {
        heapless::Vec::from_slice(b).map(BootloaderReply).map_err(|_| Error::PayloadLength {
            command: "Bootloader info read",
            got: b.len(),
            min: 1,
            max: 60,
        })
    }
    /// A reply report holds at most 60 data bytes; more are ignored.
    fn decode_reply(b: &[u8]) -> Result<Self> {
        Self::decode(&b[..b.len().min(60)])
    }
}

read_request! {
    /// Bootloader status `0x0000`: defined, but TI says its readback does not work — use
    /// [`BootloaderInfo`] instead.
    GetBootloaderStatus => BootloaderReply, 0x0000, None, "Bootloader status"
}

/// Set flash type `0x002F`: the "Alg/Type" column of the flash parameter table (0 for the
/// LCr4500 parts).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SetFlashType(pub u8);
impl Fixed<1> for SetFlashType {
    fn to_array(&self) -> [u8; 1] {
        [self.0]
    }
    fn from_array(b: [u8; 1]) -> Result<Self> {
        Ok(SetFlashType(b[0]))
    }
}
fixed_command!(SetFlashType, 1, 0x002F, None, "Set flash type", Write);

/// Largest flash offset + 1 of the LCr4500 (two 16 MiB parts).
pub const FLASH_SIZE: u32 = 32 * 1024 * 1024;

/// Set flash address `0x0029`: u32 LE flash *offset* (0-based, e.g. 0x20000), used by erase,
/// download and checksum. 0…32 MiB − 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SetFlashAddress {
    address: u32,
}
impl SetFlashAddress {
    /// Offset below 32 MiB.
    pub fn new(address: u32) -> Result<Self> {
        check_range("SetFlashAddress.address", address, 0, FLASH_SIZE - 1)?;
        Ok(SetFlashAddress { address })
    }
    /// The offset.
    pub fn address(&self) -> u32 {
        self.address
    }
}
impl Fixed<4> for SetFlashAddress {
    fn to_array(&self) -> [u8; 4] {
        self.address.to_le_bytes()
    }
    fn from_array(b: [u8; 4]) -> Result<Self> {
        Self::new(u32::from_le_bytes(b))
    }
}
fixed_command!(SetFlashAddress, 4, 0x0029, None, "Set flash address", Write);

empty_write! {
    /// Sector erase `0x0028`: erases the sector at the set address; poll the busy bit.
    SectorErase, 0x0028, None, "Sector erase", ack = true
}

/// Set download size `0x002C`: u32 LE number of bytes that follow (1…32 MiB). Also the size of
/// the region [`ComputeChecksum`] sums.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SetDownloadSize {
    size: u32,
}
impl SetDownloadSize {
    /// Size 1…32 MiB.
    pub fn new(size: u32) -> Result<Self> {
        check_range("SetDownloadSize.size", size, 1, FLASH_SIZE)?;
        Ok(SetDownloadSize { size })
    }
    /// The size in bytes.
    pub fn size(&self) -> u32 {
        self.size
    }
}
impl Fixed<4> for SetDownloadSize {
    fn to_array(&self) -> [u8; 4] {
        self.size.to_le_bytes()
    }
    fn from_array(b: [u8; 4]) -> Result<Self> {
        Self::new(u32::from_le_bytes(b))
    }
}
fixed_command!(SetDownloadSize, 4, 0x002C, None, "Set download size", Write);

/// Download data `0x0025`: 1…504 raw image bytes, no ACK. 504 = 512 − 4 header − 2 command − 2
/// (TI: "the last −2 is to work around a bug in the bootloader"); a full chunk is 8 reports.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct DownloadData {
    bytes: heapless::Vec<u8, 504>,
}
impl DownloadData {
    /// Largest chunk.
    pub const MAX_LEN: usize = 504;
    /// A chunk of 1…504 bytes.
    pub fn new(bytes: &[u8]) -> Result<Self> {
        check_range("DownloadData length", bytes.len() as u32, 1, Self::MAX_LEN as u32)?;
        Ok(DownloadData { bytes: heapless::Vec::from_slice(bytes).unwrap_or_default() })
    }
    /// The bytes.
    pub fn as_bytes(&self) -> &[u8] {
        &self.bytes
    }
}
impl Payload for DownloadData {
    fn encode(&self, out: &mut [u8]) -> Result<usize> {
        check_buf(out, self.bytes.len())?;
        out[..self.bytes.len()].copy_from_slice(&self.bytes);
        Ok(self.bytes.len())
    }
    fn decode(b: &[u8]) -> Result<Self> {
        if b.is_empty() || b.len() > Self::MAX_LEN {
            return Err(Error::PayloadLength {
                command: "Download data",
                got: b.len(),
                min: 1,
                max: Self::MAX_LEN,
            });
        }
        Self::new(b)
    }
}
impl super::Command for DownloadData {
    const CODE: u16 = 0x0025;
    const I2C: Option<u8> = None;
    const NAME: &'static str = "Download data";
    const DIRECTION: crate::frame::Direction = crate::frame::Direction::Write;
    const ACK: bool = false;
}

empty_write! {
    /// Compute checksum `0x0026` (no ACK): sums the bytes of [address, address + size) as set
    /// by [`SetFlashAddress`] / [`SetDownloadSize`]; poll busy, then read it with
    /// [`BootloaderInfo`]`(Checksum)`.
    ComputeChecksum, 0x0026, None, "Compute checksum", ack = false
}

/// Exit programming mode `0x0030` (no ACK): 0x02 = leave the bootloader and boot the new
/// firmware. Other values are not documented and rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ExitProgrammingMode;
impl Fixed<1> for ExitProgrammingMode {
    fn to_array(&self) -> [u8; 1] {
        [0x02]
    }
    fn from_array(b: [u8; 1]) -> Result<Self> {
        match b[0] {
            0x02 => Ok(ExitProgrammingMode),
            v => Err(Error::InvalidValue { field: "ExitProgrammingMode", value: v as u32 }),
        }
    }
}
fixed_command!(ExitProgrammingMode, 1, 0x0030, None, "Exit programming mode", Write, ack = false);

/// "BL_SPL_MODE" `0x0023`: defined in TI's tables, unused; carries one raw byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct BlSplMode(pub u8);
impl Fixed<1> for BlSplMode {
    fn to_array(&self) -> [u8; 1] {
        [self.0]
    }
    fn from_array(b: [u8; 1]) -> Result<Self> {
        Ok(BlSplMode(b[0]))
    }
}
fixed_command!(BlSplMode, 1, 0x0023, None, "BL_SPL_MODE", Write);

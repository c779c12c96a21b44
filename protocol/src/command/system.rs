//! Power, status and version reads, memory access, buffer freeze, DMD park, gamma, reset
//! (PROTOCOL.md §2.1).

use super::{
    Fixed, Register, bool_command, byte_enum, empty_write, fixed_command, fixed_payload,
    read_request, u32_at,
};
use crate::error::{Error, Result, check_buf};

byte_enum! {
    /// Power control `0x0200` (I2C 0x07): normal operation or standby.
    ///
    /// Stop the sequence before standby; leave standby before sending new data. On a read the
    /// device reports standby when bits 1:0 ≠ 0 (TI: `& 0x03`): a reply decodes that way,
    /// a strict decode accepts exactly 0 and 1.
    pub enum PowerControl {
        /// 0: normal operation.
        Normal = 0,
        /// 1: standby (low power, DMD interface off).
        Standby = 1,
    }
    reply = power_reply
}

/// TI's reading of a power-mode reply: standby when bits 1:0 ≠ 0.
fn power_reply(b: u8) -> u8 {
    (b & 0x03 != 0) as u8
}
fixed_command!(PowerControl, 1, 0x0200, Some(0x07), "Power control", Write);
impl Register for PowerControl {}

empty_write! {
    /// Software reset `0x0802`: no payload, no ACK; the device reboots and drops off the bus.
    SoftwareReset, 0x0802, None, "Software reset", ack = false
}

macro_rules! status_byte {
    ($(#[$m:meta])* $t:ident, $name:literal { $($(#[$bm:meta])* $f:ident = $bit:literal,)* }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
        pub struct $t(pub u8);
        impl $t {
            $($(#[$bm])* pub fn $f(self) -> bool { self.0 & (1 << $bit) != 0 })*
        }
        impl Fixed<1> for $t {
            fn to_array(&self) -> [u8; 1] {
                [self.0]
            }
            fn from_array(b: [u8; 1]) -> Result<Self> {
                Ok($t(b[0]))
            }
        }
        fixed_payload!($t, 1, $name);
    };
}

status_byte! {
    /// Hardware status byte (bit meanings from QDSpy only).
    HardwareStatus, "Hardware status" {
        /// b0: initialisation successful.
        init_ok = 0,
        /// b2: DMD error.
        dmd_error = 2,
        /// b3: swap error.
        swap_error = 3,
        /// b6: sequencer abort.
        sequencer_abort = 6,
        /// b7: sequencer error.
        sequencer_error = 7,
    }
}

status_byte! {
    /// System status byte.
    SystemStatus, "System status" {
        /// b0: internal memory test passed.
        memory_test_ok = 0,
    }
}

status_byte! {
    /// Main status byte.
    MainStatus, "Main status" {
        /// b0: DMD parked.
        dmd_parked = 0,
        /// b1: sequencer running.
        sequencer_running = 1,
        /// b2: frame buffer frozen.
        buffer_frozen = 2,
        /// b3: gamma correction enabled.
        gamma_enabled = 3,
    }
}

read_request! {
    /// Read the hardware status `0x1A0A`.
    /// I2C 0x20 (with 0x21/0x22 below): the status reads of the DLPC350 Programmer's Guide
    /// §4.2 example as quoted on TI's E2E forum (thread 311314: "0x20 0x21 0x22 … statuses"),
    /// the same sub-addresses the DLPC900 guide gives for 0x1A0A–0x1A0C.
    GetHardwareStatus => HardwareStatus, 0x1A0A, Some(0x20), "Hardware status"
}
read_request! {
    /// Read the system status `0x1A0B`.
    GetSystemStatus => SystemStatus, 0x1A0B, Some(0x21), "System status"
}
read_request! {
    /// Read the main status `0x1A0C`.
    GetMainStatus => MainStatus, 0x1A0C, Some(0x22), "Main status"
}

/// A firmware revision word: bits 31:24 major, 23:16 minor, 15:0 patch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, PartialOrd, Ord)]
pub struct Revision(pub u32);

impl Revision {
    /// From its parts.
    pub const fn new(major: u8, minor: u8, patch: u16) -> Self {
        Revision((major as u32) << 24 | (minor as u32) << 16 | patch as u32)
    }
    /// Major number.
    pub const fn major(self) -> u8 {
        (self.0 >> 24) as u8
    }
    /// Minor number.
    pub const fn minor(self) -> u8 {
        (self.0 >> 16) as u8
    }
    /// Patch number.
    pub const fn patch(self) -> u16 {
        self.0 as u16
    }
}

impl core::fmt::Display for Revision {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}.{}.{}", self.major(), self.minor(), self.patch())
    }
}

/// Reply of the version read: four revision words.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Version {
    /// Application (firmware) revision.
    pub application: Revision,
    /// API revision.
    pub api: Revision,
    /// Software-configuration revision.
    pub sw_config: Revision,
    /// Sequence-configuration revision.
    pub seq_config: Revision,
}

impl Fixed<16> for Version {
    fn to_array(&self) -> [u8; 16] {
        let mut b = [0u8; 16];
        for (i, r) in
            [self.application, self.api, self.sw_config, self.seq_config].into_iter().enumerate()
        {
            b[4 * i..4 * i + 4].copy_from_slice(&r.0.to_le_bytes());
        }
        b
    }
    fn from_array(b: [u8; 16]) -> Result<Self> {
        Ok(Version {
            application: Revision(u32_at(&b, 0)),
            api: Revision(u32_at(&b, 4)),
            sw_config: Revision(u32_at(&b, 8)),
            seq_config: Revision(u32_at(&b, 12)),
        })
    }
}
fixed_payload!(Version, 16, "Get version");

read_request! {
    /// Read the version words `0x0205` (I2C 0x11).
    GetVersion => Version, 0x0205, Some(0x11), "Get version"
}

/// Firmware tag: up to 32 bytes of ASCII, NUL-terminated (reply of `0x1AFF`).
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default)]
pub struct FirmwareTag(pub heapless::Vec<u8, 32>);

impl FirmwareTag {
    /// From text (≤ 31 bytes plus NUL).
    pub fn new(tag: &str) -> Result<Self> {
        let mut v = heapless::Vec::new();
        v.extend_from_slice(tag.as_bytes()).map_err(|_| Error::OutOfRange {
            field: "FirmwareTag length",
            value: tag.len() as u32,
            min: 0,
            max: 31,
        })?;
        if v.len() == 32 {
            return Err(Error::OutOfRange {
                field: "FirmwareTag length",
                value: 32,
                min: 0,
                max: 31,
            });
        }
        let _ = v.push(0);
        Ok(FirmwareTag(v))
    }

    /// The tag up to the first NUL (lossy: non-UTF-8 gives `None`).
    pub fn as_str(&self) -> Option<&str> {
        let end = self.0.iter().position(|&b| b == 0).unwrap_or(self.0.len());
        core::str::from_utf8(&self.0[..end]).ok()
    }
}

impl super::Payload for FirmwareTag {
    fn encode(&self, out: &mut [u8]) -> Result<usize> {
        check_buf(out, self.0.len())?;
        out[..self.0.len()].copy_from_slice(&self.0);
        Ok(self.0.len())
    }
    fn decode(b: &[u8]) -> Result<Self> {
        heapless::Vec::from_slice(b).map(FirmwareTag).map_err(|_| Error::PayloadLength {
            command: "Firmware tag",
            got: b.len(),
            min: 0,
            max: 32,
        })
    }
    /// TI reads 32 bytes of tag: anything after them is ignored.
    fn decode_reply(b: &[u8]) -> Result<Self> {
        Self::decode(&b[..b.len().min(32)])
    }
}

read_request! {
    /// Read the firmware tag `0x1AFF` (I2C 0x5E).
    GetFirmwareTag => FirmwareTag, 0x1AFF, Some(0x5E), "Firmware tag"
}

/// Number of images in flash (reply of `0x1A42`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ImageCount(pub u8);
impl Fixed<1> for ImageCount {
    fn to_array(&self) -> [u8; 1] {
        [self.0]
    }
    fn from_array(b: [u8; 1]) -> Result<Self> {
        Ok(ImageCount(b[0]))
    }
}
fixed_payload!(ImageCount, 1, "Number of images in flash");

read_request! {
    /// Read the number of splash/pattern images in the running firmware `0x1A42` (I2C 0x0C).
    GetImageCount => ImageCount, 0x1A42, Some(0x0C), "Number of images in flash"
}

/// A 32-bit word (reply of the memory read).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Word(pub u32);
impl Fixed<4> for Word {
    fn to_array(&self) -> [u8; 4] {
        self.0.to_le_bytes()
    }
    fn from_array(b: [u8; 4]) -> Result<Self> {
        Ok(Word(u32::from_le_bytes(b)))
    }
}
fixed_payload!(Word, 4, "Memory word");

/// Memory read `0x1A16`: parameter = address (u32 LE); the reply is the u32 there. TI reads
/// the firmware version word at 0xF9093400 (v3 firmware).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct MemoryRead {
    /// Address to read.
    pub address: u32,
}
impl Fixed<4> for MemoryRead {
    fn to_array(&self) -> [u8; 4] {
        self.address.to_le_bytes()
    }
    fn from_array(b: [u8; 4]) -> Result<Self> {
        Ok(MemoryRead { address: u32::from_le_bytes(b) })
    }
}
fixed_command!(MemoryRead, 4, 0x1A16, None, "Memory read", Read);
impl super::Read for MemoryRead {
    type Reply = Word;
}

/// Memory write `0x1A16`: `00` (absolute addressing) + address u32 + data u32.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct MemoryWrite {
    /// Address to write.
    pub address: u32,
    /// Value to write.
    pub value: u32,
}
impl Fixed<9> for MemoryWrite {
    fn to_array(&self) -> [u8; 9] {
        let mut b = [0u8; 9];
        b[1..5].copy_from_slice(&self.address.to_le_bytes());
        b[5..9].copy_from_slice(&self.value.to_le_bytes());
        b
    }
    fn from_array(b: [u8; 9]) -> Result<Self> {
        if b[0] != 0 {
            return Err(Error::InvalidValue { field: "MemoryWrite.mode", value: b[0] as u32 });
        }
        Ok(MemoryWrite { address: u32_at(&b, 1), value: u32_at(&b, 5) })
    }
}
fixed_command!(MemoryWrite, 9, 0x1A16, None, "Memory write", Write);

bool_command! {
    /// Buffer freeze `0x100A` (I2C 0x7C): `true` stops buffer swaps (freezes the last image).
    BufferFreeze, 0x100A, Some(0x7C), "Buffer freeze"
}

bool_command! {
    /// DMD park `0x0609`: `true` parks the mirrors. Single source (pycrafter4500); TI's table
    /// lists DMD_PARK as not implemented.
    DmdPark, 0x0609, None, "DMD park"
}

/// Gamma correction `0x1A0E`: bit 7 enables (pycrafter sends 0x80 / 0x00). Video mode only.
/// The table-select bits are not confirmed by any source, so other bits are rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct GammaCorrection {
    /// Enable gamma correction.
    pub enable: bool,
}
impl Fixed<1> for GammaCorrection {
    fn to_array(&self) -> [u8; 1] {
        [(self.enable as u8) << 7]
    }
    fn from_array(b: [u8; 1]) -> Result<Self> {
        match b[0] {
            0x00 => Ok(GammaCorrection { enable: false }),
            0x80 => Ok(GammaCorrection { enable: true }),
            v => Err(Error::InvalidValue { field: "GammaCorrection", value: v as u32 }),
        }
    }
}
fixed_command!(GammaCorrection, 1, 0x1A0E, None, "Gamma correction", Write);

/// Video signal status (reply of `0x071C`): 28 bytes, kept raw (layout parsed by S1/S6 only).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct VideoSignalStatus(pub [u8; 28]);
impl Fixed<28> for VideoSignalStatus {
    fn to_array(&self) -> [u8; 28] {
        self.0
    }
    fn from_array(b: [u8; 28]) -> Result<Self> {
        Ok(VideoSignalStatus(b))
    }
}
fixed_payload!(VideoSignalStatus, 28, "Video signal status");

read_request! {
    /// Read the video signal status `0x071C` (I2C 0x01).
    GetVideoSignalStatus => VideoSignalStatus, 0x071C, Some(0x01), "Video signal status"
}

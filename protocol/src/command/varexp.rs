//! Variable-exposure sequences, trigger modes 3/4 (PROTOCOL.md §2.5).
//!
//! I2C sub-addresses of 0x1A3E/0x1A3F: the sources disagree. QDSpy (S6) quotes TI's
//! programmer's guide: offset pointer 0x5C, data 0x5D. TI's DLPC350 API (S1) names them in
//! the comments of the functions that send them: `DLPC350_SendVarExpPatLut` (writes 0x1A3E)
//! "I2C: 0x5c", `DLPC350_SetVarExpMboxAddr` (writes 0x1A3F) "I2C: 0x5D" — the reverse, and
//! only its read function `DLPC350_GetVarExpPatLut` gives 0x5D for 0x1A3E. We follow TI's
//! current code on the path that uploads a sequence: data 0x5C, offset 0x5D.

use super::{Fixed, Register, fixed_command, u16_at, u32_at};
use crate::error::{Error, Result, bool_byte, check_range};
use crate::lut::{MAX_VAR_EXP_IMAGE_ENTRIES, MAX_VAR_EXP_LUT_ENTRIES, PatternLutEntry};

/// Var-exp LUT data `0x1A3E` (I2C 0x5C, see the module docs): LUT entry (3 bytes) + 1 reserved byte (0), exposure
/// µs u32, frame period µs u32. Set [`VarExpLutOffset`] before each entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct VarExpLutData {
    /// The pattern-LUT entry.
    pub entry: PatternLutEntry,
    exposure_us: u32,
    period_us: u32,
}
impl VarExpLutData {
    /// Exposure and period 0…200 000 000 µs (relational rules are checked by validation).
    pub fn new(entry: PatternLutEntry, exposure_us: u32, period_us: u32) -> Result<Self> {
        check_range("VarExpLutData.exposure_us", exposure_us, 0, 200_000_000)?;
        check_range("VarExpLutData.period_us", period_us, 0, 200_000_000)?;
        Ok(VarExpLutData { entry, exposure_us, period_us })
    }
    /// Exposure in µs.
    pub fn exposure_us(&self) -> u32 {
        self.exposure_us
    }
    /// Frame period in µs.
    pub fn period_us(&self) -> u32 {
        self.period_us
    }
}
impl Fixed<12> for VarExpLutData {
    fn to_array(&self) -> [u8; 12] {
        let mut b = [0u8; 12];
        b[..3].copy_from_slice(&self.entry.to_bytes());
        b[4..8].copy_from_slice(&self.exposure_us.to_le_bytes());
        b[8..12].copy_from_slice(&self.period_us.to_le_bytes());
        b
    }
    fn from_array(b: [u8; 12]) -> Result<Self> {
        if b[3] != 0 {
            return Err(Error::InvalidValue {
                field: "VarExpLutData.reserved",
                value: b[3] as u32,
            });
        }
        Self::new(PatternLutEntry::from_bytes([b[0], b[1], b[2]])?, u32_at(&b, 4), u32_at(&b, 8))
    }
}
fixed_command!(VarExpLutData, 12, 0x1A3E, Some(0x5C), "Var-exp LUT data", Write);
impl Register for VarExpLutData {}

/// Var-exp LUT offset `0x1A3F` (I2C 0x5D, see the module docs): u16 LE entry index 0…1823. Also positions the
/// var-exp image LUT (mailbox 1, up to 256 entries).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct VarExpLutOffset {
    index: u16,
}
impl VarExpLutOffset {
    /// Index 0…1823.
    pub fn new(index: u32) -> Result<Self> {
        check_range("VarExpLutOffset.index", index, 0, MAX_VAR_EXP_LUT_ENTRIES as u32 - 1)?;
        Ok(VarExpLutOffset { index: index as u16 })
    }
    /// The index.
    pub fn index(&self) -> u16 {
        self.index
    }
}
impl Fixed<2> for VarExpLutOffset {
    fn to_array(&self) -> [u8; 2] {
        self.index.to_le_bytes()
    }
    fn from_array(b: [u8; 2]) -> Result<Self> {
        Self::new(u16::from_le_bytes(b) as u32)
    }
}
fixed_command!(VarExpLutOffset, 2, 0x1A3F, Some(0x5D), "Var-exp LUT offset", Write);

/// Var-exp LUT control `0x1A40` (I2C 0x5B): entries − 1 (u16 LE), patterns − 1 (u16 LE),
/// image entries − 1 (u8), repeat (u8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct VarExpConfig {
    lut_entries: u16,
    patterns: u32,
    images: u16,
    /// Repeat (true) or play once.
    pub repeat: bool,
}
impl VarExpConfig {
    /// LUT entries 1…1824, patterns 1…65536, image entries 1…256.
    pub fn new(lut_entries: u32, patterns: u32, images: u32, repeat: bool) -> Result<Self> {
        check_range("VarExpConfig.lut_entries", lut_entries, 1, MAX_VAR_EXP_LUT_ENTRIES as u32)?;
        check_range("VarExpConfig.patterns", patterns, 1, 65536)?;
        check_range("VarExpConfig.images", images, 1, MAX_VAR_EXP_IMAGE_ENTRIES as u32)?;
        Ok(VarExpConfig {
            lut_entries: lut_entries as u16,
            patterns,
            images: images as u16,
            repeat,
        })
    }
    /// Number of LUT entries.
    pub fn lut_entries(&self) -> u32 {
        self.lut_entries as u32
    }
    /// Number of patterns to display.
    pub fn patterns(&self) -> u32 {
        self.patterns
    }
    /// Number of image-LUT entries.
    pub fn images(&self) -> u32 {
        self.images as u32
    }
}
impl Fixed<6> for VarExpConfig {
    fn to_array(&self) -> [u8; 6] {
        let e = (self.lut_entries - 1).to_le_bytes();
        let p = ((self.patterns - 1) as u16).to_le_bytes();
        [e[0], e[1], p[0], p[1], (self.images - 1) as u8, self.repeat as u8]
    }
    fn from_array(b: [u8; 6]) -> Result<Self> {
        Self::new(
            u16_at(&b, 0) as u32 + 1,
            u16_at(&b, 2) as u32 + 1,
            b[4] as u32 + 1,
            bool_byte("VarExpConfig.repeat", b[5])?,
        )
    }
    fn tolerate(b: &mut [u8; 6]) {
        b[5] = (b[5] != 0) as u8;
    }
}
fixed_command!(VarExpConfig, 6, 0x1A40, Some(0x5B), "Var-exp LUT control", Write);
impl Register for VarExpConfig {}

//! Pattern-sequence commands with fixed exposure, mailbox LUT access, validation and the
//! trigger inputs/outputs (PROTOCOL.md §2.4, §3).
//!
//! Ordering rule (S1): stop the sequence ([`PatternDisplay::Stop`]) before changing source,
//! trigger mode, exposure, LUT config, trigger in/out or invert; validate once after all
//! configuration and before start.

use super::{
    Fixed, Payload, Register, bool_command, byte_enum, fixed_command, fixed_payload, read_request,
    u32_at,
};
use crate::error::{Error, Result, bool_byte, check_buf, check_range};
use crate::frame::MAX_PAYLOAD_LEN;
use crate::lut::{PatternLutEntry, ValidationStatus};

byte_enum! {
    /// Pattern display start/stop `0x1A24` (I2C 0x65).
    pub enum PatternDisplay {
        /// 0: stop (the next start restarts at the beginning).
        Stop = 0,
        /// 1: pause (the next start re-displays the current pattern).
        Pause = 1,
        /// 2: start.
        Start = 2,
    }
}
fixed_command!(PatternDisplay, 1, 0x1A24, Some(0x65), "Pattern display start/stop", Write);
impl Register for PatternDisplay {}

byte_enum! {
    /// Pattern display data input source `0x1A22`.
    pub enum PatternSource {
        /// 0: streamed through the 24-bit RGB / FPD-link video port.
        VideoPort = 0,
        /// 3: from flash images.
        Flash = 3,
    }
}
// I2C 0x6F: DLPC350 Programmer's Guide §4.2 example as quoted on TI's E2E forum (thread
// 311314: "0x6F … external video"); TI's API names none for this command.
fixed_command!(PatternSource, 1, 0x1A22, Some(0x6F), "Pattern display data input source", Write);
impl Register for PatternSource {}

byte_enum! {
    /// Pattern trigger mode `0x1A23`.
    pub enum TriggerMode {
        /// 0: VSYNC triggers the sequence.
        Vsync = 0,
        /// 1: internal or external (TRIG_IN_1/2) trigger.
        InternalOrExternal = 1,
        /// 2: TRIG_IN_1 alternates between two patterns, TRIG_IN_2 advances to the next pair.
        Alternating = 2,
        /// 3: internal/external trigger with variable exposure.
        VarExpInternalOrExternal = 3,
        /// 4: VSYNC with variable exposure.
        VarExpVsync = 4,
    }
}
impl TriggerMode {
    /// Modes 3 and 4 use the variable-exposure LUT.
    pub fn is_var_exp(self) -> bool {
        matches!(self, Self::VarExpInternalOrExternal | Self::VarExpVsync)
    }
}
// I2C 0x70: DLPC350 Programmer's Guide §4.2 example as quoted on TI's E2E forum (thread
// 311314: "0x70 … pattern trigger mode to vsync"); TI's API names none for this command.
fixed_command!(TriggerMode, 1, 0x1A23, Some(0x70), "Pattern trigger mode", Write);
impl Register for TriggerMode {}

/// Exposure and frame period `0x1A29` (I2C 0x66): exposure µs then period µs, u32 LE each.
///
/// Construction checks only the absolute range 0…200 000 000 µs (TI SDK maximum). The
/// relational rules — minimum exposure per bit depth, exposure == period or ≤ period − 230 µs —
/// depend on the LUT and are reported by the device's validate command (status bits 0/4), so a
/// value breaking them can still be sent (and is, by tests of the validation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ExposurePeriod {
    exposure_us: u32,
    period_us: u32,
}
impl ExposurePeriod {
    /// Largest exposure / period in µs (S2 `Exposure::MAXIMUM`).
    pub const MAX_US: u32 = 200_000_000;

    /// Exposure and frame period in µs.
    pub fn new(exposure_us: u32, period_us: u32) -> Result<Self> {
        check_range("ExposurePeriod.exposure_us", exposure_us, 0, Self::MAX_US)?;
        check_range("ExposurePeriod.period_us", period_us, 0, Self::MAX_US)?;
        Ok(ExposurePeriod { exposure_us, period_us })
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
impl Fixed<8> for ExposurePeriod {
    fn to_array(&self) -> [u8; 8] {
        let mut b = [0u8; 8];
        b[..4].copy_from_slice(&self.exposure_us.to_le_bytes());
        b[4..].copy_from_slice(&self.period_us.to_le_bytes());
        b
    }
    fn from_array(b: [u8; 8]) -> Result<Self> {
        Self::new(u32_at(&b, 0), u32_at(&b, 4))
    }
}
fixed_command!(ExposurePeriod, 8, 0x1A29, Some(0x66), "Exposure & frame period", Write);
impl Register for ExposurePeriod {}

/// Pattern LUT control `0x1A31` (I2C 0x75): 4 bytes, each count sent as N − 1.
///
/// byte0 = LUT entries − 1 (1…128), byte1 = repeat (1) / play once (0), byte2 = patterns − 1
/// (1…256; in repeat mode how often TRIG_OUT_2 fires), byte3 = image-LUT entries − 1 (1…64).
///
/// Conflict (§6): TI (S1, S6) sends images − 1; pycrafter4500 sends its `num_images` argument
/// unchanged. Following TI, this type holds the *count*; a pycrafter message with byte3 = 3
/// decodes as 4 images, which is what its 4-entry image LUT then holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct PatternConfig {
    lut_entries: u8,
    /// Repeat the sequence (byte1 = 1) or play it once (0).
    pub repeat: bool,
    patterns: u16,
    images: u8,
}
impl PatternConfig {
    /// LUT entries 1…128, patterns 1…256, image-LUT entries 1…64.
    pub fn new(lut_entries: u32, repeat: bool, patterns: u32, images: u32) -> Result<Self> {
        check_range("PatternConfig.lut_entries", lut_entries, 1, 128)?;
        check_range("PatternConfig.patterns", patterns, 1, 256)?;
        check_range("PatternConfig.images", images, 1, 64)?;
        Ok(PatternConfig {
            lut_entries: lut_entries as u8,
            repeat,
            patterns: patterns as u16,
            images: images as u8,
        })
    }
    /// Number of pattern-LUT entries.
    pub fn lut_entries(&self) -> u32 {
        self.lut_entries as u32
    }
    /// Number of patterns to display.
    pub fn patterns(&self) -> u32 {
        self.patterns as u32
    }
    /// Number of image-LUT entries.
    pub fn images(&self) -> u32 {
        self.images as u32
    }
}
impl Fixed<4> for PatternConfig {
    fn to_array(&self) -> [u8; 4] {
        [self.lut_entries - 1, self.repeat as u8, (self.patterns - 1) as u8, self.images - 1]
    }
    fn from_array(b: [u8; 4]) -> Result<Self> {
        Self::new(
            b[0] as u32 + 1,
            bool_byte("PatternConfig.repeat", b[1])?,
            b[2] as u32 + 1,
            b[3] as u32 + 1,
        )
    }
    fn tolerate(b: &mut [u8; 4]) {
        b[1] = (b[1] != 0) as u8;
    }
}
fixed_command!(PatternConfig, 4, 0x1A31, Some(0x75), "Pattern LUT control", Write);
impl Register for PatternConfig {}

/// Mailbox address `0x1A32` (I2C 0x76): offset 0…127 inside the open LUT.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct MailboxAddress {
    offset: u8,
}
impl MailboxAddress {
    /// Offset 0…127.
    pub fn new(offset: u32) -> Result<Self> {
        check_range("MailboxAddress.offset", offset, 0, 127)?;
        Ok(MailboxAddress { offset: offset as u8 })
    }
    /// The offset.
    pub fn offset(&self) -> u8 {
        self.offset
    }
}
impl Fixed<1> for MailboxAddress {
    fn to_array(&self) -> [u8; 1] {
        [self.offset]
    }
    fn from_array(b: [u8; 1]) -> Result<Self> {
        Self::new(b[0] as u32)
    }
}
fixed_command!(MailboxAddress, 1, 0x1A32, Some(0x76), "Mailbox address", Write);

byte_enum! {
    /// Mailbox control `0x1A33` (I2C 0x77): open one LUT for [`MailboxData`], or close.
    pub enum MailboxControl {
        /// 0: close the mailbox.
        Close = 0,
        /// 1: open the image-index LUT.
        ImageLut = 1,
        /// 2: open the pattern LUT.
        PatternLut = 2,
        /// 3: open the variable-exposure LUT.
        VarExpLut = 3,
    }
}
fixed_command!(MailboxControl, 1, 0x1A33, Some(0x77), "Mailbox control", Write);

/// Mailbox data `0x1A34` (I2C 0x78): bytes for the open LUT from the current offset — image
/// LUT 1 byte per entry, pattern LUT 3 bytes per entry. 1…506 bytes (512-byte message limit).
///
/// The bytes' meaning depends on which mailbox is open, so they are kept raw; see
/// [`MailboxData::patterns`] and [`MailboxData::images`]. Image-LUT quirk (TI only, §3.2):
/// TI's `SendImageLut` sends a 2-entry list in reverse order; this type sends bytes as given.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct MailboxData {
    bytes: heapless::Vec<u8, MAX_PAYLOAD_LEN>,
}
impl MailboxData {
    /// Raw bytes, 1…506.
    pub fn new(bytes: &[u8]) -> Result<Self> {
        check_range("MailboxData length", bytes.len() as u32, 1, MAX_PAYLOAD_LEN as u32)?;
        Ok(MailboxData { bytes: heapless::Vec::from_slice(bytes).unwrap_or_default() })
    }

    /// Image-LUT entries (flash image indexes), 1…64.
    pub fn images(indexes: &[u8]) -> Result<Self> {
        check_range("MailboxData image entries", indexes.len() as u32, 1, 64)?;
        Self::new(indexes)
    }

    /// Pattern-LUT entries, 1…128 (3 bytes each).
    pub fn patterns(entries: &[PatternLutEntry]) -> Result<Self> {
        check_range("MailboxData pattern entries", entries.len() as u32, 1, 128)?;
        let mut bytes = heapless::Vec::new();
        for e in entries {
            // 128 * 3 = 384 ≤ 506: cannot overflow.
            let _ = bytes.extend_from_slice(&e.to_bytes());
        }
        Ok(MailboxData { bytes })
    }

    /// The raw bytes.
    pub fn as_bytes(&self) -> &[u8] {
        &self.bytes
    }

    /// The bytes read as pattern-LUT entries (3 bytes each; a trailing partial entry is an
    /// error item).
    pub fn pattern_entries(&self) -> impl Iterator<Item = Result<PatternLutEntry>> + '_ {
        self.bytes.chunks(3).map(|c| {
            if c.len() == 3 {
                PatternLutEntry::from_bytes([c[0], c[1], c[2]])
            } else {
                Err(Error::Truncated { needed: 3, got: c.len() })
            }
        })
    }
}
impl Payload for MailboxData {
    fn encode(&self, out: &mut [u8]) -> Result<usize> {
        check_buf(out, self.bytes.len())?;
        out[..self.bytes.len()].copy_from_slice(&self.bytes);
        Ok(self.bytes.len())
    }
    fn decode(b: &[u8]) -> Result<Self> {
        if b.is_empty() || b.len() > MAX_PAYLOAD_LEN {
            return Err(Error::PayloadLength {
                command: "Mailbox data",
                got: b.len(),
                min: 1,
                max: MAX_PAYLOAD_LEN,
            });
        }
        Self::new(b)
    }
}
impl super::Command for MailboxData {
    const CODE: u16 = 0x1A34;
    const I2C: Option<u8> = Some(0x78);
    const NAME: &'static str = "Mailbox data";
    const DIRECTION: crate::frame::Direction = crate::frame::Direction::Write;
}
impl Register for MailboxData {}

/// Validate sequence `0x1A1A` (I2C 0x7D) write: one byte 0x00 starts the validation. Poll
/// [`GetValidationStatus`] until bit 7 clears.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ValidateSequence;
impl Fixed<1> for ValidateSequence {
    fn to_array(&self) -> [u8; 1] {
        [0]
    }
    fn from_array(b: [u8; 1]) -> Result<Self> {
        match b[0] {
            0 => Ok(ValidateSequence),
            v => Err(Error::InvalidValue { field: "ValidateSequence", value: v as u32 }),
        }
    }
}
fixed_command!(ValidateSequence, 1, 0x1A1A, Some(0x7D), "Validate sequence", Write);

impl Fixed<1> for ValidationStatus {
    fn to_array(&self) -> [u8; 1] {
        [self.0]
    }
    fn from_array(b: [u8; 1]) -> Result<Self> {
        Ok(ValidationStatus(b[0]))
    }
}
fixed_payload!(ValidationStatus, 1, "Validation status");

read_request! {
    /// Read the validation status `0x1A1A` (bit 7 busy, bits 0–4 results).
    GetValidationStatus => ValidationStatus, 0x1A1A, Some(0x7D), "Validate sequence"
}

bool_command! {
    /// Invert data `0x1A30` (I2C 0x74): `false` normal, `true` inverted.
    InvertData, 0x1A30, Some(0x74), "Invert data"
}

/// TRIG_OUT_1 control `0x1A1D` (I2C 0x6A): invert, rising- and falling-edge delay; 107.2 ns
/// per step, 0x00 = −20.05 µs, 0xBB = 0 µs, 0xD5 = +2.787 µs (maximum).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TrigOut1 {
    /// Active low (true) / active high (false).
    pub invert: bool,
    rising: u8,
    falling: u8,
}
impl TrigOut1 {
    /// Largest delay code.
    pub const MAX_DELAY: u8 = 0xD5;
    /// Delay codes 0…0xD5.
    pub fn new(invert: bool, rising: u8, falling: u8) -> Result<Self> {
        check_range("TrigOut1.rising", rising as u32, 0, Self::MAX_DELAY as u32)?;
        check_range("TrigOut1.falling", falling as u32, 0, Self::MAX_DELAY as u32)?;
        Ok(TrigOut1 { invert, rising, falling })
    }
    /// Rising-edge delay code.
    pub fn rising(&self) -> u8 {
        self.rising
    }
    /// Falling-edge delay code.
    pub fn falling(&self) -> u8 {
        self.falling
    }
}
impl Fixed<3> for TrigOut1 {
    fn to_array(&self) -> [u8; 3] {
        [self.invert as u8, self.rising, self.falling]
    }
    fn from_array(b: [u8; 3]) -> Result<Self> {
        Self::new(bool_byte("TrigOut1.invert", b[0])?, b[1], b[2])
    }
    fn tolerate(b: &mut [u8; 3]) {
        b[0] = (b[0] != 0) as u8;
    }
}
fixed_command!(TrigOut1, 3, 0x1A1D, Some(0x6A), "TRIG_OUT_1 control", Write);
impl Register for TrigOut1 {}

/// TRIG_OUT_2 control `0x1A1E`: invert, rising-edge delay (2 bytes).
///
/// Conflict (§6): TI's current API (S1) and x3d_camera send 2 bytes; the older TI API (S4)
/// sends 3. Following S1, 2 bytes; a 3-byte message does not decode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TrigOut2 {
    /// Active low (true) / active high (false).
    pub invert: bool,
    /// Rising-edge delay code (107.2 ns per step, 0xBB = 0).
    pub rising: u8,
}
impl Fixed<2> for TrigOut2 {
    fn to_array(&self) -> [u8; 2] {
        [self.invert as u8, self.rising]
    }
    fn from_array(b: [u8; 2]) -> Result<Self> {
        Ok(TrigOut2 { invert: bool_byte("TrigOut2.invert", b[0])?, rising: b[1] })
    }
    fn tolerate(b: &mut [u8; 2]) {
        b[0] = (b[0] != 0) as u8;
    }
}
// No I2C sub-address: none of TI's API (its `DLPC350_SetTrigOutConfig` comment gives only
// TRIG_OUT_1's 0x6A for both outputs), the programmer's-guide excerpts, E2E threads or public
// drivers we could consult names one for 0x1A1E, so none is assumed.
fixed_command!(TrigOut2, 2, 0x1A1E, None, "TRIG_OUT_2 control", Write);
impl Register for TrigOut2 {}

/// TRIG_IN_1 delay `0x1A35` (I2C 0x79): u32 LE, bits 18:0 used, 107.2 ns per LSB.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TrigIn1Delay {
    delay: u32,
}
impl TrigIn1Delay {
    /// Largest delay (19 bits).
    pub const MAX: u32 = 0x7_FFFF;
    /// Delay 0…0x7FFFF.
    pub fn new(delay: u32) -> Result<Self> {
        check_range("TrigIn1Delay.delay", delay, 0, Self::MAX)?;
        Ok(TrigIn1Delay { delay })
    }
    /// Delay in 107.2 ns steps.
    pub fn delay(&self) -> u32 {
        self.delay
    }
}
impl Fixed<4> for TrigIn1Delay {
    fn to_array(&self) -> [u8; 4] {
        self.delay.to_le_bytes()
    }
    fn from_array(b: [u8; 4]) -> Result<Self> {
        Self::new(u32::from_le_bytes(b))
    }
}
fixed_command!(TrigIn1Delay, 4, 0x1A35, Some(0x79), "TRIG_IN_1 delay", Write);
impl Register for TrigIn1Delay {}

byte_enum! {
    /// TRIG_IN_2 control `0x1A36` (I2C 0x7A): the edge that advances (trigger mode 2 only).
    pub enum TrigIn2Polarity {
        /// 0: rising edge.
        Rising = 0,
        /// 1: falling edge.
        Falling = 1,
    }
}
fixed_command!(TrigIn2Polarity, 1, 0x1A36, Some(0x7A), "TRIG_IN_2 control", Write);
impl Register for TrigIn2Polarity {}

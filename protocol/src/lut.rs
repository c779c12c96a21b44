//! Pattern-LUT entries and the other sequence building blocks (PROTOCOL.md §3).

use crate::error::{Error, Result, check_range};

/// How a pattern is triggered (LUT entry bits 1:0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum TriggerType {
    /// 0: internal trigger.
    Internal = 0,
    /// 1: external, positive edge.
    ExternalPositive = 1,
    /// 2: external, negative edge.
    ExternalNegative = 2,
    /// 3: no trigger — continue from the previous pattern (keeps full exposure).
    Continue = 3,
}

impl TriggerType {
    /// From the 2-bit field.
    pub fn from_bits(v: u8) -> Result<Self> {
        Ok(match v {
            0 => Self::Internal,
            1 => Self::ExternalPositive,
            2 => Self::ExternalNegative,
            3 => Self::Continue,
            v => return Err(Error::InvalidValue { field: "TriggerType", value: v as u32 }),
        })
    }

    /// True for the two external trigger types.
    pub fn is_external(self) -> bool {
        matches!(self, Self::ExternalPositive | Self::ExternalNegative)
    }
}

/// LED selection of a pattern (LUT entry bits 14:12: b12 red, b13 green, b14 blue).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct LedSelect(u8);

impl LedSelect {
    /// No LED (pass-through), 0.
    pub const NONE: Self = LedSelect(0);
    /// Red, 1.
    pub const RED: Self = LedSelect(1);
    /// Green, 2.
    pub const GREEN: Self = LedSelect(2);
    /// Yellow (red + green), 3.
    pub const YELLOW: Self = LedSelect(3);
    /// Blue, 4.
    pub const BLUE: Self = LedSelect(4);
    /// Magenta (red + blue), 5.
    pub const MAGENTA: Self = LedSelect(5);
    /// Cyan (green + blue), 6.
    pub const CYAN: Self = LedSelect(6);
    /// White (all three), 7.
    pub const WHITE: Self = LedSelect(7);

    /// From the 3-bit field (0…7).
    pub fn new(bits: u8) -> Result<Self> {
        check_range("LedSelect", bits as u32, 0, 7)?;
        Ok(LedSelect(bits))
    }

    /// From individual LEDs.
    pub const fn from_leds(red: bool, green: bool, blue: bool) -> Self {
        LedSelect(red as u8 | (green as u8) << 1 | (blue as u8) << 2)
    }

    /// The 3-bit field.
    pub const fn bits(self) -> u8 {
        self.0
    }

    /// Red LED on.
    pub const fn red(self) -> bool {
        self.0 & 1 != 0
    }

    /// Green LED on.
    pub const fn green(self) -> bool {
        self.0 & 2 != 0
    }

    /// Blue LED on.
    pub const fn blue(self) -> bool {
        self.0 & 4 != 0
    }
}

/// Patterns of depth 1…8 in one 24-bit image (§3.3), indexed by `depth − 1`.
pub const PATTERNS_PER_IMAGE: [u8; 8] = [24, 12, 8, 6, 4, 4, 3, 3];

/// Minimum exposure in µs of a monochrome pattern of depth 1…8 (§3.4; TI SDK, x3d_camera and a
/// MATLAB wrapper agree), indexed by `depth − 1`. The one copy of this table: the sequence
/// planner (`fringe-firmware`) uses it too.
pub const MIN_EXPOSURE_US: [u32; 8] = [235, 700, 1570, 1700, 2000, 2500, 4500, 8333];

/// Bit depth of a pattern, 1…8.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct BitDepth(u8);

impl BitDepth {
    /// A bit depth 1…8.
    pub fn new(depth: u8) -> Result<Self> {
        check_range("BitDepth", depth as u32, 1, 8)?;
        Ok(BitDepth(depth))
    }

    /// The depth in bits.
    pub const fn get(self) -> u8 {
        self.0
    }

    /// Patterns of this depth in one 24-bit image: 24, 12, 8, 6, 4, 4, 3, 3 (§3.3).
    pub const fn patterns_per_image(self) -> u8 {
        PATTERNS_PER_IMAGE[(self.0 - 1) as usize]
    }

    /// Minimum exposure in µs for a monochrome pattern of this depth (§3.4):
    /// 235, 700, 1570, 1700, 2000, 2500, 4500, 8333.
    pub const fn min_exposure_us(self) -> u32 {
        MIN_EXPOSURE_US[(self.0 - 1) as usize]
    }
}

/// One pattern-LUT entry: the 24-bit word of "Table 2-65" (§3.1), sent as 3 bytes LSB first
/// in mailbox 2, or inside a var-exp LUT entry.
///
/// * byte0 = `pattern << 2 | trigger`
/// * byte1 = `led << 4 | depth`
/// * byte2 = `trig_out_prev << 3 | buffer_swap << 2 | insert_black << 1 | invert`
///
/// Pattern numbers: 0…24 are accepted (TI's range check rejects > 24; pattern 24 of 1-bit
/// depth is named "BLACK" by two sources). Whether a number is valid *for its bit depth* is
/// not checked here: the device reports that through the validate command (status bit 1), so
/// the entry can carry it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct PatternLutEntry {
    /// Trigger type (bits 1:0).
    pub trigger: TriggerType,
    pattern: u8,
    depth: BitDepth,
    /// LEDs to light (bits 14:12).
    pub led: LedSelect,
    /// Invert the pattern (bit 16).
    pub invert: bool,
    /// Insert black fill after the pattern (bit 17).
    pub insert_black: bool,
    /// Buffer swap: advance to the next image-LUT entry before this pattern (bit 18).
    pub buffer_swap: bool,
    /// TRIG_OUT_1 stays high from the previous pattern (bit 19).
    pub trig_out_prev: bool,
}

impl PatternLutEntry {
    /// Largest pattern number the encoder accepts (TI's `AddToPatLut` check).
    pub const MAX_PATTERN: u8 = 24;

    /// An entry with the given trigger, pattern number (0…24), depth (1…8) and LEDs; all flag
    /// bits clear.
    pub fn new(trigger: TriggerType, pattern: u8, depth: u8, led: LedSelect) -> Result<Self> {
        check_range("PatternLutEntry.pattern", pattern as u32, 0, Self::MAX_PATTERN as u32)?;
        Ok(PatternLutEntry {
            trigger,
            pattern,
            depth: BitDepth::new(depth)?,
            led,
            invert: false,
            insert_black: false,
            buffer_swap: false,
            trig_out_prev: false,
        })
    }

    /// Sets the invert flag.
    pub fn invert(mut self, on: bool) -> Self {
        self.invert = on;
        self
    }

    /// Sets the insert-black flag.
    pub fn insert_black(mut self, on: bool) -> Self {
        self.insert_black = on;
        self
    }

    /// Sets the buffer-swap flag.
    pub fn buffer_swap(mut self, on: bool) -> Self {
        self.buffer_swap = on;
        self
    }

    /// Sets the TRIG_OUT_1-from-previous flag.
    pub fn trig_out_prev(mut self, on: bool) -> Self {
        self.trig_out_prev = on;
        self
    }

    /// Pattern number (bit-plane group index, §3.3).
    pub fn pattern(&self) -> u8 {
        self.pattern
    }

    /// Bit depth.
    pub fn depth(&self) -> BitDepth {
        self.depth
    }

    /// The 24-bit LUT word.
    pub fn to_word(&self) -> u32 {
        let [b0, b1, b2] = self.to_bytes();
        b0 as u32 | (b1 as u32) << 8 | (b2 as u32) << 16
    }

    /// The 3 wire bytes (LSB first).
    pub fn to_bytes(&self) -> [u8; 3] {
        [
            self.pattern << 2 | self.trigger as u8,
            self.led.0 << 4 | self.depth.0,
            (self.trig_out_prev as u8) << 3
                | (self.buffer_swap as u8) << 2
                | (self.insert_black as u8) << 1
                | self.invert as u8,
        ]
    }

    /// Parses the 3 wire bytes. Reserved bits (15, 23:20) must be 0, depth 1…8, pattern ≤ 24.
    pub fn from_bytes(b: [u8; 3]) -> Result<Self> {
        if b[1] & 0x80 != 0 || b[2] & 0xF0 != 0 {
            return Err(Error::InvalidValue {
                field: "PatternLutEntry reserved bits",
                value: (b[1] as u32 & 0x80) << 8 | (b[2] as u32 & 0xF0) << 16,
            });
        }
        let mut e = Self::new(
            TriggerType::from_bits(b[0] & 3)?,
            b[0] >> 2,
            b[1] & 0x0F,
            LedSelect((b[1] >> 4) & 7),
        )?;
        e.invert = b[2] & 1 != 0;
        e.insert_black = b[2] & 2 != 0;
        e.buffer_swap = b[2] & 4 != 0;
        e.trig_out_prev = b[2] & 8 != 0;
        Ok(e)
    }

    /// Parses a 24-bit LUT word (bits above 23 must be 0).
    pub fn from_word(w: u32) -> Result<Self> {
        if w > 0xFF_FFFF {
            return Err(Error::InvalidValue { field: "PatternLutEntry word", value: w });
        }
        Self::from_bytes([w as u8, (w >> 8) as u8, (w >> 16) as u8])
    }

    /// True if the pattern number is valid for the bit depth (`< patterns_per_image`).
    pub fn pattern_fits_depth(&self) -> bool {
        self.pattern < self.depth.patterns_per_image()
    }
}

/// Status byte of the validate command (`0x1A1A` read), §2.4.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ValidationStatus(pub u8);

impl ValidationStatus {
    /// b0: exposure or frame period invalid.
    pub const EXPOSURE_INVALID: u8 = 0x01;
    /// b1: pattern number(s) in the LUT invalid.
    pub const PATTERN_INVALID: u8 = 0x02;
    /// b2 (warning): continuous TRIG_OUT_1 request or overlapping black sectors.
    pub const TRIG_OUT_OVERLAP: u8 = 0x04;
    /// b3 (warning): black not inserted before an externally triggered pattern.
    pub const BLACK_NOT_INSERTED: u8 = 0x08;
    /// b4 (warning): frame period − exposure < 230 µs.
    pub const PERIOD_MARGIN: u8 = 0x10;
    /// b7: validation still running (poll until clear).
    pub const BUSY: u8 = 0x80;
    /// Bits that make the sequence unusable (b0, b1).
    pub const ERRORS: u8 = 0x03;
    /// Warning bits (b2, b3, b4).
    pub const WARNINGS: u8 = 0x1C;

    /// Validation still running.
    pub fn busy(self) -> bool {
        self.0 & Self::BUSY != 0
    }

    /// No error bit set (warnings allowed) and not busy.
    pub fn is_ok(self) -> bool {
        self.0 & (Self::ERRORS | Self::BUSY) == 0
    }

    /// Human-readable meaning of each set bit.
    pub fn reasons(self) -> impl Iterator<Item = &'static str> {
        const TEXT: [(u8, &str); 6] = [
            (0x01, "exposure or frame period invalid"),
            (0x02, "pattern number(s) in the LUT invalid"),
            (0x04, "warning: continuous TRIG_OUT_1 request or overlapping black sectors"),
            (0x08, "warning: black not inserted before an externally triggered pattern"),
            (0x10, "warning: frame period - exposure < 230 us"),
            (0x80, "validation still running"),
        ];
        TEXT.into_iter().filter(move |(b, _)| self.0 & b != 0).map(|(_, t)| t)
    }
}

/// Minimum difference between frame period and exposure when they differ (230 µs, §3.4).
pub const PERIOD_DIFFERENCE_MIN_US: u32 = 230;
/// Maximum entries of the fixed-exposure pattern LUT.
pub const MAX_PATTERN_LUT_ENTRIES: usize = 128;
/// Maximum entries of the fixed-exposure image LUT.
pub const MAX_IMAGE_LUT_ENTRIES: usize = 64;
/// Maximum patterns to display (fixed exposure).
pub const MAX_PATTERNS: usize = 256;
/// Maximum entries of the variable-exposure pattern LUT.
pub const MAX_VAR_EXP_LUT_ENTRIES: usize = 1824;
/// Maximum entries of the variable-exposure image LUT.
pub const MAX_VAR_EXP_IMAGE_ENTRIES: usize = 256;

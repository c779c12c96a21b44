//! Display mode, input source and video path (PROTOCOL.md §2.2).

use super::{Fixed, Register, bool_command, byte_enum, fixed_command, fixed_payload, u16_at};
use crate::command::{read_request, u32_at};
use crate::error::{Error, Result, check_range};

byte_enum! {
    /// Display mode `0x1A1B`: video, or pattern (structured-light) mode.
    pub enum DisplayMode {
        /// 0: video mode.
        Video = 0,
        /// 1: pattern mode (912×1140 1–8-bit images, image processing bypassed).
        Pattern = 1,
    }
}
// I2C 0x69: DLPC350 Programmer's Guide §4.2 example as quoted on TI's E2E forum (thread
// 311314: "0x69 … pattern mode"), the same sub-address the DLPC900 guide gives for 0x1A1B.
fixed_command!(DisplayMode, 1, 0x1A1B, Some(0x69), "Display mode", Write);
impl Register for DisplayMode {}

byte_enum! {
    /// Input source (bits 2:0 of `0x1A00`).
    pub enum Source {
        /// 0: parallel port (RGB / YCrCb).
        Parallel = 0,
        /// 1: internal test pattern.
        TestPattern = 1,
        /// 2: flash images.
        Flash = 2,
        /// 3: FPD-link.
        FpdLink = 3,
    }
}

byte_enum! {
    /// Parallel port width (bits 5:3 of `0x1A00`).
    pub enum ParallelWidth {
        /// 0: 30 bit.
        Bits30 = 0,
        /// 1: 24 bit.
        Bits24 = 1,
        /// 2: 20 bit.
        Bits20 = 2,
        /// 3: 16 bit.
        Bits16 = 3,
        /// 4: 10 bit.
        Bits10 = 4,
        /// 5: 8 bit.
        Bits8 = 5,
    }
}

/// Input source select `0x1A00` (I2C 0x00). Bits 7:6 are reserved (must be 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct InputSource {
    /// Source, bits 2:0.
    pub source: Source,
    /// Parallel port width, bits 5:3.
    pub width: ParallelWidth,
}
impl Fixed<1> for InputSource {
    const RESERVED: [u8; 1] = [0xC0];
    fn to_array(&self) -> [u8; 1] {
        [self.source as u8 | (self.width as u8) << 3]
    }
    fn from_array(b: [u8; 1]) -> Result<Self> {
        if b[0] & 0xC0 != 0 {
            return Err(Error::InvalidValue { field: "InputSource", value: b[0] as u32 });
        }
        Ok(InputSource {
            source: Source::from_u8(b[0] & 7)?,
            width: ParallelWidth::from_u8((b[0] >> 3) & 7)?,
        })
    }
}
fixed_command!(InputSource, 1, 0x1A00, Some(0x00), "Input source select", Write);
impl Register for InputSource {}

byte_enum! {
    /// Pixel format `0x1A02` (I2C 0x02).
    pub enum PixelFormat {
        /// 0: RGB 4:4:4 (30-bit).
        Rgb444 = 0,
        /// 1: YCrCb 4:4:4.
        YCrCb444 = 1,
        /// 2: YCrCb 4:2:2.
        YCrCb422 = 2,
    }
}
fixed_command!(PixelFormat, 1, 0x1A02, Some(0x02), "Pixel format", Write);
impl Register for PixelFormat {}

byte_enum! {
    /// Port clock `0x1A03` (I2C 0x03).
    pub enum PortClock {
        /// 0: port 1 clock A.
        A = 0,
        /// 1: port 1 clock B.
        B = 1,
        /// 2: port 1 clock C.
        C = 2,
    }
}
fixed_command!(PortClock, 1, 0x1A03, Some(0x03), "Port clock", Write);
impl Register for PortClock {}

/// Data channel swap `0x1A37` (I2C 0x04): b7 port (0 parallel, 1 FPD-link), bits 2:0 swap
/// ABC → 0 ABC, 1 CAB, 2 BCA, 3 ACB, 4 BAC, 5 CBA (A = green, B = red, C = blue).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct DataChannelSwap {
    /// `true` = FPD-link port, `false` = parallel.
    pub fpd_port: bool,
    swap: u8,
}
impl DataChannelSwap {
    /// Swap code 0…5.
    pub fn new(fpd_port: bool, swap: u8) -> Result<Self> {
        check_range("DataChannelSwap.swap", swap as u32, 0, 5)?;
        Ok(DataChannelSwap { fpd_port, swap })
    }
    /// Swap code.
    pub fn swap(&self) -> u8 {
        self.swap
    }
}
impl Fixed<1> for DataChannelSwap {
    const RESERVED: [u8; 1] = [0x78];
    fn to_array(&self) -> [u8; 1] {
        [(self.fpd_port as u8) << 7 | self.swap]
    }
    fn from_array(b: [u8; 1]) -> Result<Self> {
        if b[0] & 0x78 != 0 {
            return Err(Error::InvalidValue { field: "DataChannelSwap", value: b[0] as u32 });
        }
        Self::new(b[0] & 0x80 != 0, b[0] & 7)
    }
}
fixed_command!(DataChannelSwap, 1, 0x1A37, Some(0x04), "Data channel swap", Write);
impl Register for DataChannelSwap {}

/// FPD mode and field select `0x1A04` (I2C 0x05): bits 7:6 pixel mapping, b3 swap polarity,
/// bits 2:0 field-signal select.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FpdMode {
    mapping: u8,
    /// Swap polarity (b3).
    pub swap_polarity: bool,
    field_select: u8,
}
impl FpdMode {
    /// Pixel mapping 0…3, field select 0…7.
    pub fn new(mapping: u8, swap_polarity: bool, field_select: u8) -> Result<Self> {
        check_range("FpdMode.mapping", mapping as u32, 0, 3)?;
        check_range("FpdMode.field_select", field_select as u32, 0, 7)?;
        Ok(FpdMode { mapping, swap_polarity, field_select })
    }
    /// Pixel mapping mode.
    pub fn mapping(&self) -> u8 {
        self.mapping
    }
    /// Field-signal select.
    pub fn field_select(&self) -> u8 {
        self.field_select
    }
}
impl Fixed<1> for FpdMode {
    const RESERVED: [u8; 1] = [0x30];
    fn to_array(&self) -> [u8; 1] {
        [self.mapping << 6 | (self.swap_polarity as u8) << 3 | self.field_select]
    }
    fn from_array(b: [u8; 1]) -> Result<Self> {
        if b[0] & 0x30 != 0 {
            return Err(Error::InvalidValue { field: "FpdMode", value: b[0] as u32 });
        }
        Self::new(b[0] >> 6, b[0] & 8 != 0, b[0] & 7)
    }
}
fixed_command!(FpdMode, 1, 0x1A04, Some(0x05), "FPD mode / field", Write);
impl Register for FpdMode {}

byte_enum! {
    /// Internal test pattern `0x1203` (I2C 0x0A). A reply is read as TI does, `& 0x0F`.
    pub enum TestPattern {
        /// 0: solid field.
        Solid = 0,
        /// 1: horizontal ramp.
        HorizontalRamp = 1,
        /// 2: vertical ramp.
        VerticalRamp = 2,
        /// 3: horizontal lines.
        HorizontalLines = 3,
        /// 4: diagonal lines.
        DiagonalLines = 4,
        /// 5: vertical lines.
        VerticalLines = 5,
        /// 6: grid.
        Grid = 6,
        /// 7: checkerboard.
        Checkerboard = 7,
        /// 8: RGB ramp.
        RgbRamp = 8,
        /// 9: colour bars.
        ColorBars = 9,
        /// 10: step bars.
        StepBars = 10,
    }
    reply = test_pattern_reply
}

/// TI's reading of a test-pattern reply: bits 3:0.
fn test_pattern_reply(b: u8) -> u8 {
    b & 0x0F
}
fixed_command!(TestPattern, 1, 0x1203, Some(0x0A), "Test pattern select", Write);
impl Register for TestPattern {}

/// Test pattern colours `0x1204` (I2C 0x1A): foreground R, G, B then background R, G, B, each
/// a 10-bit value (0…0x3FF) as u16 LE.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TestPatternColor {
    foreground: [u16; 3],
    background: [u16; 3],
}
impl TestPatternColor {
    /// Colours as R, G, B, each ≤ 0x3FF.
    pub fn new(foreground: [u16; 3], background: [u16; 3]) -> Result<Self> {
        for v in foreground {
            check_range("TestPatternColor.foreground", v as u32, 0, 0x3FF)?;
        }
        for v in background {
            check_range("TestPatternColor.background", v as u32, 0, 0x3FF)?;
        }
        Ok(TestPatternColor { foreground, background })
    }
    /// Foreground R, G, B.
    pub fn foreground(&self) -> [u16; 3] {
        self.foreground
    }
    /// Background R, G, B.
    pub fn background(&self) -> [u16; 3] {
        self.background
    }
}
impl Fixed<12> for TestPatternColor {
    fn to_array(&self) -> [u8; 12] {
        let mut b = [0u8; 12];
        for (i, v) in self.foreground.iter().chain(self.background.iter()).enumerate() {
            b[2 * i..2 * i + 2].copy_from_slice(&v.to_le_bytes());
        }
        b
    }
    fn from_array(b: [u8; 12]) -> Result<Self> {
        let v = |i: usize| u16_at(&b, 2 * i);
        Self::new([v(0), v(1), v(2)], [v(3), v(4), v(5)])
    }
}
fixed_command!(TestPatternColor, 12, 0x1204, Some(0x1A), "Test pattern color", Write);
impl Register for TestPatternColor {}

/// Load image `0x1A39` (I2C 0x7F): flash image index to load and display (video/flash source).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct LoadImage {
    /// Flash image index.
    pub index: u8,
}
impl Fixed<1> for LoadImage {
    fn to_array(&self) -> [u8; 1] {
        [self.index]
    }
    fn from_array(b: [u8; 1]) -> Result<Self> {
        Ok(LoadImage { index: b[0] })
    }
}
fixed_command!(LoadImage, 1, 0x1A39, Some(0x7F), "Load image", Write);
impl Register for LoadImage {}

/// Image load timing `0x1A3A` (write): measure loading `count` images from `start`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ImageLoadTiming {
    /// First image index.
    pub start: u8,
    /// Number of images.
    pub count: u8,
}
impl Fixed<2> for ImageLoadTiming {
    fn to_array(&self) -> [u8; 2] {
        [self.start, self.count]
    }
    fn from_array(b: [u8; 2]) -> Result<Self> {
        Ok(ImageLoadTiming { start: b[0], count: b[1] })
    }
}
fixed_command!(ImageLoadTiming, 2, 0x1A3A, None, "Image load timing", Write);

/// Measured image load time in ticks (reply of `0x1A3A` read); ms = ticks / 18667.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ImageLoadTime(pub u32);
impl ImageLoadTime {
    /// Milliseconds.
    pub fn ms(self) -> f32 {
        self.0 as f32 / 18667.0
    }
}
impl Fixed<4> for ImageLoadTime {
    fn to_array(&self) -> [u8; 4] {
        self.0.to_le_bytes()
    }
    fn from_array(b: [u8; 4]) -> Result<Self> {
        Ok(ImageLoadTime(u32_at(&b, 0)))
    }
}
fixed_payload!(ImageLoadTime, 4, "Image load timing");

read_request! {
    /// Read the measured image load time `0x1A3A`.
    GetImageLoadTime => ImageLoadTime, 0x1A3A, None, "Image load timing"
}

bool_command! {
    /// Long-axis flip `0x1008` (I2C 0x08).
    LongAxisFlip, 0x1008, Some(0x08), "Long-axis flip"
}
impl Register for LongAxisFlip {}

bool_command! {
    /// Short-axis flip `0x1009` (I2C 0x09).
    ShortAxisFlip, 0x1009, Some(0x09), "Short-axis flip"
}
impl Register for ShortAxisFlip {}

/// A rectangle: first pixel, first line, pixels per line, lines per frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Rect {
    /// First pixel.
    pub x: u16,
    /// First line.
    pub y: u16,
    /// Pixels per line.
    pub width: u16,
    /// Lines per frame.
    pub height: u16,
}

/// Display (crop and output area) `0x1000` (I2C 0x7E): crop rectangle then display
/// rectangle; both within 1280×800.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct DisplayArea {
    crop: Rect,
    display: Rect,
}
impl DisplayArea {
    /// Largest width.
    pub const MAX_WIDTH: u16 = 1280;
    /// Largest height.
    pub const MAX_HEIGHT: u16 = 800;

    /// Both rectangles must lie within 1280×800.
    pub fn new(crop: Rect, display: Rect) -> Result<Self> {
        for (r, fx, fy) in [
            (crop, "DisplayArea.crop x+width", "DisplayArea.crop y+height"),
            (display, "DisplayArea.display x+width", "DisplayArea.display y+height"),
        ] {
            check_range(fx, r.x as u32 + r.width as u32, 0, Self::MAX_WIDTH as u32)?;
            check_range(fy, r.y as u32 + r.height as u32, 0, Self::MAX_HEIGHT as u32)?;
        }
        Ok(DisplayArea { crop, display })
    }
    /// Crop rectangle.
    pub fn crop(&self) -> Rect {
        self.crop
    }
    /// Display rectangle.
    pub fn display(&self) -> Rect {
        self.display
    }
}
impl Fixed<16> for DisplayArea {
    fn to_array(&self) -> [u8; 16] {
        let mut b = [0u8; 16];
        let c = self.crop;
        let d = self.display;
        for (i, v) in
            [c.x, c.y, c.width, c.height, d.x, d.y, d.width, d.height].into_iter().enumerate()
        {
            b[2 * i..2 * i + 2].copy_from_slice(&v.to_le_bytes());
        }
        b
    }
    fn from_array(b: [u8; 16]) -> Result<Self> {
        let v = |i: usize| u16_at(&b, 2 * i);
        Self::new(
            Rect { x: v(0), y: v(1), width: v(2), height: v(3) },
            Rect { x: v(4), y: v(5), width: v(6), height: v(7) },
        )
    }
}
fixed_command!(DisplayArea, 16, 0x1000, Some(0x7E), "Display (crop/output)", Write);
impl Register for DisplayArea {}

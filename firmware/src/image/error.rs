//! Errors of the image parser and builder: every one names where (offset) and what (field).

use core::fmt;

/// The part of the image an error refers to, with its file offset (= flash offset from
/// `0xF9000000`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Place {
    /// The image as a whole.
    Image,
    /// The flash table at this offset.
    FlashTable(u32),
    /// The splash block (signatures + blob table) at this offset.
    SplashBlock(u32),
    /// Splash blob `index` (header + data) at `offset`.
    SplashBlob {
        /// Blob index (= flash image index).
        index: u16,
        /// File offset of the blob.
        offset: u32,
    },
    /// The application configuration at this offset.
    AppConfig(u32),
}

impl fmt::Display for Place {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Place::Image => f.write_str("image"),
            Place::FlashTable(o) => write!(f, "flash table at 0x{o:X}"),
            Place::SplashBlock(o) => write!(f, "splash block at 0x{o:X}"),
            Place::SplashBlob { index, offset } => write!(f, "splash blob {index} at 0x{offset:X}"),
            Place::AppConfig(o) => write!(f, "application config at 0x{o:X}"),
        }
    }
}

/// What is wrong inside an RLE-compressed splash stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum RleProblem {
    /// The data ended before the end-of-image marker `00 01`.
    MissingEndOfImage,
    /// A run or literal would put more pixels on a line than the image width.
    LineOverflow {
        /// Line (row) number.
        line: u32,
    },
    /// An end-of-line marker came before the line was complete.
    ShortLine {
        /// Line (row) number.
        line: u32,
        /// Pixels decoded on that line.
        pixels: u32,
    },
    /// More lines than the header height.
    TooManyLines,
    /// End-of-image marker before all lines were decoded.
    EarlyEnd {
        /// Lines decoded.
        lines: u32,
    },
    /// Control `00 N` with N < 2 other than the markers (cannot happen) or a truncated run.
    Truncated,
}

impl fmt::Display for RleProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            RleProblem::MissingEndOfImage => f.write_str("no end-of-image marker (00 01)"),
            RleProblem::LineOverflow { line } => {
                write!(f, "line {line} has more pixels than the image width")
            }
            RleProblem::ShortLine { line, pixels } => {
                write!(f, "line {line} ends after {pixels} pixels, short of the image width")
            }
            RleProblem::TooManyLines => f.write_str("more lines than the header height"),
            RleProblem::EarlyEnd { lines } => {
                write!(f, "end-of-image marker after only {lines} lines")
            }
            RleProblem::Truncated => f.write_str("run or literal cut off by the end of the data"),
        }
    }
}

/// An error of the firmware-image parser or builder.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum ImageError {
    /// A field lies (partly) beyond the end of the image.
    #[error(
        "{place}: {field} needs bytes up to 0x{end:X} but the image is only 0x{len:X} bytes long"
    )]
    Truncated {
        /// Where.
        place: Place,
        /// Which field.
        field: &'static str,
        /// End offset the field needs.
        end: u64,
        /// Image length.
        len: usize,
    },
    /// A signature does not match.
    #[error("{place}: {field} is 0x{found:08X}, expected {expected}")]
    Signature {
        /// Where.
        place: Place,
        /// Which field.
        field: &'static str,
        /// Value found.
        found: u32,
        /// Expected value, as text.
        expected: &'static str,
    },
    /// A field has a value the format does not allow.
    #[error("{place}: {field} is {found}, expected {expected}")]
    Value {
        /// Where.
        place: Place,
        /// Which field.
        field: &'static str,
        /// Value found.
        found: u64,
        /// What is allowed, as text.
        expected: &'static str,
    },
    /// A field exceeds a numeric limit.
    #[error("{place}: {field} is {found}, the limit is {max}")]
    Limit {
        /// Where.
        place: Place,
        /// Which field.
        field: &'static str,
        /// Value found.
        found: u64,
        /// Largest allowed value.
        max: u64,
    },
    /// An address field points outside the allowed range.
    #[error("{place}: {field} 0x{address:08X} is outside 0x{start:08X}..0x{end:08X}")]
    Address {
        /// Where.
        place: Place,
        /// Which field.
        field: &'static str,
        /// Address found.
        address: u32,
        /// Allowed range start (inclusive).
        start: u32,
        /// Allowed range end (exclusive).
        end: u32,
    },
    /// The RLE stream of a splash image is malformed.
    #[error("{place}: RLE data at data offset {pos}: {problem}")]
    Rle {
        /// Where.
        place: Place,
        /// Byte position inside the data (after the 32-byte header).
        pos: u32,
        /// What is wrong.
        problem: RleProblem,
    },
    /// A caller-supplied output buffer is too small.
    #[error("output buffer holds {have} bytes, {need} needed")]
    BufferTooSmall {
        /// Bytes needed.
        need: usize,
        /// Bytes available.
        have: usize,
    },
    /// Pixel data does not match the stated size.
    #[error("pixel data has {found} values, {width}x{height} needs {need}")]
    PixelCount {
        /// Width.
        width: u16,
        /// Height.
        height: u16,
        /// Values given.
        found: usize,
        /// Values needed.
        need: usize,
    },
    /// 4-line compression was forced on an image whose rows do not repeat every 4 lines.
    #[error("4-line compression needs line r == line r+4 for every r; line {row} differs from line {}", row + 4)]
    NotFourLinePeriodic {
        /// First row that differs from row + 4.
        row: u32,
    },
    /// A splash image is too large for a u32 byte count, or the image exceeds the limit.
    #[error("{what} is {size} bytes, the limit is {max}")]
    TooLarge {
        /// What is too large.
        what: &'static str,
        /// Its size.
        size: u64,
        /// The limit.
        max: u64,
    },
    /// A splash index is out of range.
    #[error("splash index {index} does not exist (the image has {count})")]
    NoSuchSplash {
        /// Index asked for.
        index: usize,
        /// Number of splash slots.
        count: usize,
    },
    /// The application configuration follows no layout this crate knows.
    #[error(
        "{place}: unknown application-config layout: the USB serial (UTF-16 \"LCR…\") is neither at byte 29656 (v4.0 layout) nor at 29658 (v4.4 layout) alone; refusing to read or write the startup sequence of an unknown firmware release"
    )]
    UnknownConfigLayout {
        /// Where.
        place: Place,
    },
    /// A startup-sequence field is outside its range.
    #[error("startup sequence: {field} is {found}, allowed {min}..={max}")]
    Sequence {
        /// Which field.
        field: &'static str,
        /// Value given.
        found: u64,
        /// Smallest allowed.
        min: u64,
        /// Largest allowed.
        max: u64,
    },
}

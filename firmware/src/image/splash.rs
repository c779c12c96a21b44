//! Splash images: the 32-byte "Splc" header, pixel layouts and the three compressions
//! (PROTOCOL.md §4.4), encoding into and decoding from caller buffers.
//!
//! Pixels are handled in the order the flash stores them: three bytes **B, R, G** per pixel
//! (byte 0 = bit planes 16–23, byte 1 = planes 8–15, byte 2 = planes 0–7), rows top-down.
//! [`Composite::from_rgb`] takes `0x00RRGGBB` words instead and reorders.

use super::error::{ImageError, Place, RleProblem};

/// `"Splc"` as a little-endian u32.
pub const SPLASH_SIGNATURE: u32 = 0x636C_7053;
/// Size of the splash header.
pub const SPLASH_HEADER_SIZE: usize = 32;
/// Width of pattern-mode images (DMD columns).
pub const PATTERN_WIDTH: u16 = 912;
/// Height of pattern-mode images (DMD rows).
pub const PATTERN_HEIGHT: u16 = 1140;

/// Compression of a splash image as stored in header byte 25.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Compression {
    /// 0: every line stored.
    None,
    /// 1: run-length encoded per line.
    Rle,
    /// 4: only the first four lines stored; the device repeats them down the image.
    FourLine,
}

impl Compression {
    /// Header byte value.
    pub fn code(self) -> u8 {
        match self {
            Compression::None => 0,
            Compression::Rle => 1,
            Compression::FourLine => 4,
        }
    }

    /// From the header byte.
    pub fn from_code(code: u8) -> Option<Compression> {
        match code {
            0 => Some(Compression::None),
            1 => Some(Compression::Rle),
            4 => Some(Compression::FourLine),
            _ => None,
        }
    }

    /// Short name (`none`, `rle`, `4-line`).
    pub fn name(self) -> &'static str {
        match self {
            Compression::None => "none",
            Compression::Rle => "rle",
            Compression::FourLine => "4-line",
        }
    }
}

/// Which compression the encoder should use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CompressionChoice {
    /// The smallest valid one: 4-line when the image repeats every 4 lines (always the smallest
    /// then), else RLE when smaller than raw, else raw.
    #[default]
    Auto,
    /// Exactly this one (4-line fails with [`ImageError::NotFourLinePeriodic`] when invalid).
    Force(Compression),
}

/// The 32-byte splash header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SplashHeader {
    /// Width in pixels.
    pub width: u16,
    /// Height in pixels.
    pub height: u16,
    /// Bytes of data after the header.
    pub byte_count: u32,
    /// Sub-image offset, `0xFFFFFFFF` = none.
    pub subimage_offset: u32,
    /// Sub-image end, `0xFFFFFFFF` = none.
    pub subimage_end: u32,
    /// Background colour `0x00RRGGBB`.
    pub background: u32,
    /// Pixel format, 1 = 24-bit packed (the only one supported).
    pub pixel_format: u8,
    /// Compression.
    pub compression: Compression,
    /// Byte order, 1 (B,R,G per pixel).
    pub byte_order: u8,
    /// Chroma order, 0.
    pub chroma_order: u8,
    /// Pad bytes 28..32 (meaning unknown; TI images hold `74 04 00 00`); kept as found.
    pub pad: u32,
}

/// Pad value of TI's shipped splash headers; used for new headers.
pub const TI_HEADER_PAD: u32 = 0x0000_0474;

impl SplashHeader {
    /// Header of a new 24-bit image.
    pub fn new(width: u16, height: u16, compression: Compression, byte_count: u32) -> Self {
        SplashHeader {
            width,
            height,
            byte_count,
            subimage_offset: u32::MAX,
            subimage_end: u32::MAX,
            background: 0,
            pixel_format: 1,
            compression,
            byte_order: 1,
            chroma_order: 0,
            pad: TI_HEADER_PAD,
        }
    }

    /// Parses and checks a header (`bytes` = at least 32 bytes; `place` names the blob).
    pub fn parse(bytes: &[u8], place: Place) -> Result<SplashHeader, ImageError> {
        if bytes.len() < SPLASH_HEADER_SIZE {
            return Err(ImageError::Value {
                place,
                field: "blob size",
                found: bytes.len() as u64,
                expected: "at least 32 (the splash header)",
            });
        }
        let w = |o: usize| u32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
        let sig = w(0);
        if sig != SPLASH_SIGNATURE {
            return Err(ImageError::Signature {
                place,
                field: "header signature",
                found: sig,
                expected: "'Splc'",
            });
        }
        let width = u16::from_le_bytes([bytes[4], bytes[5]]);
        let height = u16::from_le_bytes([bytes[6], bytes[7]]);
        if width == 0 || height == 0 {
            return Err(ImageError::Value {
                place,
                field: if width == 0 { "width" } else { "height" },
                found: 0,
                expected: "at least 1",
            });
        }
        if bytes[24] != 1 {
            return Err(ImageError::Value {
                place,
                field: "pixel format",
                found: bytes[24] as u64,
                expected: "1 (24-bit packed)",
            });
        }
        let compression = Compression::from_code(bytes[25]).ok_or(ImageError::Value {
            place,
            field: "compression",
            found: bytes[25] as u64,
            expected: "0 (none), 1 (RLE) or 4 (4-line)",
        })?;
        Ok(SplashHeader {
            width,
            height,
            byte_count: w(8),
            subimage_offset: w(12),
            subimage_end: w(16),
            background: w(20),
            pixel_format: bytes[24],
            compression,
            byte_order: bytes[26],
            chroma_order: bytes[27],
            pad: w(28),
        })
    }

    /// The 32 header bytes.
    pub fn to_bytes(&self) -> [u8; SPLASH_HEADER_SIZE] {
        let mut b = [0u8; SPLASH_HEADER_SIZE];
        b[0..4].copy_from_slice(&SPLASH_SIGNATURE.to_le_bytes());
        b[4..6].copy_from_slice(&self.width.to_le_bytes());
        b[6..8].copy_from_slice(&self.height.to_le_bytes());
        b[8..12].copy_from_slice(&self.byte_count.to_le_bytes());
        b[12..16].copy_from_slice(&self.subimage_offset.to_le_bytes());
        b[16..20].copy_from_slice(&self.subimage_end.to_le_bytes());
        b[20..24].copy_from_slice(&self.background.to_le_bytes());
        b[24] = self.pixel_format;
        b[25] = self.compression.code();
        b[26] = self.byte_order;
        b[27] = self.chroma_order;
        b[28..32].copy_from_slice(&self.pad.to_le_bytes());
        b
    }

    /// Bytes of the decoded image (`width·height·3`, no line padding).
    pub fn decoded_len(&self) -> usize {
        self.width as usize * self.height as usize * 3
    }

    /// Checks `data` (the bytes after the header) and, when `out` is given, decodes into it
    /// (B,R,G per pixel, rows top-down, `width·3` bytes per row, see [`Self::decoded_len`]).
    pub fn decode(
        &self,
        data: &[u8],
        out: Option<&mut [u8]>,
        place: Place,
    ) -> Result<(), ImageError> {
        let w = self.width as usize;
        let h = self.height as usize;
        let row = w * 3;
        let line = line_length(self.width);
        if let Some(o) = &out
            && o.len() < w * h * 3
        {
            return Err(ImageError::BufferTooSmall { need: w * h * 3, have: o.len() });
        }
        match self.compression {
            Compression::None => {
                let need = line * h;
                if data.len() != need {
                    return Err(ImageError::Value {
                        place,
                        field: "data size of uncompressed image",
                        found: data.len() as u64,
                        expected: "height x line length (width x 3 rounded up to 4)",
                    });
                }
                if let Some(o) = out {
                    for y in 0..h {
                        o[y * row..(y + 1) * row].copy_from_slice(&data[y * line..y * line + row]);
                    }
                }
                Ok(())
            }
            Compression::FourLine => {
                if data.len() != 4 * line {
                    return Err(ImageError::Value {
                        place,
                        field: "data size of 4-line image",
                        found: data.len() as u64,
                        expected: "4 x line length (width x 3 rounded up to 4)",
                    });
                }
                if let Some(o) = out {
                    for y in 0..h {
                        let src = (y % 4) * line;
                        o[y * row..(y + 1) * row].copy_from_slice(&data[src..src + row]);
                    }
                }
                Ok(())
            }
            Compression::Rle => rle_decode(data, self.width, self.height, out, place),
        }
    }
}

/// Stored line length: `width·3` rounded up to a multiple of 4.
pub fn line_length(width: u16) -> usize {
    (width as usize * 3).div_ceil(4) * 4
}

fn rle_decode(
    data: &[u8],
    width: u16,
    height: u16,
    mut out: Option<&mut [u8]>,
    place: Place,
) -> Result<(), ImageError> {
    let w = width as u32;
    let h = height as u32;
    let mut s = 0usize;
    let mut y = 0u32;
    let mut x = 0u32;
    let err = |pos: usize, problem| ImageError::Rle { place, pos: pos as u32, problem };
    loop {
        if s + 2 > data.len() {
            return Err(err(s, RleProblem::MissingEndOfImage));
        }
        let ctrl = data[s];
        let arg = data[s + 1];
        if ctrl == 0 {
            match arg {
                1 => {
                    // End of image: every line must be complete.
                    if y != h || x != 0 {
                        return Err(err(s, RleProblem::EarlyEnd { lines: y }));
                    }
                    return Ok(());
                }
                0 => {
                    if y >= h {
                        return Err(err(s, RleProblem::TooManyLines));
                    }
                    if x != w {
                        return Err(err(s, RleProblem::ShortLine { line: y, pixels: x }));
                    }
                    s += 2;
                    s = s.div_ceil(4) * 4;
                    y += 1;
                    x = 0;
                }
                n => {
                    let n = n as u32;
                    let bytes = 3 * n as usize;
                    if s + 2 + bytes > data.len() {
                        return Err(err(s, RleProblem::Truncated));
                    }
                    if y >= h {
                        return Err(err(s, RleProblem::TooManyLines));
                    }
                    if x + n > w {
                        return Err(err(s, RleProblem::LineOverflow { line: y }));
                    }
                    if let Some(o) = out.as_deref_mut() {
                        let at = (y as usize * w as usize + x as usize) * 3;
                        o[at..at + bytes].copy_from_slice(&data[s + 2..s + 2 + bytes]);
                    }
                    x += n;
                    s += 2 + bytes;
                }
            }
        } else {
            let n = ctrl as u32;
            if s + 4 > data.len() {
                return Err(err(s, RleProblem::Truncated));
            }
            if y >= h {
                return Err(err(s, RleProblem::TooManyLines));
            }
            if x + n > w {
                return Err(err(s, RleProblem::LineOverflow { line: y }));
            }
            if let Some(o) = out.as_deref_mut() {
                let px = [data[s + 1], data[s + 2], data[s + 3]];
                let at = (y as usize * w as usize + x as usize) * 3;
                for p in o[at..at + 3 * n as usize].chunks_exact_mut(3) {
                    p.copy_from_slice(&px);
                }
            }
            x += n;
            s += 4;
        }
    }
}

/// Where the pixels of a [`Composite`] come from.
#[derive(Debug, Clone, Copy)]
pub enum PixelData<'a> {
    /// One `0x00RRGGBB` word per pixel, rows top-down.
    Rgb(&'a [u32]),
    /// Three bytes per pixel in stored order B, R, G, rows top-down, `width·3` per row.
    Brg(&'a [u8]),
    /// One bit-plane word per pixel (bit n = plane n: G0–G7 = bits 0–7, R0–R7 = 8–15,
    /// B0–B7 = 16–23), as the sequence planner's composites
    /// (`crate::sequence::composite::pack_all`) hold them.
    Planes(&'a [u32]),
}

/// A 24-bit image to store as a splash image (a composite of bit planes, or a plain image).
#[derive(Debug, Clone, Copy)]
pub struct Composite<'a> {
    width: u16,
    height: u16,
    data: PixelData<'a>,
}

impl<'a> Composite<'a> {
    /// From `0x00RRGGBB` pixels (red = planes 8–15, green = planes 0–7, blue = planes 16–23).
    pub fn from_rgb(width: u16, height: u16, pixels: &'a [u32]) -> Result<Self, ImageError> {
        let need = width as usize * height as usize;
        if pixels.len() != need || need == 0 {
            return Err(ImageError::PixelCount { width, height, found: pixels.len(), need });
        }
        Ok(Composite { width, height, data: PixelData::Rgb(pixels) })
    }

    /// From bit-plane words (the planner's composites; bits 0–7 green, 8–15 red, 16–23 blue).
    pub fn from_planes(width: u16, height: u16, words: &'a [u32]) -> Result<Self, ImageError> {
        let need = width as usize * height as usize;
        if words.len() != need || need == 0 {
            return Err(ImageError::PixelCount { width, height, found: words.len(), need });
        }
        Ok(Composite { width, height, data: PixelData::Planes(words) })
    }

    /// From stored-order bytes (B, R, G per pixel).
    pub fn from_brg(width: u16, height: u16, bytes: &'a [u8]) -> Result<Self, ImageError> {
        let need = width as usize * height as usize * 3;
        if bytes.len() != need || need == 0 {
            return Err(ImageError::PixelCount { width, height, found: bytes.len(), need });
        }
        Ok(Composite { width, height, data: PixelData::Brg(bytes) })
    }

    /// Width.
    pub fn width(&self) -> u16 {
        self.width
    }

    /// Height.
    pub fn height(&self) -> u16 {
        self.height
    }

    /// The stored bytes (B, R, G) of pixel (x, y).
    #[inline]
    pub fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        let i = y * self.width as usize + x;
        match self.data {
            PixelData::Rgb(p) => {
                let v = p[i];
                [v as u8, (v >> 16) as u8, (v >> 8) as u8]
            }
            PixelData::Brg(b) => [b[3 * i], b[3 * i + 1], b[3 * i + 2]],
            PixelData::Planes(p) => {
                let v = p[i];
                [(v >> 16) as u8, (v >> 8) as u8, v as u8]
            }
        }
    }

    fn row_eq(&self, a: usize, b: usize) -> bool {
        let w = self.width as usize;
        match self.data {
            PixelData::Rgb(p) | PixelData::Planes(p) => p[a * w..(a + 1) * w]
                .iter()
                .zip(&p[b * w..(b + 1) * w])
                .all(|(x, y)| x & 0xFF_FFFF == y & 0xFF_FFFF),
            PixelData::Brg(d) => d[a * w * 3..(a + 1) * w * 3] == d[b * w * 3..(b + 1) * w * 3],
        }
    }

    /// First row `r` with row `r` ≠ row `r + 4`, or `None` when the image repeats every four
    /// lines (then 4-line compression is valid). Images shorter than 4 lines never qualify.
    pub fn four_line_break(&self) -> Option<u32> {
        let h = self.height as usize;
        if h < 4 {
            return Some(0);
        }
        (0..h - 4).find(|&r| !self.row_eq(r, r + 4)).map(|r| r as u32)
    }

    /// Data size (after the header) with no compression.
    pub fn raw_len(&self) -> usize {
        line_length(self.width) * self.height as usize
    }

    /// Data size (after the header) with 4-line compression.
    pub fn four_line_len(&self) -> usize {
        4 * line_length(self.width)
    }

    /// Data size (after the header) with RLE, computed without writing.
    pub fn rle_len(&self) -> usize {
        let mut n = 0;
        rle_encode(self, &mut |bytes: &[u8]| n += bytes.len());
        n
    }

    /// The compression `choice` resolves to for this image and its data size.
    pub fn resolve(&self, choice: CompressionChoice) -> Result<(Compression, usize), ImageError> {
        match choice {
            CompressionChoice::Force(Compression::None) => Ok((Compression::None, self.raw_len())),
            CompressionChoice::Force(Compression::Rle) => Ok((Compression::Rle, self.rle_len())),
            CompressionChoice::Force(Compression::FourLine) => match self.four_line_break() {
                None => Ok((Compression::FourLine, self.four_line_len())),
                Some(row) => Err(ImageError::NotFourLinePeriodic { row }),
            },
            CompressionChoice::Auto => {
                let raw = self.raw_len();
                if self.four_line_break().is_none() && self.four_line_len() < raw {
                    return Ok((Compression::FourLine, self.four_line_len()));
                }
                let rle = self.rle_len();
                if rle < raw { Ok((Compression::Rle, rle)) } else { Ok((Compression::None, raw)) }
            }
        }
    }

    /// Encodes header + data into `out` and returns the blob length and the compression used.
    pub fn encode_blob(
        &self,
        choice: CompressionChoice,
        out: &mut [u8],
    ) -> Result<(usize, Compression), ImageError> {
        let (comp, len) = self.resolve(choice)?;
        let total = SPLASH_HEADER_SIZE + len;
        if len > u32::MAX as usize - SPLASH_HEADER_SIZE {
            return Err(ImageError::TooLarge {
                what: "splash image",
                size: total as u64,
                max: u32::MAX as u64,
            });
        }
        if out.len() < total {
            return Err(ImageError::BufferTooSmall { need: total, have: out.len() });
        }
        let header = SplashHeader::new(self.width, self.height, comp, len as u32);
        out[..SPLASH_HEADER_SIZE].copy_from_slice(&header.to_bytes());
        let data = &mut out[SPLASH_HEADER_SIZE..total];
        let w = self.width as usize;
        let line = line_length(self.width);
        match comp {
            Compression::None | Compression::FourLine => {
                let rows = if comp == Compression::None { self.height as usize } else { 4 };
                data.fill(0);
                for y in 0..rows {
                    for x in 0..w {
                        data[y * line + 3 * x..y * line + 3 * x + 3]
                            .copy_from_slice(&self.pixel(x, y));
                    }
                }
            }
            Compression::Rle => {
                let mut at = 0;
                rle_encode(self, &mut |bytes: &[u8]| {
                    data[at..at + bytes.len()].copy_from_slice(bytes);
                    at += bytes.len();
                });
                debug_assert_eq!(at, len);
            }
        }
        Ok((total, comp))
    }
}

/// RLE encoder: runs of ≥ 2 equal pixels become `N p` (N ≤ 255), single pixels between runs
/// are gathered into literals `00 N p…` (2 ≤ N ≤ 255; a lone pixel is the run `01 p`), each
/// line ends with `00 00` + zero padding to 4 bytes, the image with `00 01` + padding to 16.
/// Written here (not taken from TI) so the output is deterministic and the size exact.
fn rle_encode(img: &Composite<'_>, sink: &mut dyn FnMut(&[u8])) {
    let w = img.width as usize;
    let mut pos = 0usize;
    let mut emit = |b: &[u8], pos: &mut usize| {
        sink(b);
        *pos += b.len();
    };
    let flush_literal = |start: usize,
                         end: usize,
                         y: usize,
                         pos: &mut usize,
                         emit: &mut dyn FnMut(&[u8], &mut usize)| {
        let mut s = start;
        while s < end {
            let n = (end - s).min(255);
            if n == 1 {
                let p = img.pixel(s, y);
                emit(&[1, p[0], p[1], p[2]], pos);
            } else {
                emit(&[0, n as u8], pos);
                for x in s..s + n {
                    emit(&img.pixel(x, y), pos);
                }
            }
            s += n;
        }
    };
    for y in 0..img.height as usize {
        let mut x = 0;
        let mut lit_start = 0;
        while x < w {
            let p = img.pixel(x, y);
            let mut run = 1;
            while x + run < w && run < 255 && img.pixel(x + run, y) == p {
                run += 1;
            }
            if run >= 2 {
                flush_literal(lit_start, x, y, &mut pos, &mut emit);
                emit(&[run as u8, p[0], p[1], p[2]], &mut pos);
                x += run;
                lit_start = x;
            } else {
                x += 1;
            }
        }
        flush_literal(lit_start, w, y, &mut pos, &mut emit);
        emit(&[0, 0], &mut pos);
        let pad = (4 - pos % 4) % 4;
        emit(&[0u8; 3][..pad], &mut pos);
    }
    emit(&[0, 1], &mut pos);
    let pad = (16 - pos % 16) % 16;
    emit(&[0u8; 15][..pad], &mut pos);
}

/// Converts stored B,R,G bytes to R,G,B bytes (for writing PNG files), in place.
pub fn brg_to_rgb_in_place(bytes: &mut [u8]) {
    for p in bytes.chunks_exact_mut(3) {
        let (b, r, g) = (p[0], p[1], p[2]);
        p[0] = r;
        p[1] = g;
        p[2] = b;
    }
}

/// Converts R,G,B bytes (e.g. from a PNG) to stored B,R,G bytes, in place.
pub fn rgb_to_brg_in_place(bytes: &mut [u8]) {
    for p in bytes.chunks_exact_mut(3) {
        let (r, g, b) = (p[0], p[1], p[2]);
        p[0] = b;
        p[1] = r;
        p[2] = g;
    }
}

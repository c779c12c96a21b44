//! Frame headers read before any pixel is decoded.
//!
//! A compressed image can claim any size: a 400 KB PNG may declare 20000×20000 pixels. So every
//! frame's header is read first (PNG `IHDR`, BMP `BITMAPINFOHEADER`; other formats through the
//! decoder's own header parsing) and checked against [`MAX_FRAME_PIXELS`] and against the first
//! frame of the capture, and only then is anything decoded — with the decoder's own
//! [`image::Limits`] set to the size the header promised.
//!
//! Sample formats (the stated rule):
//! - 8- and 16-bit grey are read as they are; an alpha channel is ignored;
//! - 8- and 16-bit colour (RGB, RGBA) is converted to grey with Rec. 709 luma, and every frame
//!   of a capture must then have the same colour type as the first (a colour frame among grey
//!   ones is refused: it is a different camera setting);
//! - palette (indexed) images and grey of fewer than 8 bits are refused: their values are table
//!   indices or coarse levels, not intensities a phase can be computed from.

use std::io::Read;
use std::path::{Path, PathBuf};

use super::safe_read::{InputError, open_regular};

/// Largest frame accepted: 2²⁶ pixels (67 Mpx, e.g. 8192×8192), above any industrial camera's
/// sensor used for fringe projection.
pub const MAX_FRAME_PIXELS: u64 = 1 << 26;

/// Colour layout of a frame's samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Colour {
    /// One grey channel.
    Grey,
    /// Grey plus alpha.
    GreyAlpha,
    /// Red, green, blue.
    Rgb,
    /// Red, green, blue, alpha.
    Rgba,
    /// Palette indices.
    Palette,
}

impl Colour {
    /// Samples per pixel after decoding.
    pub fn channels(self) -> u64 {
        match self {
            Colour::Grey | Colour::Palette => 1,
            Colour::GreyAlpha => 2,
            Colour::Rgb => 3,
            Colour::Rgba => 4,
        }
    }

    /// Grey with or without alpha.
    pub fn is_grey(self) -> bool {
        matches!(self, Colour::Grey | Colour::GreyAlpha)
    }

    fn name(self) -> &'static str {
        match self {
            Colour::Grey => "grey",
            Colour::GreyAlpha => "grey+alpha",
            Colour::Rgb => "RGB",
            Colour::Rgba => "RGBA",
            Colour::Palette => "palette",
        }
    }
}

/// What a frame's header says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameHeader {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Bits per sample.
    pub bits: u8,
    /// Colour layout.
    pub colour: Colour,
}

impl std::fmt::Display for FrameHeader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{} {}-bit {}", self.width, self.height, self.bits, self.colour.name())
    }
}

/// A frame header the decoder refuses (module docs), each naming the limit.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FrameError {
    /// No pixels, or more than [`MAX_FRAME_PIXELS`].
    #[error(
        "frame is {width}x{height} = {pixels} pixels; frames must have 1 to {MAX_FRAME_PIXELS} pixels"
    )]
    Size {
        /// Width the header states.
        width: u32,
        /// Height the header states.
        height: u32,
        /// Their product.
        pixels: u64,
    },
    /// A palette (indexed) image.
    #[error(
        "{header} image: palette values are table indices, not intensities; save the frames as 8- or 16-bit grey"
    )]
    Palette {
        /// The frame's header.
        header: FrameHeader,
    },
    /// Neither 8 nor 16 bits per sample.
    #[error("{header} image: frames must have 8 or 16 bits per sample")]
    BitDepth {
        /// The frame's header.
        header: FrameHeader,
    },
    /// Not the size, bit depth or colour type of the capture's first frame.
    #[error(
        "frame is {header} but {} is {first}; all frames of a capture must have the same size, bit depth and colour type",
        first_path.display()
    )]
    Differs {
        /// This frame's header.
        header: FrameHeader,
        /// The first frame's header.
        first: FrameHeader,
        /// The first frame.
        first_path: PathBuf,
    },
}

impl FrameHeader {
    /// Bytes the decoder needs for the whole frame.
    pub fn decoded_bytes(&self) -> u64 {
        let bytes_per_sample = if self.bits > 8 { 2 } else { 1 };
        u64::from(self.width) * u64::from(self.height) * self.colour.channels() * bytes_per_sample
    }

    /// Checks the frame on its own: size limit and sample format (module docs).
    pub fn check(&self) -> Result<(), FrameError> {
        let pixels = u64::from(self.width) * u64::from(self.height);
        if pixels == 0 || pixels > MAX_FRAME_PIXELS {
            return Err(FrameError::Size { width: self.width, height: self.height, pixels });
        }
        if self.colour == Colour::Palette {
            return Err(FrameError::Palette { header: *self });
        }
        if self.bits != 8 && self.bits != 16 {
            return Err(FrameError::BitDepth { header: *self });
        }
        Ok(())
    }

    /// Checks that this frame fits `first`, the first frame of the capture (`first_path`).
    pub fn check_against(&self, first: &FrameHeader, first_path: &Path) -> Result<(), FrameError> {
        let same = (self.width, self.height, self.bits) == (first.width, first.height, first.bits)
            && self.colour.is_grey() == first.colour.is_grey();
        if same {
            return Ok(());
        }
        Err(FrameError::Differs { header: *self, first: *first, first_path: first_path.into() })
    }

    /// The decoder limits for this frame: exactly its size, and its bytes plus a small margin.
    pub fn limits(&self) -> image::Limits {
        let mut l = image::Limits::default();
        l.max_image_width = Some(self.width);
        l.max_image_height = Some(self.height);
        l.max_alloc = Some(self.decoded_bytes() + (16 << 20));
        l
    }
}

fn be32(b: &[u8]) -> u32 {
    u32::from_be_bytes([b[0], b[1], b[2], b[3]])
}

fn le32(b: &[u8]) -> i32 {
    i32::from_le_bytes([b[0], b[1], b[2], b[3]])
}

/// PNG `IHDR` (the first chunk).
fn png_header(b: &[u8]) -> Option<FrameHeader> {
    if b.len() < 29 || &b[..8] != b"\x89PNG\r\n\x1a\n" || &b[12..16] != b"IHDR" {
        return None;
    }
    let colour = match b[25] {
        0 => Colour::Grey,
        2 => Colour::Rgb,
        3 => Colour::Palette,
        4 => Colour::GreyAlpha,
        6 => Colour::Rgba,
        _ => return None,
    };
    Some(FrameHeader { width: be32(&b[16..]), height: be32(&b[20..]), bits: b[24], colour })
}

/// BMP file header plus `BITMAPINFOHEADER` (or later).
fn bmp_header(b: &[u8]) -> Option<FrameHeader> {
    if b.len() < 30 || &b[..2] != b"BM" {
        return None;
    }
    let (w, h) = (le32(&b[18..]), le32(&b[22..]));
    let bpp = u16::from_le_bytes([b[28], b[29]]);
    let (bits, colour) = match bpp {
        1 | 2 | 4 | 8 => (bpp as u8, Colour::Palette),
        16 | 24 => (8, Colour::Rgb),
        32 => (8, Colour::Rgba),
        _ => return None,
    };
    Some(FrameHeader { width: w.unsigned_abs(), height: h.unsigned_abs(), bits, colour })
}

/// Reads the header of the frame at `path` (a regular file) without decoding pixels.
pub fn read_header(path: &Path) -> Result<FrameHeader, FrameHeaderError> {
    let read = |source| FrameHeaderError::Read { path: path.to_owned(), source };
    let decode = |source| FrameHeaderError::Decode { path: path.to_owned(), source };
    let (mut file, _) = open_regular(path)?;
    let mut head = [0u8; 32];
    let n = file.read(&mut head).map_err(read)?;
    if let Some(h) = png_header(&head[..n]).or_else(|| bmp_header(&head[..n])) {
        return Ok(h);
    }
    // Other formats: the decoder's header parsing, under a size limit.
    let mut reader =
        image::ImageReader::open(path).map_err(read)?.with_guessed_format().map_err(read)?;
    let mut limits = image::Limits::default();
    let side = MAX_FRAME_PIXELS as u32;
    limits.max_image_width = Some(side);
    limits.max_image_height = Some(side);
    reader.limits(limits);
    let decoder = reader.into_decoder().map_err(decode)?;
    let (width, height) = image::ImageDecoder::dimensions(&decoder);
    use image::ColorType as C;
    let (bits, colour) = match image::ImageDecoder::color_type(&decoder) {
        C::L8 => (8, Colour::Grey),
        C::La8 => (8, Colour::GreyAlpha),
        C::Rgb8 => (8, Colour::Rgb),
        C::Rgba8 => (8, Colour::Rgba),
        C::L16 => (16, Colour::Grey),
        C::La16 => (16, Colour::GreyAlpha),
        C::Rgb16 => (16, Colour::Rgb),
        C::Rgba16 => (16, Colour::Rgba),
        other => {
            return Err(FrameHeaderError::PixelFormat { path: path.to_owned(), format: other });
        }
    };
    Ok(FrameHeader { width, height, bits, colour })
}

/// A frame header could not be read or is refused.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FrameHeaderError {
    /// The file is not a readable regular file.
    #[error(transparent)]
    Input(#[from] InputError),
    /// Reading the file failed.
    #[error("{}: cannot read image: {}", path.display(), super::safe_read::io_message(source))]
    Read {
        /// The frame.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The decoder cannot read the header.
    #[error("{}: cannot read image: {source}", path.display())]
    Decode {
        /// The frame.
        path: PathBuf,
        /// What the decoder said.
        source: image::ImageError,
    },
    /// A sample format no phase can be computed from.
    #[error(
        "{}: cannot read image: unsupported pixel format {format:?} (need 8- or 16-bit grey or \
         colour)",
        path.display()
    )]
    PixelFormat {
        /// The frame.
        path: PathBuf,
        /// The image's colour type.
        format: image::ColorType,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    fn png(w: u32, h: u32, bits: u8, colour: u8) -> Vec<u8> {
        let mut b = b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR".to_vec();
        b.extend_from_slice(&w.to_be_bytes());
        b.extend_from_slice(&h.to_be_bytes());
        b.extend_from_slice(&[bits, colour, 0, 0, 0]);
        b
    }

    #[test]
    fn png_headers_are_read_and_judged_by_the_stated_rule() {
        let h = png_header(&png(20000, 20000, 8, 0)).unwrap();
        assert!(h.check().unwrap_err().to_string().contains("400000000 pixels"));
        let h = png_header(&png(64, 48, 4, 3)).unwrap();
        assert!(h.check().unwrap_err().to_string().contains("palette"));
        let h = png_header(&png(64, 48, 4, 0)).unwrap();
        assert!(h.check().unwrap_err().to_string().contains("8 or 16 bits"));
        let grey = png_header(&png(64, 48, 8, 0)).unwrap();
        grey.check().unwrap();
        let rgb = png_header(&png(64, 48, 8, 2)).unwrap();
        rgb.check().unwrap();
        let e = rgb.check_against(&grey, Path::new("a.png")).unwrap_err().to_string();
        assert!(e.contains("8-bit RGB") && e.contains("a.png is 64x48 8-bit grey"), "{e}");
    }
}

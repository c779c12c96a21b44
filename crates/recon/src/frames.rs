//! Loading the frames of a capture folder.
//!
//! Images may be PNG or BMP, 8- or 16-bit, grey or colour. Colour is converted to grey with the
//! Rec. 709 luma weights `Y = 0.2126 R + 0.7152 G + 0.0722 B` (rounded to the nearest integer of
//! the same bit depth); alpha is ignored. Palette and sub-8-bit images are refused. All frames of
//! one capture must have the same size, bit depth and colour type (grey or colour); every header
//! is checked against that and a size limit before any frame is decoded
//! ([`crate::io::image_header`]). Paths in `images.files` are relative to the capture folder and
//! must stay inside it (after `..` and symbolic links); [`load_frames_with`] can allow files
//! elsewhere (absolute paths or `..`), so a capture description can point at images stored
//! elsewhere without copying, when the caller asks for it.

use std::path::{Path, PathBuf};

use image::DynamicImage;
use rayon::prelude::*;

use crate::capture::CaptureSpec;
use crate::error::ReconError;
use crate::io::image_header::{FrameHeader, FrameHeaderError, read_header};
use crate::io::safe_read::{InputError, confined};

/// The pixels of all frames of one capture, frame-major, each `width × height` row-major.
#[derive(Debug, Clone, PartialEq)]
pub enum FrameData {
    /// 8-bit frames.
    U8(Vec<Vec<u8>>),
    /// 16-bit frames.
    U16(Vec<Vec<u16>>),
}

/// The frames of a capture, in `images.files` order (frequency-major, step-minor).
#[derive(Debug, Clone, PartialEq)]
pub struct FrameSet {
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// The samples.
    pub data: FrameData,
}

impl FrameSet {
    /// Number of frames.
    pub fn len(&self) -> usize {
        match &self.data {
            FrameData::U8(f) => f.len(),
            FrameData::U16(f) => f.len(),
        }
    }

    /// True when there are no frames.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Largest representable sample value: 255 or 65535.
    pub fn full_scale(&self) -> f32 {
        match &self.data {
            FrameData::U8(_) => 255.0,
            FrameData::U16(_) => 65535.0,
        }
    }

    /// Bits per sample: 8 or 16.
    pub fn bit_depth(&self) -> u32 {
        match &self.data {
            FrameData::U8(_) => 8,
            FrameData::U16(_) => 16,
        }
    }

    /// Sample of frame `i` at pixel index `p` (row-major), as `f32`.
    pub fn sample(&self, i: usize, p: usize) -> f32 {
        match &self.data {
            FrameData::U8(f) => f32::from(f[i][p]),
            FrameData::U16(f) => f32::from(f[i][p]),
        }
    }
}

/// One decoded image, converted to grey.
#[derive(Debug)]
enum Grey {
    U8(Vec<u8>),
    U16(Vec<u16>),
}

/// Why a frame's pixels could not be read (its header was read and accepted before).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ImageReadError {
    /// Opening or reading the file failed.
    #[error("{}", crate::io::safe_read::io_message(.0))]
    Io(#[from] std::io::Error),
    /// The PNG decoder failed (a damaged file fails its checksums).
    #[error(transparent)]
    Png(#[from] png::DecodingError),
    /// The image decoder failed.
    #[error(transparent)]
    Decode(#[from] image::ImageError),
    /// A sample format no phase can be computed from.
    #[error("unsupported pixel format {format} (need 8- or 16-bit grey or colour)")]
    PixelFormat {
        /// The format.
        format: &'static str,
    },
    /// The file changed between reading its header and its pixels.
    #[error("PNG header changed between reads: now {width}x{height} {colour:?} {depth:?}")]
    Changed {
        /// Width now.
        width: u32,
        /// Height now.
        height: u32,
        /// Colour type now.
        colour: png::ColorType,
        /// Bit depth now.
        depth: png::BitDepth,
    },
    /// The decoder returned another number of bytes than the frame holds.
    #[error("PNG frame has {bytes} bytes, expected {expected}")]
    Length {
        /// Bytes decoded.
        bytes: usize,
        /// Bytes of the frame.
        expected: usize,
    },
}

/// Rec. 709 luma of one colour pixel.
fn luma(r: f32, g: f32, b: f32) -> f32 {
    0.2126 * r + 0.7152 * g + 0.0722 * b
}

fn to_grey(img: DynamicImage, path: &Path) -> Result<Grey, ReconError> {
    let unsupported = |format: &'static str| ReconError::Image {
        path: path.to_owned(),
        source: ImageReadError::PixelFormat { format },
    };
    Ok(match img {
        DynamicImage::ImageLuma8(b) => Grey::U8(b.into_raw()),
        DynamicImage::ImageLumaA8(b) => Grey::U8(b.pixels().map(|p| p.0[0]).collect()),
        DynamicImage::ImageRgb8(b) => Grey::U8(
            b.pixels()
                .map(|p| {
                    luma(f32::from(p.0[0]), f32::from(p.0[1]), f32::from(p.0[2])).round() as u8
                })
                .collect(),
        ),
        DynamicImage::ImageRgba8(b) => Grey::U8(
            b.pixels()
                .map(|p| {
                    luma(f32::from(p.0[0]), f32::from(p.0[1]), f32::from(p.0[2])).round() as u8
                })
                .collect(),
        ),
        DynamicImage::ImageLuma16(b) => Grey::U16(b.into_raw()),
        DynamicImage::ImageLumaA16(b) => Grey::U16(b.pixels().map(|p| p.0[0]).collect()),
        DynamicImage::ImageRgb16(b) => Grey::U16(
            b.pixels()
                .map(|p| {
                    luma(f32::from(p.0[0]), f32::from(p.0[1]), f32::from(p.0[2])).round() as u16
                })
                .collect(),
        ),
        DynamicImage::ImageRgba16(b) => Grey::U16(
            b.pixels()
                .map(|p| {
                    luma(f32::from(p.0[0]), f32::from(p.0[1]), f32::from(p.0[2])).round() as u16
                })
                .collect(),
        ),
        DynamicImage::ImageRgb32F(_) => return Err(unsupported("RGB float32")),
        DynamicImage::ImageRgba32F(_) => return Err(unsupported("RGBA float32")),
        _ => return Err(unsupported("of another kind")),
    })
}

/// PNG file signature.
const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

/// Read-ahead of the PNG decoder's file reader: a few large reads per frame.
const PNG_READ_BUFFER: usize = 1 << 20;

/// Decodes an 8-bit grey PNG straight into the frame buffer the decoder reads (one allocation of
/// `width × height` bytes, no image object, no conversion), or `None` when the file is another
/// format or sample type, for [`read_grey`]'s general path.
///
/// The `image` crate decodes PNG with the same `png` crate, but into an image object; calling it
/// directly keeps the one buffer. Checksums (CRC and Adler-32) are verified, so a damaged file is
/// an error, never a frame with wrong pixels.
fn read_png_grey8(path: &Path, header: &FrameHeader) -> Result<Option<Vec<u8>>, ReconError> {
    let err = |source: ImageReadError| ReconError::Image { path: path.to_owned(), source };
    if header.colour != crate::io::image_header::Colour::Grey || header.bits != 8 {
        return Ok(None);
    }
    let mut file = std::fs::File::open(path).map_err(|e| err(e.into()))?;
    let mut signature = [0u8; 8];
    let is_png =
        std::io::Read::read_exact(&mut file, &mut signature).is_ok() && signature == PNG_SIGNATURE;
    std::io::Seek::rewind(&mut file).map_err(|e| err(e.into()))?;
    if !is_png {
        return Ok(None);
    }
    let limits = png::Limits { bytes: header.decoded_bytes() as usize + (16 << 20) };
    let reader = std::io::BufReader::with_capacity(PNG_READ_BUFFER, file);
    let mut decoder = png::Decoder::new_with_limits(reader, limits);
    decoder.set_transformations(png::Transformations::IDENTITY);
    let mut reader = decoder.read_info().map_err(|e| err(e.into()))?;
    let info = reader.info();
    let (w, h) = (info.width, info.height);
    if (w, h) != (header.width, header.height)
        || info.color_type != png::ColorType::Grayscale
        || info.bit_depth != png::BitDepth::Eight
    {
        let (colour, depth) = (info.color_type, info.bit_depth);
        return Err(err(ImageReadError::Changed { width: w, height: h, colour, depth }));
    }
    let mut frame = vec![0u8; w as usize * h as usize];
    let out = reader.next_frame(&mut frame).map_err(|e| err(e.into()))?;
    if out.buffer_size() != frame.len() {
        let (bytes, expected) = (out.buffer_size(), frame.len());
        return Err(err(ImageReadError::Length { bytes, expected }));
    }
    Ok(Some(frame))
}

/// Reads one image file whose header was checked and converts it to grey; returns
/// `(width, height, samples)`. The decoder may allocate no more than the header promised.
fn read_grey(path: &Path, header: &FrameHeader) -> Result<(usize, usize, Grey), ReconError> {
    if let Some(frame) = read_png_grey8(path, header)? {
        return Ok((header.width as usize, header.height as usize, Grey::U8(frame)));
    }
    let err = |source: ImageReadError| ReconError::Image { path: path.to_owned(), source };
    let mut reader = image::ImageReader::open(path)
        .map_err(|e| err(e.into()))?
        .with_guessed_format()
        .map_err(|e| err(e.into()))?;
    reader.limits(header.limits());
    let img = reader.decode().map_err(|e| err(e.into()))?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    Ok((w, h, to_grey(img, path)?))
}

/// Reads image `name` of capture folder `dir` through the frames' own checks (inside the
/// folder unless `allow_outside`, header read and checked first, the decoder limited to it):
/// its samples as fractions of full scale, `width × height` = `size` (else an error naming
/// both sizes, before anything is decoded).
pub(crate) fn read_unit(
    dir: &Path,
    name: &str,
    allow_outside: bool,
    size: (usize, usize),
) -> Result<Vec<f32>, ReconError> {
    let (path, header) = frame_header(dir, name, allow_outside)?;
    let (w, h) = (header.width as usize, header.height as usize);
    if (w, h) != size {
        return Err(ReconError::ImageSize { path, image: [w, h], frames: [size.0, size.1] });
    }
    Ok(match read_grey(&path, &header)?.2 {
        Grey::U8(d) => d.into_iter().map(|v| f32::from(v) / 255.0).collect(),
        Grey::U16(d) => d.into_iter().map(|v| f32::from(v) / 65535.0).collect(),
    })
}

/// Path of image `i` of `spec`, inside capture folder `dir` (absolute paths are kept).
pub fn image_path(dir: &Path, spec: &CaptureSpec, i: usize) -> PathBuf {
    dir.join(&spec.images.files[i])
}

/// Loads all frames listed in `spec` from capture folder `dir`.
///
/// `on_frame` is called (on the calling thread) with the number of frames loaded so far.
/// Errors name the file: unreadable/undecodable images, a size or bit depth different from the
/// first frame's, and an unsupported pixel format.
pub fn load_frames(
    dir: &Path,
    spec: &CaptureSpec,
    on_frame: impl FnMut(usize),
) -> Result<FrameSet, ReconError> {
    load_frames_with(dir, spec, false, on_frame)
}

/// Largest total of decoded frame bytes of one capture: 8 GiB.
pub const MAX_CAPTURE_BYTES: u64 = 8 << 30;

/// Resolves and checks every frame before decoding any: inside `dir` (unless `allow_outside`),
/// a regular file, a header within the limits of [`crate::io::image_header`], the same size,
/// depth and colour type as the first frame, and all frames together within
/// [`MAX_CAPTURE_BYTES`]. Returns the paths and headers.
fn check_frames(
    dir: &Path,
    spec: &CaptureSpec,
    allow_outside: bool,
) -> Result<(Vec<PathBuf>, Vec<FrameHeader>), ReconError> {
    let mut paths: Vec<PathBuf> = Vec::with_capacity(spec.images.files.len());
    let mut headers: Vec<FrameHeader> = Vec::with_capacity(paths.capacity());
    let mut total = 0u64;
    let mut real: Vec<PathBuf> = Vec::with_capacity(paths.capacity());
    for (i, name) in spec.images.files.iter().enumerate() {
        let (path, h) = frame_header(dir, name, allow_outside)?;
        // The same file under two names (`f.png`, `./f.png`, a symbolic link) is one frame.
        let resolved = std::fs::canonicalize(&path).unwrap_or_else(|_| path.clone());
        if let Some(j) = real.iter().position(|r| *r == resolved) {
            let names = [spec.images.files[j].clone(), name.clone()];
            return Err(ReconError::SameFile { path, names, entries: [j + 1, i + 1] });
        }
        real.push(resolved);
        if let Some(first) = headers.first() {
            h.check_against(first, &paths[0])
                .map_err(|source| ReconError::Frame { path: path.clone(), source })?;
        }
        total += h.decoded_bytes();
        if total > MAX_CAPTURE_BYTES {
            return Err(ReconError::CaptureTooLarge { path, total, limit: MAX_CAPTURE_BYTES });
        }
        paths.push(path);
        headers.push(h);
    }
    Ok((paths, headers))
}

/// Resolves the frame `name` of capture folder `dir` (inside it unless `allow_outside`) and
/// reads and checks its header alone, decoding nothing. Returns the path to open and the header.
pub fn frame_header(
    dir: &Path,
    name: &str,
    allow_outside: bool,
) -> Result<(PathBuf, FrameHeader), ReconError> {
    // An unreadable frame is named as an image; a refused one (not a regular file, outside
    // the folder) says why.
    let input = |e: InputError| match e {
        InputError::Io { path, source } => ReconError::Image { path, source: source.into() },
        e => ReconError::Input(e),
    };
    let path = confined(dir, Path::new(name), allow_outside).map_err(input)?;
    let h = read_header(&path).map_err(|e| match e {
        FrameHeaderError::Input(e) => input(e),
        e => ReconError::Header(e),
    })?;
    h.check().map_err(|source| ReconError::Frame { path: path.clone(), source })?;
    Ok((path, h))
}

/// [`load_frames`], optionally allowing `images.files` entries outside the capture folder.
///
/// Peak memory is bounded by the legitimate input: the decoded frames (`frames × width × height
/// × bytes per sample`, at most [`MAX_CAPTURE_BYTES`]) plus one colour frame per thread being
/// converted; nothing is decoded before every header passed.
pub fn load_frames_with(
    dir: &Path,
    spec: &CaptureSpec,
    allow_outside: bool,
    mut on_frame: impl FnMut(usize),
) -> Result<FrameSet, ReconError> {
    let n = spec.images.files.len();
    let (paths, headers) = check_frames(dir, spec, allow_outside)?;
    let jobs: Vec<(&PathBuf, &FrameHeader)> = paths.iter().zip(&headers).collect();
    // Every frame decoded in parallel; the calling thread reports progress as frames finish.
    let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
    let decoded: Vec<Result<(usize, usize, Grey), ReconError>> = std::thread::scope(|s| {
        let worker = s.spawn(move || {
            jobs.par_iter()
                .map_with(done_tx, |tx, (p, h)| {
                    let r = read_grey(p, h);
                    let _ = tx.send(());
                    r
                })
                .collect()
        });
        for k in 1..=n {
            if done_rx.recv().is_err() {
                break;
            }
            on_frame(k);
        }
        worker.join().unwrap_or_else(|e| std::panic::resume_unwind(e))
    });
    let decoded: Vec<(usize, usize, Grey)> = decoded.into_iter().collect::<Result<_, _>>()?;
    let Some(&(width, height, ref first)) = decoded.first() else {
        return Err(ReconError::NoFrames { path: dir.join(crate::capture::CAPTURE_FILE) });
    };
    let first_is_8 = matches!(first, Grey::U8(_));
    let bits = |g: &Grey| if matches!(g, Grey::U8(_)) { 8 } else { 16 };
    for (i, (w, h, g)) in decoded.iter().enumerate() {
        if (*w, *h) != (width, height) || bits(g) != bits(first) {
            return Err(ReconError::Decoded {
                path: paths[i].clone(),
                first: paths[0].clone(),
                this: (*w, *h, bits(g)),
                that: (width, height, bits(first)),
            });
        }
    }
    let data = if first_is_8 {
        FrameData::U8(
            decoded
                .into_iter()
                .map(|(_, _, g)| match g {
                    Grey::U8(v) => v,
                    Grey::U16(_) => unreachable!("bit depth checked above"),
                })
                .collect(),
        )
    } else {
        FrameData::U16(
            decoded
                .into_iter()
                .map(|(_, _, g)| match g {
                    Grey::U16(v) => v,
                    Grey::U8(_) => unreachable!("bit depth checked above"),
                })
                .collect(),
        )
    };
    Ok(FrameSet { width, height, data })
}

//! `fringe firmware info` and `fringe firmware extract`: what an image holds, and its splash
//! images as PNG files (feature `folder`; the argument structs are clap flag groups with the
//! feature `clap`).
//!
//! Both refuse an image with an implausible finding that is an error
//! ([`Finding::is_error`](crate::image::sanity::Finding::is_error)) and hand the others back as warnings.

use std::fmt;
use std::path::{Path, PathBuf};

use crate::build::BuildError;
use crate::image::info::describe;
use crate::image::sanity::check_plausible;
use crate::image::splash::brg_to_rgb_in_place;
use crate::image::{self, FlashImage};

/// Parses the image `bytes` read from `path`.
fn parse<'a>(path: &Path, bytes: &'a [u8]) -> Result<FlashImage<'a>, BuildError> {
    FlashImage::parse(bytes).map_err(|source| BuildError::Base { path: path.to_owned(), source })
}

/// Checks the image `img` read from `path`: `Err` on the first finding that is an error, the
/// other findings pushed to `warnings`.
fn check(path: &Path, img: &FlashImage<'_>, warnings: &mut Vec<String>) -> Result<(), BuildError> {
    let mut fatal = None;
    check_plausible(img, |f| {
        if f.is_error() {
            fatal.get_or_insert(f);
        } else {
            warnings.push(format!("{}: {f}", path.display()));
        }
    });
    match fatal {
        Some(finding) => Err(BuildError::Implausible { path: path.to_owned(), finding }),
        None => Ok(()),
    }
}

fn read(path: &Path) -> Result<Vec<u8>, BuildError> {
    image::read_image(path).map_err(|source| BuildError::Io {
        what: "reading",
        path: path.to_owned(),
        source,
    })
}

/// Arguments of `fringe firmware info`.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct InfoArgs {
    /// Firmware image (.bin).
    pub image: PathBuf,
}

impl InfoArgs {
    /// Hands `out` the versions, flash table, splash images and the default sequence as
    /// text, then checks the image (so an implausible image is still described).
    pub fn run(
        &self,
        warnings: &mut Vec<String>,
        out: impl FnOnce(&str),
    ) -> Result<(), BuildError> {
        let bytes = read(&self.image)?;
        let img = parse(&self.image, &bytes)?;
        out(&describe(&img));
        check(&self.image, &img, warnings)
    }
}

/// Arguments of `fringe firmware extract`.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct ExtractArgs {
    /// Firmware image (.bin).
    pub image: PathBuf,
    /// Output folder (created if missing); files `splash_NNN.png`.
    pub dir: PathBuf,
}

/// One splash image [`ExtractArgs::run`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Extracted {
    /// The PNG file.
    pub path: PathBuf,
    /// Width in pixels.
    pub width: u16,
    /// Height in pixels.
    pub height: u16,
    /// How the image was stored in flash (`none`, `rle`, `4line`).
    pub compression: &'static str,
}

impl fmt::Display for Extracted {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (p, w, h, c) = (self.path.display(), self.width, self.height, self.compression);
        write!(f, "{p}: {w}x{h}, {c}")
    }
}

impl ExtractArgs {
    /// Writes every splash image as `DIR/splash_NNN.png` (RGB), handing each to `done` once
    /// written. The folder is written as a whole: an existing `DIR` must be empty or an earlier
    /// extraction (it holds `splash_000.png`), and is replaced only when every image was written.
    pub fn run(
        &self,
        warnings: &mut Vec<String>,
        mut done: impl FnMut(&Extracted),
    ) -> Result<usize, BuildError> {
        let bytes = read(&self.image)?;
        let img = parse(&self.image, &bytes)?;
        check(&self.image, &img, warnings)?;
        let out = &self.dir;
        fringe_recon::io::out_dir::check_output_dir(out, &[&self.image], "splash_000.png")?;
        let staged = fringe_recon::io::out_dir::StagedDir::new(out)?;
        let mut n = 0;
        for b in img.blobs() {
            let mut px = vec![0u8; b.header.decoded_len()];
            b.decode_into(&mut px)?;
            brg_to_rgb_in_place(&mut px);
            let name = format!("splash_{:03}.png", b.index);
            let path = out.join(&name);
            let (w, h) = (b.header.width, b.header.height);
            let png = encode_png(u32::from(w), u32::from(h), px, &path)?;
            staged.write(&name, &png)?;
            done(&Extracted {
                path,
                width: w,
                height: h,
                compression: b.header.compression.name(),
            });
            n += 1;
        }
        staged.commit()?;
        Ok(n)
    }
}

/// PNG bytes of an RGB image.
fn encode_png(width: u32, height: u32, rgb: Vec<u8>, path: &Path) -> Result<Vec<u8>, BuildError> {
    let encode = |source| BuildError::Encode { path: path.to_owned(), source };
    let buf = ::image::RgbImage::from_raw(width, height, rgb).ok_or_else(|| {
        encode(::image::ImageError::Parameter(::image::error::ParameterError::from_kind(
            ::image::error::ParameterErrorKind::DimensionMismatch,
        )))
    })?;
    let mut out = std::io::Cursor::new(Vec::new());
    buf.write_to(&mut out, ::image::ImageFormat::Png).map_err(encode)?;
    Ok(out.into_inner())
}

//! A pattern folder (from `fringe patterns`: `capture.toml` and 8-bit grey PNGs) turned into
//! 24-bit flash composites: the one recipe behind `fringe firmware build --capture` and
//! `fringe dlp sequence --capture`, so the same patterns give the same flash image.
//!
//! **One quantisation rule.** Patterns of fewer than 8 bits are reduced from the 8-bit grey
//! with [`QUANTISATION`], Floyd–Steinberg error diffusion. A plain shift (truncation) biases
//! every pixel down by up to one level, and rounding turns a sinusoid into 2^d flat bands (at
//! 1 bit a square wave, whose harmonics show up as phase error); error diffusion keeps the
//! local mean grey of the 8-bit pattern, so after the projection lens's blur the pattern is
//! sinusoidal again (binary defocusing). At 8 bits every method is the identity. A caller
//! may pass another [`Dither`] (`fringe dlp sequence --dither`); the default is this one.

use std::path::{Path, PathBuf};

use crate::sequence::BitDepth;
use crate::sequence::composite::{self, DMD_HEIGHT, DMD_WIDTH, PackError};
use crate::sequence::dither::{self, Dither, DitherError};

/// The quantisation from 8-bit grey to fewer bits used for every pattern folder.
pub const QUANTISATION: Dither = Dither::FloydSteinberg;

/// What can be wrong with a pattern folder.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FolderError {
    /// A listed pattern file is refused (outside the folder, not a regular file, a header
    /// beyond the limits).
    #[error("reading the capture folder {}", dir.display())]
    Frame {
        /// The folder.
        dir: PathBuf,
        /// Why.
        #[source]
        source: fringe_recon::ReconError,
    },
    /// `capture.toml` is missing or invalid.
    #[error("reading the capture folder {}", dir.display())]
    Spec {
        /// The folder.
        dir: PathBuf,
        /// Why.
        #[source]
        source: fringe_recon::capture::CaptureError,
    },
    /// `capture.toml` declares patterns of another size than the DMD's.
    #[error(
        "{}: patterns are {width}x{height}, the DMD needs {DMD_WIDTH}x{DMD_HEIGHT}",
        dir.display()
    )]
    DeclaredSize {
        /// The folder.
        dir: PathBuf,
        /// Declared width.
        width: u32,
        /// Declared height.
        height: u32,
    },
    /// A pattern file could not be read or decoded.
    #[error("{}: cannot read pattern", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: ::image::ImageError,
    },
    /// A pattern file is not DMD-sized.
    #[error(
        "{}: pattern is {width}×{height}, flash images must be {DMD_WIDTH}×{DMD_HEIGHT}",
        path.display()
    )]
    Size {
        /// The file.
        path: PathBuf,
        /// Its width.
        width: u32,
        /// Its height.
        height: u32,
    },
    /// Quantisation failed.
    #[error(transparent)]
    Dither(#[from] DitherError),
    /// Packing into composites failed.
    #[error(transparent)]
    Pack(#[from] PackError),
}

/// The patterns of a folder, in display order (`images.files` of its `capture.toml`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PatternFolder {
    files: Vec<PathBuf>,
}

impl PatternFolder {
    /// Reads `DIR/capture.toml` and checks that it declares DMD-sized patterns, and that
    /// every file it lists lies inside `DIR` and is an image of the DMD's size (headers only:
    /// the pixels are read by [`Self::levels`]).
    pub fn open(dir: &Path) -> Result<Self, FolderError> {
        let spec = fringe_recon::capture::CaptureSpec::load(dir)
            .map_err(|source| FolderError::Spec { dir: dir.to_owned(), source })?;
        let (width, height) = (spec.pattern.width, spec.pattern.height);
        if (width, height) != (DMD_WIDTH as u32, DMD_HEIGHT as u32) {
            return Err(FolderError::DeclaredSize { dir: dir.to_owned(), width, height });
        }
        let files = spec
            .images
            .files
            .iter()
            .map(|f| {
                let (path, h) = fringe_recon::frames::frame_header(dir, f, false)
                    .map_err(|source| FolderError::Frame { dir: dir.to_owned(), source })?;
                if (h.width, h.height) != (DMD_WIDTH as u32, DMD_HEIGHT as u32) {
                    return Err(FolderError::Size { path, width: h.width, height: h.height });
                }
                Ok(path)
            })
            .collect::<Result<_, _>>()?;
        Ok(Self { files })
    }

    /// The pattern files, in display order.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    /// Every pattern read and reduced to `depth`-bit levels (0..2^depth) with `method`.
    pub fn levels(&self, depth: BitDepth, method: Dither) -> Result<Vec<Vec<u8>>, FolderError> {
        let mut scratch = vec![0i16; dither::scratch_len(method, DMD_WIDTH)];
        self.files
            .iter()
            .map(|path| {
                let img = ::image::open(path)
                    .map_err(|source| FolderError::Read { path: path.clone(), source })?;
                let (width, height) = (img.width(), img.height());
                if (width, height) != (DMD_WIDTH as u32, DMD_HEIGHT as u32) {
                    return Err(FolderError::Size { path: path.clone(), width, height });
                }
                let grey = img.to_luma8().into_raw();
                let mut q = vec![0u8; grey.len()];
                dither::quantize(&grey, DMD_WIDTH, depth, method, &mut q, &mut scratch)?;
                Ok(q)
            })
            .collect()
    }

    /// The patterns as 24-bit composites (one `u32` word per DMD pixel, one composite per
    /// [`BitDepth::patterns_per_image`] patterns), quantised with `method`.
    pub fn composites(
        &self,
        depth: BitDepth,
        method: Dither,
    ) -> Result<Vec<Vec<u32>>, FolderError> {
        let levels = self.levels(depth, method)?;
        let refs: Vec<&[u8]> = levels.iter().map(Vec::as_slice).collect();
        Ok(composite::pack_all(depth, &refs)?)
    }
}

/// A composite's words as 8-bit RGB bytes (the colour order of a 24-bit BMP/PNG file).
pub fn composite_rgb(words: &[u32]) -> Vec<u8> {
    words.iter().flat_map(|&w| composite::word_to_rgb(w)).collect()
}

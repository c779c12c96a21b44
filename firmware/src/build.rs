//! The flags of `fringe firmware new` and `fringe firmware build`, and the images they make
//! (feature `folder`; the argument structs are clap flag groups with the feature `clap`).
//!
//! `new` makes a minimal synthetic image following the documented layout (for the emulator);
//! `build` makes a new image from a base image, a pattern folder or composite images, and a
//! default sequence validated with the rules of `fringe dlp sequence` ([`crate::image::recipe`]).
//! Every check runs before an image is read or encoded where it can, and the output is written
//! atomically after the built image parses back.

use std::fmt;
use std::path::{Path, PathBuf};

use crate::folder::{FolderError, PatternFolder, QUANTISATION};
use crate::image::info::sector_summary;
use crate::image::layout::SECTOR_SIZE;
use crate::image::recipe::{self, NewSplash, Recipe};
use crate::image::splash::{PATTERN_HEIGHT, PATTERN_WIDTH, rgb_to_brg_in_place};
use crate::image::synthetic::{SyntheticOptions, minimal_image};
use crate::image::{
    self, Composite, Compression, CompressionChoice, FlashImage, ImageError, SplashLayout,
};
use crate::sequence::BitDepth;
use crate::sequence::plan::{PlanError, PlanRequest, SequencePlan, Trigger, plan};
use crate::sequence::validate::validate;

/// Compression of new splash images (`--compression`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum CompressionArg {
    /// Smallest valid: 4-line, else RLE if smaller, else none.
    Auto,
    /// Uncompressed.
    None,
    /// Run-length encoded.
    Rle,
    /// First four lines only (image must repeat every 4 lines).
    #[cfg_attr(feature = "clap", value(name = "4line"))]
    FourLine,
}

impl From<CompressionArg> for CompressionChoice {
    fn from(c: CompressionArg) -> Self {
        match c {
            CompressionArg::Auto => CompressionChoice::Auto,
            CompressionArg::None => CompressionChoice::Force(Compression::None),
            CompressionArg::Rle => CompressionChoice::Force(Compression::Rle),
            CompressionArg::FourLine => CompressionChoice::Force(Compression::FourLine),
        }
    }
}

/// Placement of splash images in flash (`--layout`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum LayoutArg {
    /// On the flash's 128 KiB erase sectors, so a differential flash of a one-image change
    /// rewrites as few sectors as possible. The splash block moves to the next sector
    /// boundary when the 0xFF padding that needs is smaller than the base-image data it would
    /// share that sector with. No image spans more sectors than its size needs (one that fits
    /// in a sector never straddles a boundary). Gaps hold 0xFF; a full flash sends them, a
    /// differential one skips runs of 4 KiB or more.
    Sectors,
    /// TI's builder: the splash block stays where the base has it, images back to back.
    Packed,
}

/// Why an image was not made.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BuildError {
    /// A flag value or combination that cannot be built; the message names the flag.
    #[error("{0}")]
    Flags(String),
    /// The output folder is refused (another folder, not writable) or could not be put in
    /// place.
    #[error(transparent)]
    Output(#[from] fringe_recon::io::out_dir::OutputError),
    /// A file could not be read or written.
    #[error("{what} {}", path.display())]
    Io {
        /// "reading", "writing" or "creating".
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// An image file could not be decoded.
    #[error("reading {}", path.display())]
    Decode {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: ::image::ImageError,
    },
    /// A splash image has the wrong size.
    #[error("{}: {width}x{height}, splash images must be {PATTERN_WIDTH}x{PATTERN_HEIGHT}", path.display())]
    SplashSize {
        /// The file.
        path: PathBuf,
        /// Its width.
        width: u32,
        /// Its height.
        height: u32,
    },
    /// The base image is not a valid firmware image.
    #[error("{} is not a valid firmware image", path.display())]
    Base {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: ImageError,
    },
    /// The image could not be encoded.
    #[error(transparent)]
    Image(#[from] ImageError),
    /// An image fails a plausibility check that is an error.
    #[error("{}: {finding}", path.display())]
    Implausible {
        /// The file.
        path: PathBuf,
        /// The finding.
        finding: crate::image::sanity::Finding,
    },
    /// An extracted image could not be encoded.
    #[error("encoding {}", path.display())]
    Encode {
        /// The file it was for.
        path: PathBuf,
        /// Why.
        #[source]
        source: ::image::ImageError,
    },
    /// The pattern folder could not be read or packed.
    #[error(transparent)]
    Folder(#[from] FolderError),
    /// The default sequence breaks a rule of the device.
    #[error("planning the default sequence")]
    Plan(#[source] PlanError),
    /// The default sequence fails offline validation.
    #[error(
        "refusing to build: the default sequence fails offline validation (status 0x{status:02x}): {first}"
    )]
    Sequence {
        /// The status byte.
        status: u8,
        /// The first finding.
        first: String,
    },
}

fn read(path: &Path) -> Result<Vec<u8>, BuildError> {
    image::read_image(path).map_err(|source| BuildError::Io {
        what: "reading",
        path: path.to_owned(),
        source,
    })
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), BuildError> {
    image::write_atomic(path, bytes).map_err(|source| BuildError::Io {
        what: "writing",
        path: path.to_owned(),
        source,
    })
}

/// Reads a 24-bit image file (PNG/BMP) of the DMD's size as stored-order B,R,G bytes.
pub fn read_rgb_image(path: &Path) -> Result<Vec<u8>, BuildError> {
    let img = ::image::open(path)
        .map_err(|source| BuildError::Decode { path: path.to_owned(), source })?;
    let rgb = img.to_rgb8();
    let (width, height) = rgb.dimensions();
    if (width, height) != (PATTERN_WIDTH as u32, PATTERN_HEIGHT as u32) {
        return Err(BuildError::SplashSize { path: path.to_owned(), width, height });
    }
    let mut px = rgb.into_raw();
    rgb_to_brg_in_place(&mut px);
    Ok(px)
}

/// Vertical cosine stripes (period 36 px) in all 24 planes: the default splash image of `new`.
fn default_splash() -> Vec<u8> {
    let w = PATTERN_WIDTH as usize;
    let row: Vec<u8> = (0..w)
        .flat_map(|x| {
            let v = 127.5 + 127.5 * (2.0 * std::f64::consts::PI * x as f64 / 36.0).cos();
            [v.round() as u8; 3]
        })
        .collect();
    row.repeat(PATTERN_HEIGHT as usize)
}

/// The flags of `fringe firmware new`.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct NewArgs {
    /// Output image.
    pub out: PathBuf,
    /// Splash images (912x1140 PNG/BMP, 24-bit); default: one image of vertical stripes.
    #[cfg_attr(feature = "clap", arg(long = "splash"))]
    pub splash: Vec<PathBuf>,
    /// Size of the placeholder application code. 256 gives a ~170 KiB image; 1276416 puts the
    /// splash block at 0x15F170, near where TI's v4.4 image has it (0x15EFD0), for realistic
    /// flash times.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 256))]
    pub app_code_bytes: usize,
    /// Compression of the splash images.
    #[cfg_attr(feature = "clap", arg(long, value_enum, default_value = "auto"))]
    pub compression: CompressionArg,
}

impl NewArgs {
    /// Makes and writes the image; returns its length and splash count.
    pub fn run(&self) -> Result<(usize, usize), BuildError> {
        if self.app_code_bytes > 16 * 1024 * 1024 {
            return Err(BuildError::Flags(format!(
                "--app-code-bytes {} is above the 16 MiB limit",
                self.app_code_bytes
            )));
        }
        let mut pixels = Vec::new();
        if self.splash.is_empty() {
            pixels.push(default_splash());
        }
        for p in &self.splash {
            pixels.push(read_rgb_image(p)?);
        }
        let comps: Vec<Composite> = pixels
            .iter()
            .map(|p| Composite::from_brg(PATTERN_WIDTH, PATTERN_HEIGHT, p))
            .collect::<Result<_, _>>()?;
        let opts = SyntheticOptions { app_code_len: self.app_code_bytes, ..Default::default() };
        let bytes = minimal_image(&opts, &comps, self.compression.into())?;
        write(&self.out, &bytes)?;
        Ok((bytes.len(), comps.len()))
    }
}

/// The flags of `fringe firmware build`.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct BuildArgs {
    /// Base image (TI's DLPR350PROM_v4.4.0.bin, or one from `fringe firmware new`).
    #[cfg_attr(feature = "clap", arg(long))]
    pub base: PathBuf,
    /// Pattern folder from `fringe patterns` (capture.toml + pattern PNGs): packed into
    /// composites at --bit-depth, and the default sequence set to show them.
    #[cfg_attr(feature = "clap", arg(long, conflicts_with = "images"))]
    pub capture: Option<PathBuf>,
    /// 24-bit composite or plain images (912x1140 PNG/BMP), stored as they are.
    #[cfg_attr(feature = "clap", arg(long, num_args = 1..))]
    pub images: Vec<PathBuf>,
    /// Bit depth of the patterns (1–8) with --capture.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 8))]
    pub bit_depth: u8,
    /// Index of the first splash image to replace (later ones are appended past the end).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0))]
    pub first_image: u8,
    /// Drop the base image's splash images after the new ones.
    #[cfg_attr(feature = "clap", arg(long))]
    pub drop_others: bool,
    /// Exposure per pattern (µs) of the default sequence; needed with --capture.
    #[cfg_attr(feature = "clap", arg(long))]
    pub exposure_us: Option<u32>,
    /// Frame period (µs); default: the exposure (internal trigger) or exposure + 230.
    #[cfg_attr(feature = "clap", arg(long))]
    pub period_us: Option<u32>,
    /// Trigger of the default sequence.
    #[cfg_attr(feature = "clap", arg(long, value_enum, default_value = "internal"))]
    pub trigger: Trigger,
    /// Play the sequence once instead of repeating.
    #[cfg_attr(feature = "clap", arg(long))]
    pub once: bool,
    /// Do not start the sequence at power-up (DEFAULT.AUTOSTART 0).
    #[cfg_attr(feature = "clap", arg(long))]
    pub no_autostart: bool,
    /// Compression of the new splash images.
    #[cfg_attr(feature = "clap", arg(long, value_enum, default_value = "auto"))]
    pub compression: CompressionArg,
    /// Placement of the splash images in flash (the padding is printed).
    #[cfg_attr(feature = "clap", arg(long, value_enum, default_value = "sectors"))]
    pub layout: LayoutArg,
    /// Output image.
    #[cfg_attr(feature = "clap", arg(long))]
    pub out: PathBuf,
}

/// What `build` wrote, as printed.
#[derive(Debug)]
pub struct BuildSummary {
    lines: Vec<String>,
}

impl fmt::Display for BuildSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.lines.iter().try_for_each(|l| writeln!(f, "{l}"))
    }
}

impl BuildArgs {
    fn depth(&self) -> Result<BitDepth, BuildError> {
        BitDepth::new(self.bit_depth).ok_or_else(|| {
            BuildError::Flags(format!("--bit-depth {} is outside 1..=8", self.bit_depth))
        })
    }

    /// Refuses, before any image is read or encoded, a build whose splash images would not fit
    /// the flash's splash table.
    fn check_splash_count(&self, depth: BitDepth) -> Result<(), BuildError> {
        let patterns = match &self.capture {
            Some(dir) => PatternFolder::open(dir)?.files().len(),
            None => 0,
        };
        let per = depth.patterns_per_image() as usize;
        let planned = self.images.len() + patterns.div_ceil(per);
        let last = self.first_image as usize + planned;
        if last > image::MAX_SPLASH {
            return Err(BuildError::Flags(format!(
                "{planned} new splash images from --first-image {} would end at image {last}; \
                 the splash table holds at most {} images",
                self.first_image,
                image::MAX_SPLASH
            )));
        }
        Ok(())
    }

    /// The default sequence of `count` patterns of `depth`, planned and validated with the
    /// rules of `fringe dlp sequence`: an error refuses the build; warnings are returned.
    fn default_sequence(
        &self,
        count: usize,
        depth: BitDepth,
        exposure: u32,
        warnings: &mut Vec<String>,
    ) -> Result<SequencePlan, BuildError> {
        let mut req = PlanRequest::new(count, depth, exposure);
        req.image_start = self.first_image;
        req.period_us = self.period_us;
        req.repeat = !self.once;
        req.trigger = self.trigger;
        let p: SequencePlan = plan(&req).map_err(BuildError::Plan)?;
        let v = validate(&p);
        if !v.is_ok() {
            let first = v.findings.first().map(|f| f.to_string()).unwrap_or_default();
            return Err(BuildError::Sequence { status: v.status.0, first });
        }
        warnings.extend(v.findings.iter().map(|f| format!("default sequence: {f}")));
        Ok(p)
    }

    /// The new splash images and the number of patterns they hold (0 without --capture).
    fn splash(&self, depth: BitDepth) -> Result<(Vec<NewSplash>, usize), BuildError> {
        let mut splash = Vec::new();
        let mut patterns = 0;
        if let Some(dir) = &self.capture {
            let folder = PatternFolder::open(dir)?;
            patterns = folder.files().len();
            let planes = folder.composites(depth, QUANTISATION)?;
            splash.extend(planes.into_iter().map(NewSplash::Planes));
        }
        for p in &self.images {
            splash.push(NewSplash::Brg(read_rgb_image(p)?));
        }
        Ok((splash, patterns))
    }

    /// Builds and writes the image. Warnings (default-sequence findings) go to `warnings`.
    pub fn run(&self, warnings: &mut Vec<String>) -> Result<BuildSummary, BuildError> {
        let base = read(&self.base)?;
        let img = FlashImage::parse(&base)
            .map_err(|source| BuildError::Base { path: self.base.clone(), source })?;
        let depth = self.depth()?;
        self.check_splash_count(depth)?;
        let (splash, pattern_count) = self.splash(depth)?;
        if splash.is_empty() && self.exposure_us.is_none() {
            return Err(BuildError::Flags(
                "nothing to build: give --capture DIR or --images FILE…".into(),
            ));
        }
        let first = self.first_image as usize;
        let have = img.splash_block().count as usize;
        if first > have {
            return Err(BuildError::Flags(format!(
                "--first-image {first}: the base image has only {have} splash images"
            )));
        }
        if self.capture.is_some() && self.exposure_us.is_none() {
            return Err(BuildError::Flags(
                "--capture needs --exposure-us for the default sequence".into(),
            ));
        }
        let count = match pattern_count {
            0 => splash.len() * depth.patterns_per_image() as usize,
            n => n,
        };
        let startup = match self.exposure_us {
            Some(e) => {
                Some((self.default_sequence(count, depth, e, warnings)?, !self.no_autostart))
            }
            None => None,
        };
        let recipe = Recipe {
            layout: match self.layout {
                LayoutArg::Sectors => SplashLayout::LIGHTCRAFTER,
                LayoutArg::Packed => SplashLayout::Packed,
            },
            first_image: first,
            splash,
            compression: self.compression.into(),
            drop_others: self.drop_others,
            startup,
        };
        let built = recipe::build(&img, &recipe)?;
        let mut lines: Vec<String> = (built.compressions.iter().enumerate())
            .map(|(i, comp)| format!("splash image {}: {}", first + i, comp.name()))
            .collect();
        if let Some((p, _)) = &recipe.startup {
            lines.push(format!(
                "default sequence: {count} patterns of {} bit from images {}…, exposure {} µs, period {} µs",
                depth.bits(),
                self.first_image,
                p.exposure_us,
                p.period_us
            ));
        }
        // What is written must parse back.
        let out = FlashImage::parse(&built.bytes)?;
        write(&self.out, &built.bytes)?;
        lines.push(format!("{}: {} bytes", self.out.display(), built.bytes.len()));
        lines.extend(self.layout_lines(&img, &out));
        Ok(BuildSummary { lines })
    }

    /// Where the splash block went and how much padding the layout costs.
    fn layout_lines(&self, base: &FlashImage<'_>, built: &FlashImage<'_>) -> [String; 2] {
        let moved = built.splash_block().offset as u64 - base.splash_block().offset as u64;
        // The sector size is a non-zero constant.
        let sector = std::num::NonZeroU32::new(SECTOR_SIZE).unwrap_or(std::num::NonZeroU32::MIN);
        let u = built.sector_use(sector);
        let padding = moved + u.padding_between;
        let name = match self.layout {
            LayoutArg::Sectors => "sectors",
            LayoutArg::Packed => "packed",
        };
        let from = match moved {
            0 => String::new(),
            _ => format!(" (moved from 0x{:X} to a sector boundary)", base.splash_block().offset),
        };
        [
            format!(
                "layout {name}: splash block @0x{:X}{from}; {padding} bytes of 0xFF padding ({moved} before the splash block, {} between images: ~{} ms of link time in a full flash; a differential one skips runs of 4 KiB or more)",
                u.block_offset,
                u.padding_between,
                padding.div_ceil(64)
            ),
            format!("  {}", sector_summary(&u)),
        ]
    }
}

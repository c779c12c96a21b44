//! A pattern sequence from the flags of `fringe dlp sequence`: planned, printed, validated
//! offline, its composites written, and sent in the device's order (PROTOCOL.md §3.5).
//!
//! [`SequenceArgs::resolve`] turns the raw flags into a validated [`SequencePlan`] before any
//! device is opened: anything the device would refuse is refused there with the reason
//! ([`SequenceError`]), and no byte is sent. The argument struct is a clap flag group with the
//! feature `clap`, and a plain struct without it.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use fringe_firmware::folder::{FolderError, PatternFolder, composite_rgb};
use fringe_firmware::sequence::BitDepth;
use fringe_firmware::sequence::composite::{self, DMD_HEIGHT, DMD_WIDTH, images_needed};
use fringe_firmware::sequence::dither::Dither;
use fringe_firmware::sequence::loads::{check_loads, needs_loads};
use fringe_firmware::sequence::plan::{self, PlanError, PlanRequest, SequencePlan, Trigger};
use fringe_firmware::sequence::send::{LutStyle, SendError, SendOptions, Sent, run};
use fringe_firmware::sequence::timing::{
    self, CameraTiming, SyncError, TRIG_OUT_ZERO, plan_camera,
};
use fringe_firmware::sequence::validate::{Validation, validate};
use fringe_protocol::DeviceError;
use fringe_protocol::command::pattern::PatternSource;
use fringe_protocol::lut::LedSelect;
use fringe_protocol::lut::ValidationStatus;

use crate::TransportError;
use crate::open::{DeviceArgs, OpenError, open_device};

/// The flags of `fringe dlp sequence`.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
#[cfg_attr(
    feature = "clap",
    command(group(clap::ArgGroup::new("patterns").required(true).args(["capture", "count"])))
)]
pub struct SequenceArgs {
    /// Capture folder (`capture.toml` + 8-bit PNG patterns, from `fringe patterns`): its
    /// patterns are planned, and packed into 24-bit composites written as BMP and PNG.
    #[cfg_attr(feature = "clap", arg(long, value_name = "DIR"))]
    pub capture: Option<PathBuf>,
    /// Number of patterns (already in flash), instead of --capture.
    #[cfg_attr(feature = "clap", arg(long, value_name = "N"))]
    pub count: Option<usize>,
    /// Bit depth of every pattern, 1…8.
    #[cfg_attr(feature = "clap", arg(long, value_name = "B", value_parser = clap::value_parser!(u8).range(1..=8)))]
    pub bit_depth: u8,
    /// Pattern exposure (µs).
    #[cfg_attr(feature = "clap", arg(long, value_name = "E"))]
    pub exposure_us: u32,
    /// Frame period (µs); default: the exposure, or exposure + 230 µs when patterns wait for
    /// a trigger (room for the black fill), or what the camera needs.
    #[cfg_attr(feature = "clap", arg(long, value_name = "P"))]
    pub period_us: Option<u32>,
    /// What advances the sequence.
    #[cfg_attr(feature = "clap", arg(long, value_enum))]
    pub trigger: Trigger,
    /// Where the bit planes come from.
    #[cfg_attr(feature = "clap", arg(long, value_enum))]
    pub source: SourceArg,
    /// LEDs lit during the patterns.
    #[cfg_attr(feature = "clap", arg(long, value_enum, default_value = "white"))]
    pub led: LedArg,
    /// First flash image holding the patterns (patterns fill images K, K+1, … bit plane by
    /// bit plane in the device's order).
    #[cfg_attr(feature = "clap", arg(long, value_name = "K", default_value_t = 0))]
    pub image_start: u8,
    /// Repeat the sequence instead of playing it once.
    #[cfg_attr(feature = "clap", arg(long))]
    pub repeat: bool,
    /// Camera exposure (µs): plan period and TRIG_OUT_1 delay so that each camera exposure
    /// lies inside one pattern.
    #[cfg_attr(feature = "clap", arg(long, value_name = "C"))]
    pub camera_exposure_us: Option<u32>,
    /// Explain how patterns pack into 24-bit images at each bit depth.
    #[cfg_attr(feature = "clap", arg(long))]
    pub explain: bool,
    /// Camera readout dead time after each exposure (µs), with --camera-exposure-us.
    #[cfg_attr(
        feature = "clap",
        arg(long, value_name = "US", default_value_t = 0, requires = "camera_exposure_us")
    )]
    pub camera_readout_us: u32,
    /// Camera delay from trigger edge to exposure start (ns), with --camera-exposure-us.
    #[cfg_attr(
        feature = "clap",
        arg(long, value_name = "NS", default_value_t = 0, requires = "camera_exposure_us")
    )]
    pub camera_trigger_delay_ns: u32,
    /// With an external trigger: only the first pattern waits for it.
    #[cfg_attr(feature = "clap", arg(long))]
    pub trigger_first_only: bool,
    /// Invert every pattern.
    #[cfg_attr(feature = "clap", arg(long))]
    pub invert: bool,
    /// Time to load one image from flash (µs) assumed by the plan printed before sending and
    /// by --plan-only, which warn when it cannot keep up (default: the 200 ms worst case).
    /// When sending, each image's load time is measured on the device (0x1A3A) and a plan
    /// whose loads cannot keep up is refused before it is configured.
    #[cfg_attr(
        feature = "clap",
        arg(long, value_name = "US", default_value_t = timing::WORST_CASE_IMAGE_LOAD_US)
    )]
    pub image_load_us: u32,
    /// How 8-bit patterns are reduced to lower depths (with --capture).
    #[cfg_attr(
        feature = "clap",
        arg(long, value_enum, default_value_t = fringe_firmware::folder::QUANTISATION, conflicts_with = "count")
    )]
    pub dither: Dither,
    /// Where the composites go (with --capture); default `DIR/composites`.
    #[cfg_attr(feature = "clap", arg(long, value_name = "DIR"))]
    pub composites: Option<PathBuf>,
    /// Pattern-LUT messages: one bulk write (TI) or one per entry (pycrafter4500).
    #[cfg_attr(feature = "clap", arg(long, value_enum, default_value = "bulk"))]
    pub lut_style: LutStyleArg,
    /// Send the image LUT in display order even with two entries (TI reverses them).
    #[cfg_attr(feature = "clap", arg(long))]
    pub no_ti_image_swap: bool,
    /// Send even when offline validation reports warnings (status bits 2–4).
    #[cfg_attr(feature = "clap", arg(long))]
    pub allow_warnings: bool,
    /// Plan, print and validate only; open no device.
    #[cfg_attr(feature = "clap", arg(long, conflicts_with = "dry_run"))]
    pub plan_only: bool,
    /// The device to send to.
    #[cfg_attr(feature = "clap", command(flatten))]
    pub device: DeviceArgs,
}

/// Where the bit planes come from (`--source`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum SourceArg {
    /// Splash images in flash.
    Flash,
    /// The video port.
    Video,
}

/// LEDs lit during the patterns (`--led`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[allow(missing_docs)]
pub enum LedArg {
    None,
    Red,
    Green,
    Yellow,
    Blue,
    Magenta,
    Cyan,
    White,
}

impl From<LedArg> for LedSelect {
    fn from(l: LedArg) -> Self {
        match l {
            LedArg::None => LedSelect::NONE,
            LedArg::Red => LedSelect::RED,
            LedArg::Green => LedSelect::GREEN,
            LedArg::Yellow => LedSelect::YELLOW,
            LedArg::Blue => LedSelect::BLUE,
            LedArg::Magenta => LedSelect::MAGENTA,
            LedArg::Cyan => LedSelect::CYAN,
            LedArg::White => LedSelect::WHITE,
        }
    }
}

/// How the pattern LUT is split into messages (`--lut-style`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum LutStyleArg {
    /// One bulk write (TI).
    Bulk,
    /// One message per entry (pycrafter4500).
    PerEntry,
}

/// Why a sequence was not planned, written or sent.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SequenceError {
    /// Two flags that cannot go together; the message names both.
    #[error("{0}")]
    Combination(&'static str),
    /// The plan breaks a rule of the device.
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// No camera timing fits the pattern timing.
    #[error("camera sync (--camera-exposure-us)")]
    Camera(#[source] SyncError),
    /// The pattern folder could not be read or packed.
    #[error(transparent)]
    Folder(#[from] FolderError),
    /// A composite could not be written.
    #[error("{}: cannot write", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// A composite could not be encoded.
    #[error("{}: cannot encode", path.display())]
    Encode {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: image::ImageError,
    },
    /// The offline validation refuses the plan (or warns, without --allow-warnings).
    #[error(
        "refusing to send: offline validation status 0x{:02x}: {first}{}",
        status.0,
        if *errors { "" } else { " (use --allow-warnings to send anyway)" }
    )]
    Refused {
        /// The status byte the device would report.
        status: ValidationStatus,
        /// The first finding.
        first: String,
        /// True when the findings are errors, false when only warnings.
        errors: bool,
    },
    /// The device could not be opened.
    #[error(transparent)]
    Open(#[from] OpenError),
    /// The measured image loads cannot keep up with the plan.
    #[error("refusing the sequence (measured on the device with 0x1A3A): {0}")]
    Loads(String),
    /// The device's own validation rejected the sequence.
    #[error(
        "the device rejected the sequence (validate status 0x{:02x}: {}); not started",
        .0.0,
        .0.reasons().collect::<Vec<_>>().join("; ")
    )]
    Rejected(ValidationStatus),
    /// Sending failed.
    #[error("sending the sequence")]
    Send(#[source] SendError<DeviceError<TransportError>>),
}

/// The resolved, validated sequence.
#[derive(Debug)]
pub struct Resolved {
    /// The plan.
    pub plan: SequencePlan,
    /// Its offline validation.
    pub validation: Validation,
    /// The pattern folder (with --capture).
    pub folder: Option<PatternFolder>,
}

impl SequenceArgs {
    /// The bit depth (clap keeps it in 1…8; a plain struct is checked).
    fn depth(&self) -> Result<BitDepth, SequenceError> {
        BitDepth::new(self.bit_depth)
            .ok_or(SequenceError::Combination("--bit-depth is outside 1…8"))
    }

    fn request(&self, count: usize, depth: BitDepth, period_us: Option<u32>) -> PlanRequest {
        PlanRequest {
            count,
            depth,
            image_start: self.image_start,
            trigger: self.trigger,
            trigger_first_only: self.trigger_first_only,
            source: match self.source {
                SourceArg::Flash => PatternSource::Flash,
                SourceArg::Video => PatternSource::VideoPort,
            },
            led: self.led.into(),
            exposure_us: self.exposure_us,
            period_us,
            repeat: self.repeat,
            invert: self.invert,
            insert_black: None,
            variable_exposure: false,
        }
    }

    /// Combinations clap cannot see: value-dependent conflicts, named with both options.
    fn check_combinations(&self) -> Result<(), SequenceError> {
        if self.trigger_first_only && self.trigger == Trigger::Internal {
            return Err(SequenceError::Combination(
                "--trigger-first-only needs an external trigger; with --trigger internal no \
                 pattern waits for one",
            ));
        }
        if self.count.is_some() && self.composites.is_some() {
            return Err(SequenceError::Combination(
                "--composites is where --capture's composites go; with --count nothing is written",
            ));
        }
        if self.capture.is_some() && self.source == SourceArg::Video {
            return Err(SequenceError::Combination(
                "--capture writes flash composites; it needs --source flash",
            ));
        }
        Ok(())
    }

    /// Plans and validates the sequence; opens no device.
    pub fn resolve(&self) -> Result<Resolved, SequenceError> {
        self.check_combinations()?;
        let depth = self.depth()?;
        let folder = self.capture.as_deref().map(PatternFolder::open).transpose()?;
        let count = match (self.count, &folder) {
            (Some(n), None) => n,
            (None, Some(f)) => f.files().len(),
            _ => {
                return Err(SequenceError::Combination(
                    "give exactly one of --capture DIR and --count N",
                ));
            }
        };
        let mut period = self.period_us;
        let mut trig_out1 = None;
        if let Some(c) = self.camera_exposure_us {
            let camera = CameraTiming {
                exposure_min_us: c,
                exposure_max_us: c,
                readout_us: self.camera_readout_us,
                trigger_delay_ns: self.camera_trigger_delay_ns,
            };
            let sync = plan_camera(depth, &camera, Some(self.exposure_us), self.period_us)
                .map_err(SequenceError::Camera)?;
            period = Some(sync.period_us);
            trig_out1 = Some((sync.trig_out_rising, TRIG_OUT_ZERO));
        }
        let mut plan: SequencePlan = plan::plan(&self.request(count, depth, period))?;
        plan.trig_out1 = trig_out1;
        let validation = validate(&plan);
        Ok(Resolved { plan, validation, folder })
    }

    /// The plan as printed before sending: packing, camera trigger, steps, image loads and the
    /// offline validation.
    pub fn describe(&self, r: &Resolved) -> Result<String, SequenceError> {
        let depth = self.depth()?;
        let mut out = String::new();
        // Writing into a String cannot fail.
        let _ = self.describe_into(r, depth, &mut out);
        Ok(out)
    }

    fn describe_into(&self, r: &Resolved, depth: BitDepth, out: &mut String) -> std::fmt::Result {
        let count = r.plan.steps().len();
        if self.explain {
            composite::explain(depth, count, out)?;
            writeln!(out)?;
        }
        writeln!(
            out,
            "{count} {depth} patterns → {} image(s) of {} patterns (bit planes: G0–G7 = 0–7, \
             R0–R7 = 8–15, B0–B7 = 16–23)",
            images_needed(depth, count),
            depth.patterns_per_image()
        )?;
        if let (Some(c), Some((rising, _))) = (self.camera_exposure_us, r.plan.trig_out1) {
            writeln!(
                out,
                "camera: exposure {c} µs, TRIG_OUT_1 rising delay code 0x{rising:02x} ({:+.3} µs)",
                f64::from(timing::trig_out_delay_ns(rising)) / 1000.0
            )?;
        }
        plan::describe(&r.plan, self.image_load_us, out)?;
        self.describe_loads(r, out)?;
        if r.validation.is_clean() {
            writeln!(out, "offline validation: OK (status 0x00)")
        } else {
            writeln!(out, "offline validation: status 0x{:02x}", r.validation.status.0)?;
            r.validation.findings.iter().try_for_each(|f| writeln!(out, "  {f}"))
        }
    }

    fn describe_loads(&self, r: &Resolved, out: &mut String) -> std::fmt::Result {
        if !needs_loads(&r.plan) {
            return Ok(());
        }
        let us = self.image_load_us;
        match check_loads(&r.plan, |_| us) {
            Ok(Some(s)) => writeln!(
                out,
                "image loads (assuming {us} µs each; measured on the device before sending): \
                 tightest {s}"
            ),
            Ok(None) => Ok(()),
            Err(e) => writeln!(
                out,
                "warning: assuming {us} µs per image load: {e} (the device's measured loads \
                 decide when sending)"
            ),
        }
    }

    /// Refuses a plan the offline validation rejects, or warns about without
    /// `--allow-warnings`.
    pub fn check_sendable(&self, r: &Resolved) -> Result<(), SequenceError> {
        let v = &r.validation;
        if v.is_ok() && (self.allow_warnings || v.is_clean()) {
            return Ok(());
        }
        let first = v.findings.first().map(|f| f.to_string()).unwrap_or_default();
        Err(SequenceError::Refused { status: v.status, first, errors: !v.is_ok() })
    }

    /// The folder the composites go to (with --capture).
    pub fn composites_dir(&self) -> Option<PathBuf> {
        let dir = self.capture.as_ref()?;
        Some(self.composites.clone().unwrap_or_else(|| dir.join("composites")))
    }

    /// Writes `image_NNN.bmp` and `.png` (24-bit) for every composite of the folder into
    /// `dir`, each through a temporary file renamed into place. Returns each file stem with
    /// the number of patterns it holds.
    pub fn write_composites(
        &self,
        r: &Resolved,
        dir: &Path,
    ) -> Result<Vec<(PathBuf, usize)>, SequenceError> {
        let Some(folder) = &r.folder else { return Ok(Vec::new()) };
        let depth = self.depth()?;
        let per = usize::from(depth.patterns_per_image());
        let composites = folder.composites(depth, self.dither)?;
        std::fs::create_dir_all(dir)
            .map_err(|source| SequenceError::Write { path: dir.to_owned(), source })?;
        let mut written = Vec::new();
        for (j, words) in composites.iter().enumerate() {
            let chunk = (folder.files().len() - j * per).min(per);
            let stem = dir.join(format!("image_{:03}", usize::from(self.image_start) + j));
            write_composite(&stem, words)?;
            written.push((stem, chunk));
        }
        Ok(written)
    }

    /// Opens the device and sends the plan.
    pub fn send(&self, plan: &SequencePlan) -> Result<Sent, SequenceError> {
        let opts = SendOptions {
            lut_style: match self.lut_style {
                LutStyleArg::Bulk => LutStyle::Bulk,
                LutStyleArg::PerEntry => LutStyle::PerEntry,
            },
            ti_image_swap: !self.no_ti_image_swap,
            allow_warnings: self.allow_warnings,
            ..SendOptions::ti_sdk()
        };
        let mut device = open_device(&self.device)?;
        run(&mut device, plan, &opts).map_err(|e| match e {
            SendError::Loads(e) => SequenceError::Loads(e.to_string()),
            SendError::DeviceRejected(status) => SequenceError::Rejected(status),
            e => SequenceError::Send(e),
        })
    }
}

/// One composite as `STEM.bmp` and `STEM.png`.
fn write_composite(stem: &Path, words: &[u32]) -> Result<(), SequenceError> {
    let img = image::RgbImage::from_raw(DMD_WIDTH as u32, DMD_HEIGHT as u32, composite_rgb(words))
        .ok_or_else(|| SequenceError::Write {
            path: stem.to_owned(),
            source: std::io::Error::other("composite buffer size"),
        })?;
    for (ext, format) in [("bmp", image::ImageFormat::Bmp), ("png", image::ImageFormat::Png)] {
        let path = stem.with_extension(ext);
        let name = path.file_name().map(|n| n.to_string_lossy()).unwrap_or_default();
        let tmp = path.with_file_name(format!(".{name}.tmp"));
        img.save_with_format(&tmp, format)
            .map_err(|source| SequenceError::Encode { path: tmp.clone(), source })?;
        std::fs::rename(&tmp, &path).map_err(|source| SequenceError::Write { path, source })?;
    }
    Ok(())
}

//! The whole reconstruction of a capture folder into an output folder.
//!
//! The pieces of a reconstruction that [`crate::plan`] composes: [`load_capture`] →
//! a decoder's [`DecodeResult`] (the streaming phase-shift decoder is one) → [`finish`]
//! (triangulation and the output folder). Nothing here reads a capture's `truth/`.
//!
//! The output folder (`OUT`) is: `phase.npy`, `modulation.npy`, `mask.png`,
//! `phase.png`, `modulation.png`, with a `rig.toml` also `depth.npy` and `points.ply`, when
//! [`ReconstructOptions::intermediates`] asks for them `intermediate/*.npy` listed as `panels`,
//! and `reconstruction.json` written last (with the [`StageTimes`]). The files are streamed
//! through buffered writers, in parallel. The folder is
//! written as one unit ([`io::out_dir`]: a staged sibling renamed into place, the previous output
//! kept until then and then removed whole, so no stale file of an earlier run survives). The
//! output folder must not overlap the capture and, when it exists, must be empty or a previous
//! output. All inputs are loaded and checked, and all outputs computed, before anything is
//! written, so a bad input leaves nothing behind.
//!
//! The library stays UI-free: progress is reported through the [`Progress`] trait.

use std::path::{Path, PathBuf};

use crate::capture::{CAPTURE_FILE, CaptureSpec, RIG_FILE};
use crate::decode::{DecodePlan, Decoded, Thresholds};
use crate::error::ReconError;
use crate::frames::{FrameData, FrameSet, load_frames_with};
use crate::io::{self, npy, ply};
use crate::manifest::{Entries, Manifest, PanelEntry, TriangulationInfo};
use crate::rig::{Rig, RigFile};
use crate::triangulate::{Cloud, sensitivity, triangulate};
use crate::unwrap::UnwrapMethod;
use fringe_viz::{self as viz, Colormap, MapStyle, Range};

/// Warn when the fringes used give this many times the depth error of the other orientation.
const SENSITIVITY_WARN_RATIO: f64 = 4.0;

pub use crate::manifest::MANIFEST_FILE;
/// Sub-folder of the output folder holding intermediate maps.
pub const INTERMEDIATE_DIR: &str = "intermediate";

/// Options of a reconstruction.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct ReconstructOptions {
    /// The streaming decoder's scheme; the plan sets it from its [`crate::plan::Unwrap`].
    pub(crate) unwrap: UnwrapMethod,
    /// Minimum modulation `B` (grey levels) at every frequency for a valid pixel. Default 5.
    pub min_modulation: f32,
    /// Saturation level: a pixel with any sample at or above it is invalid. `None` (default)
    /// means the full scale of the input (255 for 8-bit, 65535 for 16-bit).
    pub saturation: Option<f32>,
    /// Minimum background `A` (grey levels) for a valid pixel (shadow test). Default 0 (off:
    /// shadows are caught by the modulation threshold).
    pub min_background: f32,
    /// Write `intermediate/` maps (wrapped phases, beats, order, background, error). Default
    /// off: they are several times the size of the results and only the report shows them.
    pub intermediates: bool,
    /// Triangulate when a rig is available. Default on.
    pub triangulate: bool,
    /// Calibration to use instead of `DIR/rig.toml`.
    pub rig: Option<PathBuf>,
    /// Allow `images.files` entries outside the capture folder (absolute paths, `..`, links).
    /// Default off: a capture reads only inside its folder.
    pub allow_outside_files: bool,
}

impl Default for ReconstructOptions {
    fn default() -> Self {
        Self {
            unwrap: UnwrapMethod::Auto,
            min_modulation: 5.0,
            saturation: None,
            min_background: 0.0,
            intermediates: false,
            triangulate: true,
            rig: None,
            allow_outside_files: false,
        }
    }
}

/// Progress of a long reconstruction, reported by stage. All methods default to doing nothing.
pub trait Progress {
    /// A new stage starts with `total` units of work.
    fn stage(&mut self, _name: &str, _total: u64) {}
    /// `done` units of the current stage are complete.
    fn set(&mut self, _done: u64) {}
    /// Everything is done.
    fn finish(&mut self) {}
}

/// A [`Progress`] that ignores everything.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoProgress;
impl Progress for NoProgress {}

/// A loaded capture folder.
#[derive(Debug, Clone)]
pub struct Capture {
    /// The folder (absolute when it could be resolved).
    pub dir: PathBuf,
    /// Its `capture.toml`.
    pub spec: CaptureSpec,
    /// The frames.
    pub frames: FrameSet,
    /// The calibration, when present.
    pub rig: Option<Rig>,
    /// Seconds spent reading and decoding the frames (the `read` stage of [`StageTimes`]).
    pub read_seconds: f64,
    /// What the calibration's plausibility checks found unusual (each names `rig.toml`).
    pub rig_warnings: Vec<String>,
}

/// What a reconstruction produced.
#[derive(Debug, Clone, PartialEq)]
pub struct ReconstructSummary {
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// Decoding method (`phase-shift`).
    pub method: String,
    /// Unwrapping scheme used (`heterodyne`, `hierarchical`).
    pub unwrap: String,
    /// Fraction of valid pixels.
    pub valid_fraction: f64,
    /// Number of triangulated points (0 without a rig).
    pub points: usize,
    /// Files written, relative to the output folder, manifest last.
    pub files: Vec<String>,
    /// Warnings (also in the manifest).
    pub warnings: Vec<String>,
    /// Wall-clock time of each stage (also in the manifest).
    pub timings: StageTimes,
}

/// One line (`1280x1024 phase-shift (heterodyne unwrapping), 97.1% valid, 1310720 points`),
/// then one `warning: …` line per warning.
impl std::fmt::Display for ReconstructSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (w, h, valid) = (self.width, self.height, 100.0 * self.valid_fraction);
        write!(f, "{w}x{h} {} ({} unwrapping), {valid:.1}% valid", self.method, self.unwrap)?;
        if self.points > 0 {
            write!(f, ", {} points", self.points)?;
        }
        self.warnings.iter().try_for_each(|w| write!(f, "\nwarning: {w}"))
    }
}

/// Wall-clock seconds of the stages of one reconstruction, as `reconstruction.json` lists them
/// under `stage_seconds`.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct StageTimes {
    /// Reading and decoding the frames (PNG/BMP) into memory.
    pub read: f64,
    /// Phase retrieval (for the streaming phase-shift decoder, with its unwrapping).
    pub decode: f64,
    /// A separate unwrapping pass; `None` when the decoder unwraps in its own pass.
    pub unwrap: Option<f64>,
    /// Triangulation to depth and points (0 without a rig).
    pub triangulate: f64,
    /// Rendering, encoding and writing every output file but the manifest.
    pub write: f64,
}

impl StageTimes {
    /// The sum of every stage, seconds.
    pub fn total(&self) -> f64 {
        self.read + self.decode + self.unwrap.unwrap_or(0.0) + self.triangulate + self.write
    }
}

/// `stage times:`, then one line per stage in milliseconds and the total.
impl std::fmt::Display for StageTimes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let ms = |s: f64| format!("{:8.1} ms", 1e3 * s);
        let unwrap = self.unwrap.map_or_else(|| "(in the decode pass)".into(), ms);
        writeln!(f, "stage times:")?;
        writeln!(f, "  read        {}", ms(self.read))?;
        writeln!(f, "  decode      {}", ms(self.decode))?;
        writeln!(f, "  unwrap      {unwrap}")?;
        writeln!(f, "  triangulate {}", ms(self.triangulate))?;
        writeln!(f, "  write       {}", ms(self.write))?;
        write!(f, "  total       {}", ms(self.total()))
    }
}

/// An intermediate map for the report.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// File relative to the output folder, e.g. `intermediate/wrapped_f73.npy`.
    pub file: String,
    /// Panel kind (`wrapped_phase`, `beat_phase`, `fringe_order`, `background`, ...).
    pub kind: String,
    /// Human title.
    pub title: String,
    /// Paper equation, or empty.
    pub equation: String,
    /// The map, `width × height`.
    pub data: Vec<f32>,
}

/// The result of a decoder, before triangulation and writing.
#[derive(Debug, Clone, PartialEq)]
pub struct DecodeResult {
    /// Phase (highest frequency, absolute, NaN invalid), modulation and mask.
    pub decoded: Decoded,
    /// Frequency whose absolute phase `decoded.phase` is.
    pub frequency: u32,
    /// `method` of the manifest (`phase-shift`).
    pub method: String,
    /// `unwrap` of the manifest.
    pub unwrap: String,
    /// Intermediate maps to write and list.
    pub panels: Vec<Panel>,
    /// The decoder's own manifest tables (e.g. `ftp`).
    pub entries: Entries,
    /// Warnings.
    pub warnings: Vec<String>,
}

/// Loads and checks a capture folder: `capture.toml`, every frame, and `rig.toml` (or
/// `rig_override`) when present.
pub fn load_capture(
    dir: &Path,
    rig_override: Option<&Path>,
    progress: &mut dyn Progress,
) -> Result<Capture, ReconError> {
    load_capture_with(dir, rig_override, false, progress)
}

/// [`load_capture`] with the options' calibration override and file policy.
pub fn load_capture_for(
    dir: &Path,
    opts: &ReconstructOptions,
    progress: &mut dyn Progress,
) -> Result<Capture, ReconError> {
    load_capture_with(dir, opts.rig.as_deref(), opts.allow_outside_files, progress)
}

/// [`load_capture`], optionally allowing frames outside the capture folder.
pub fn load_capture_with(
    dir: &Path,
    rig_override: Option<&Path>,
    allow_outside_files: bool,
    progress: &mut dyn Progress,
) -> Result<Capture, ReconError> {
    let spec = CaptureSpec::load(dir)?;
    let rig_path = rig_override.map(Path::to_path_buf).unwrap_or_else(|| dir.join(RIG_FILE));
    // Present means present: a rig.toml that is a FIFO, a device or a folder is an error, not
    // silently no calibration (and never a read that blocks).
    let rig_file = if rig_override.is_some() || std::fs::symlink_metadata(&rig_path).is_ok() {
        Some(RigFile::load(&rig_path)?)
    } else {
        None
    };
    if let Some(r) = &rig_file {
        check_rig_fits(r, &rig_path, dir, &spec, allow_outside_files)?;
    }
    let (rig, rig_warnings) = match rig_file {
        Some(f) => {
            let name = rig_path.display();
            (Some(f.rig), f.warnings.iter().map(|w| format!("{name}: {w}")).collect())
        }
        None => (None, Vec::new()),
    };
    progress.stage("loading frames", spec.images.files.len() as u64);
    let start = std::time::Instant::now();
    let frames = load_frames_with(dir, &spec, allow_outside_files, |n| progress.set(n as u64))?;
    if let Some(r) = &rig
        && (r.camera.width as usize, r.camera.height as usize) != (frames.width, frames.height)
    {
        return Err(ReconError::CameraSize {
            path: rig_path,
            camera: [r.camera.width, r.camera.height],
            frames: [frames.width as u32, frames.height as u32],
            first: spec.images.files.first().cloned().unwrap_or_default(),
        });
    }
    let dir = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_owned());
    let read_seconds = start.elapsed().as_secs_f64();
    Ok(Capture { dir, spec, frames, rig, rig_warnings, read_seconds })
}

/// Checks, before any frame is decoded, that a rig fits the capture: its projector addresses the
/// pattern's pixels ([`RigFile::check_pattern`]) and its camera is the size of the frames (read
/// from the first frame's header; every other frame is checked against that one).
fn check_rig_fits(
    rig: &RigFile,
    rig_path: &Path,
    dir: &Path,
    spec: &CaptureSpec,
    allow_outside_files: bool,
) -> Result<(), ReconError> {
    let p = &spec.pattern;
    rig.check_pattern(p.width, p.height)
        .map_err(|source| ReconError::ProjectorSize { path: rig_path.to_owned(), source })?;
    let Some(first) = spec.images.files.first() else { return Ok(()) };
    let (_, h) = crate::frames::frame_header(dir, first, allow_outside_files)?;
    let cam = &rig.rig.camera;
    if (cam.width, cam.height) != (h.width, h.height) {
        return Err(ReconError::CameraSize {
            path: rig_path.to_owned(),
            camera: [cam.width, cam.height],
            frames: [h.width, h.height],
            first: first.clone(),
        });
    }
    Ok(())
}

/// Decodes a loaded capture with N-step phase shifting and temporal unwrapping (the streaming
/// decoder the plan runs for heterodyne and hierarchical unwrapping).
pub(crate) fn decode_phase_shift(
    capture: &Capture,
    opts: &ReconstructOptions,
    progress: &mut dyn Progress,
) -> Result<DecodeResult, ReconError> {
    let (w, h) = (capture.frames.width, capture.frames.height);
    let pattern = &capture.spec.pattern;
    let thresholds = Thresholds {
        min_modulation: opts.min_modulation,
        saturation: opts.saturation.unwrap_or(capture.frames.full_scale()),
        min_background: opts.min_background,
    };
    let plan = DecodePlan::new(pattern, w, h, opts.unwrap, thresholds)?;
    progress.stage("decoding", 1);
    let mut decoded = Decoded::new(w, h);
    let mut inter = opts.intermediates.then(|| plan.new_intermediates());
    match &capture.frames.data {
        FrameData::U8(f) => {
            let refs: Vec<&[u8]> = f.iter().map(Vec::as_slice).collect();
            plan.decode(&refs, &mut decoded, inter.as_mut());
        }
        FrameData::U16(f) => {
            let refs: Vec<&[u16]> = f.iter().map(Vec::as_slice).collect();
            plan.decode(&refs, &mut decoded, inter.as_mut());
        }
    }
    progress.set(1);
    let scheme = plan.scheme();
    let mut panels = Vec::new();
    if let Some(inter) = inter {
        for (fi, data) in inter.wrapped.into_iter().enumerate() {
            let f = pattern.frequencies[fi];
            panels.push(Panel {
                file: format!("{INTERMEDIATE_DIR}/wrapped_f{f}.npy"),
                kind: "wrapped_phase".into(),
                title: format!("Wrapped phase, f = {f}"),
                equation: "eq. 10".into(),
                data,
            });
        }
        for (beat, data) in scheme.beats().into_iter().zip(inter.beats) {
            panels.push(Panel {
                file: format!("{INTERMEDIATE_DIR}/beat_{}.npy", beat.name),
                kind: "beat_phase".into(),
                title: format!("Beat phase φ{}, f = {}", &beat.name[1..], beat.frequency),
                equation: beat.equation.into(),
                data,
            });
        }
        let hf = scheme.highest_frequency();
        panels.push(Panel {
            file: format!("{INTERMEDIATE_DIR}/order.npy"),
            kind: "fringe_order".into(),
            title: format!("Fringe order k, f = {hf}"),
            equation: if scheme.method_name() == "heterodyne" { "eq. 24" } else { "" }.into(),
            data: inter.order,
        });
        panels.push(Panel {
            file: format!("{INTERMEDIATE_DIR}/background.npy"),
            kind: "background".into(),
            title: format!("Background A, f = {hf}"),
            equation: String::new(),
            data: inter.background,
        });
    }
    let mut warnings = Vec::new();
    let low = decoded.modulation.iter().filter(|&&b| !(b >= opts.min_modulation)).count();
    if low > 0 {
        warnings.push(format!(
            "{} of pixels below modulation threshold {}",
            share(low, w * h),
            opts.min_modulation
        ));
    }
    Ok(DecodeResult {
        frequency: scheme.highest_frequency(),
        method: "phase-shift".into(),
        unwrap: scheme.method_name().into(),
        decoded,
        panels,
        entries: Entries::default(),
        warnings,
    })
}

/// `n` of `d` as a percentage for messages: one decimal, or for shares below 0.1% four
/// decimals and the count (so a handful of pixels does not read "0.0%").
pub(crate) fn share(n: usize, d: usize) -> String {
    let p = 100.0 * n as f64 / d.max(1) as f64;
    if p >= 0.1 || n == 0 { format!("{p:.1}%") } else { format!("{p:.4}% ({n} pixels)") }
}

/// Checks an output folder before any work: not overlapping the capture, empty or a previous
/// reconstruction (it holds [`MANIFEST_FILE`]), parent writable ([`io::out_dir`]).
pub fn check_output(capture_dir: &Path, out_dir: &Path) -> Result<(), ReconError> {
    Ok(io::out_dir::check_output_dir(out_dir, &[capture_dir], MANIFEST_FILE)?)
}

/// One file of the output folder and what it holds.
enum Output<'a> {
    /// A `width × height` map as `.npy`.
    Npy(&'a [f32]),
    /// The validity mask as an 8-bit grey PNG.
    Mask(&'a [u8]),
    /// A map rendered with a colour map as PNG.
    Map(&'a [f32], MapStyle),
    /// The point cloud as binary PLY, with a header comment.
    Ply(&'a [ply::PlyPoint], String),
}

/// Writes `out` as `name` into `staged`, streaming through a buffered writer.
fn write_output(
    staged: &io::out_dir::StagedDir,
    name: &str,
    out: &Output<'_>,
    (w, h): (usize, usize),
) -> Result<(), ReconError> {
    let encode_err = |message: String| ReconError::Write {
        path: staged.target().join(name),
        source: std::io::Error::other(message),
    };
    match out {
        Output::Npy(data) => staged.write_with(name, |f| npy::write_to(f, &[h, w], data))?,
        Output::Ply(points, comment) => {
            staged.write_with(name, |f| ply::write_to(f, points, comment))?
        }
        Output::Mask(mask) => staged.write_with(name, |f| {
            let encoder = image::codecs::png::PngEncoder::new_with_quality(
                f,
                image::codecs::png::CompressionType::Fast,
                image::codecs::png::FilterType::Adaptive,
            );
            image::ImageEncoder::write_image(
                encoder,
                mask,
                w as u32,
                h as u32,
                image::ExtendedColorType::L8,
            )
            .map_err(std::io::Error::other)
        })?,
        Output::Map(data, style) => {
            let img = viz::render_map(data, w, h, style).map_err(|e| encode_err(e.to_string()))?;
            // Opaque maps as RGB, otherwise RGBA; fast deflate (these are previews, and the
            // default compression took most of the writing time).
            let (iw, ih) = img.dimensions();
            let opaque = img.pixels().all(|p| p.0[3] == 255);
            let (raw, colour) = if opaque {
                let rgb = image::DynamicImage::ImageRgba8(img).into_rgb8();
                (rgb.into_raw(), image::ExtendedColorType::Rgb8)
            } else {
                (img.into_raw(), image::ExtendedColorType::Rgba8)
            };
            staged.write_with(name, |f| {
                let encoder = image::codecs::png::PngEncoder::new_with_quality(
                    f,
                    image::codecs::png::CompressionType::Fast,
                    image::codecs::png::FilterType::Adaptive,
                );
                image::ImageEncoder::write_image(encoder, &raw, iw, ih, colour)
                    .map_err(std::io::Error::other)
            })?;
        }
    }
    Ok(())
}

/// Triangulates (when a rig is present) and writes the output folder, manifest last.
///
/// The capture's `truth/` (when a simulated capture has one) is never read: errors against it
/// are measured afterwards, from the written folder, by `fringe_sim::eval`.
pub fn finish(
    capture: &Capture,
    result: DecodeResult,
    out_dir: &Path,
    opts: &ReconstructOptions,
    progress: &mut dyn Progress,
) -> Result<ReconstructSummary, ReconError> {
    finish_timed(capture, result, out_dir, opts, progress, 0.0)
}

/// [`finish`], recording `decode_seconds` (the decoder's time) in the stage timings.
///
/// Every output file is streamed to disk through its own buffered writer, the files in
/// parallel; nothing is encoded into memory whole except the rendered PNG maps.
pub fn finish_timed(
    capture: &Capture,
    mut result: DecodeResult,
    out_dir: &Path,
    opts: &ReconstructOptions,
    progress: &mut dyn Progress,
    decode_seconds: f64,
) -> Result<ReconstructSummary, ReconError> {
    let (w, h) = (capture.frames.width, capture.frames.height);
    check_output(&capture.dir, out_dir)?;
    result.warnings.extend(capture.rig_warnings.iter().cloned());
    check_valid(capture, &result.decoded, opts)?;
    let mut timings =
        StageTimes { read: capture.read_seconds, decode: decode_seconds, ..StageTimes::default() };
    let start = std::time::Instant::now();
    let cloud = match (&capture.rig, opts.triangulate) {
        (Some(rig), true) => Some(triangulate_result(capture, rig, &mut result, progress)),
        _ => None,
    };
    timings.triangulate = start.elapsed().as_secs_f64();

    let start = std::time::Instant::now();
    let files = output_files(capture, &result, cloud.as_ref());
    // Write: the whole folder as one unit (staged sibling renamed into place), the files in
    // parallel, the manifest last.
    progress.stage("writing", files.len() as u64 + 1);
    let staged = io::out_dir::StagedDir::new(out_dir)?;
    {
        use rayon::prelude::*;
        files
            .par_iter()
            .with_max_len(1)
            .try_for_each(|(name, out)| write_output(&staged, name, out, (w, h)))?;
    }
    progress.set(files.len() as u64);
    timings.write = start.elapsed().as_secs_f64();

    let names = output_names(&result, cloud.is_some());
    let valid_fraction = result.decoded.valid_fraction();
    let mut manifest = manifest(capture, &result, opts, &names, cloud.as_ref());
    manifest.stage_seconds = Some(timings);
    let manifest_bytes = manifest.to_json();
    staged.write(MANIFEST_FILE, &manifest_bytes)?;
    staged.commit()?;
    progress.finish();

    Ok(ReconstructSummary {
        width: w,
        height: h,
        method: result.method,
        unwrap: result.unwrap,
        valid_fraction,
        points: cloud.as_ref().map_or(0, |c| c.points.len()),
        files: names,
        warnings: result.warnings,
        timings,
    })
}

/// Fails with the reasons when the decoder kept no pixel at all.
fn check_valid(
    capture: &Capture,
    d: &Decoded,
    opts: &ReconstructOptions,
) -> Result<(), ReconError> {
    if d.valid_fraction() == 0.0 {
        let saturation = opts.saturation.unwrap_or(capture.frames.full_scale());
        return Err(ReconError::NoValidPixels(crate::validity::NoValidPixels::count(
            &capture.frames,
            &d.modulation,
            saturation,
            opts.min_modulation,
        )));
    }
    Ok(())
}

/// Triangulates the decoded phase with `rig`, noting the fringes' depth sensitivity in
/// `result` (and warning when the other orientation would be much more sensitive).
fn triangulate_result(
    capture: &Capture,
    rig: &Rig,
    result: &mut DecodeResult,
    progress: &mut dyn Progress,
) -> Cloud {
    let (w, h) = (capture.frames.width, capture.frames.height);
    let pattern = &capture.spec.pattern;
    progress.stage("triangulating", 1);
    let d = &result.decoded;
    let c = triangulate(rig, pattern, result.frequency, w, h, &d.phase, &d.modulation);
    let vertical = pattern.orientation == crate::Orientation::Vertical;
    if let Some(s) = sensitivity(rig, vertical, &c.points) {
        result.entries.triangulation = Some(TriangulationInfo {
            depth_mm_per_mrad: Some(s.depth_mm_per_mrad),
            other_orientation_depth_mm_per_mrad: Some(s.other_orientation_depth_mm_per_mrad),
            definition: Some(
                "median depth change per milliradian of projector angle across the fringes".into(),
            ),
            ..Default::default()
        });
        if s.ratio() > SENSITIVITY_WARN_RATIO {
            let (this, other) =
                if vertical { ("vertical", "horizontal") } else { ("horizontal", "vertical") };
            result.warnings.push(format!(
                "{this} fringes on this rig: depth changes {:.3} mm per mrad of projector angle across them, \
                 {:.0}x less sensitive than {other} fringes ({:.3} mm/mrad): the camera-projector baseline \
                 runs nearly along the fringes, so every phase error becomes a large depth error; project {other} fringes",
                s.depth_mm_per_mrad,
                s.ratio(),
                s.other_orientation_depth_mm_per_mrad
            ));
        }
    }
    progress.set(1);
    c
}

/// The files of the output folder but the manifest, rendered PNGs first (the longest jobs
/// start first).
fn output_files<'a>(
    capture: &Capture,
    result: &'a DecodeResult,
    cloud: Option<&'a Cloud>,
) -> Vec<(String, Output<'a>)> {
    let d = &result.decoded;
    let f = result.frequency;
    let phase_title = if is_relative(&result.unwrap) {
        format!("Unwrapped phase (up to a constant 2πk), f = {f}")
    } else {
        format!("Absolute phase, f = {f}")
    };
    let mut files: Vec<(String, Output<'_>)> = vec![
        (
            "phase.png".into(),
            Output::Map(
                &d.phase,
                MapStyle::new(Colormap::Viridis, "phase", "rad").with_title(&phase_title),
            ),
        ),
        (
            "modulation.png".into(),
            Output::Map(
                &d.modulation,
                MapStyle::new(Colormap::Inferno, "modulation B", "grey levels")
                    .with_title("Modulation B")
                    .with_range(Range::Robust),
            ),
        ),
        ("phase.npy".into(), Output::Npy(&d.phase)),
        ("modulation.npy".into(), Output::Npy(&d.modulation)),
        ("mask.png".into(), Output::Mask(&d.mask)),
    ];
    if let Some(c) = cloud {
        files.push(("depth.npy".into(), Output::Npy(&c.depth)));
        let comment = format!(
            "fringe {} reconstruction of {}\nx y z in mm (camera frame), quality = modulation B",
            env!("CARGO_PKG_VERSION"),
            capture.dir.display()
        );
        files.push(("points.ply".into(), Output::Ply(&c.points, comment)));
    }
    for p in &result.panels {
        files.push((p.file.clone(), Output::Npy(&p.data)));
    }
    files
}

/// The names of the output folder's files as the manifest lists them, itself last.
fn output_names(result: &DecodeResult, cloud: bool) -> Vec<String> {
    let mut names: Vec<String> = vec![
        "phase.npy".into(),
        "modulation.npy".into(),
        "mask.png".into(),
        "phase.png".into(),
        "modulation.png".into(),
    ];
    if cloud {
        names.extend(["depth.npy".into(), "points.ply".into()]);
    }
    names.extend(result.panels.iter().map(|p| p.file.clone()));
    names.push(MANIFEST_FILE.into());
    names
}

/// The manifest of a decode result written as `files`.
fn manifest(
    capture: &Capture,
    result: &DecodeResult,
    opts: &ReconstructOptions,
    files: &[String],
    cloud: Option<&Cloud>,
) -> Manifest {
    let (w, h) = (capture.frames.width, capture.frames.height);
    let pattern = &capture.spec.pattern;
    let relative = is_relative(&result.unwrap);
    // JSON text is Unicode: a path that is not UTF-8 is also kept exactly, as its bytes.
    #[cfg(unix)]
    let capture_path_bytes = {
        use std::os::unix::ffi::OsStrExt;
        capture.dir.to_str().is_none().then(|| capture.dir.as_os_str().as_bytes().to_vec())
    };
    #[cfg(not(unix))]
    let capture_path_bytes = None;
    let orientation = match pattern.orientation {
        crate::Orientation::Vertical => "vertical",
        crate::Orientation::Horizontal => "horizontal",
    };
    Manifest {
        tool: Some("fringe".into()),
        version: Some(env!("CARGO_PKG_VERSION").into()),
        capture: Some(capture.dir.display().to_string()),
        capture_path_bytes,
        method: Some(result.method.clone()),
        unwrap: Some(result.unwrap.clone()),
        width: Some(w),
        height: Some(h),
        frequencies: pattern.frequencies.clone(),
        steps: Some(pattern.steps),
        orientation: Some(orientation.into()),
        phase_frequency: Some(result.frequency),
        phase_reference: Some(if relative { "relative" } else { "absolute" }.into()),
        valid_fraction: Some(result.decoded.valid_fraction()),
        min_modulation: Some(opts.min_modulation),
        points: cloud.map(|c| c.points.len()),
        files: files.to_vec(),
        panels: result
            .panels
            .iter()
            .map(|p| PanelEntry::new(&p.file, &p.kind, &p.title, &p.equation))
            .collect(),
        warnings: result.warnings.clone(),
        stage_seconds: None,
        entries: result.entries.clone(),
        extra: Default::default(),
    }
}

/// True when the unwrapping method `unwrap` (a manifest name) fixes the phase only up to a
/// constant `2πk` (spatial unwrapping): the manifest's `phase_reference` is then `relative`.
pub fn is_relative(unwrap: &str) -> bool {
    matches!(unwrap, "least-squares" | "quality")
}

/// The name of the capture description, for messages.
pub fn capture_file(dir: &Path) -> PathBuf {
    dir.join(CAPTURE_FILE)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::capture::{ImagesSpec, Orientation, PatternSpec};
    use crate::rig::{Intrinsics, Pose};

    fn rig() -> Rig {
        Rig {
            camera: Intrinsics {
                width: 48,
                height: 32,
                fx: 60.0,
                fy: 60.0,
                cx: 23.5,
                cy: 15.5,
                distortion: [-0.02, 0.0, 0.0, 0.0, 0.0],
            },
            projector: Intrinsics {
                width: 912,
                height: 1140,
                fx: 1000.0,
                fy: 2000.0,
                cx: 456.0,
                cy: 570.0,
                distortion: [0.0; 5],
            },
            pose: Pose { rotation: Pose::rotation_y(-0.2), translation: [120.0, 0.0, 10.0] },
            reference_plane: None,
        }
    }

    /// A noise-free 16-bit capture of the plane z = 500 mm, with truth/ and rig.toml.
    fn write_plane_capture(dir: &Path) -> Vec<f64> {
        let rig = rig();
        let (w, h) = (48usize, 32usize);
        let pattern = PatternSpec {
            width: 912,
            height: 1140,
            orientation: Orientation::Vertical,
            steps: 4,
            frequencies: vec![73, 64, 56],
            shift: 1,
            offset: 0.0,
            gamma: None,
        };
        let mut proj_x = vec![f64::NAN; w * h];
        let mut depth = vec![f32::NAN; w * h];
        for v in 0..h {
            for u in 0..w {
                let d = rig.camera.ray(u as f64, v as f64);
                let x = [d[0] * 500.0, d[1] * 500.0, 500.0];
                let (col, _) = rig.projector.project(rig.pose.apply(x)).unwrap();
                proj_x[v * w + u] = col;
                depth[v * w + u] = 500.0;
            }
        }
        let mut files = Vec::new();
        for &f in &pattern.frequencies {
            for k in 0..4 {
                let data: Vec<u16> = proj_x
                    .iter()
                    .map(|&x| {
                        let phi = std::f64::consts::TAU * f64::from(f) * x / 912.0;
                        let d = std::f64::consts::TAU * k as f64 / 4.0;
                        (30000.0 + 25000.0 * (phi + d).cos()).round() as u16
                    })
                    .collect();
                let img =
                    image::ImageBuffer::<image::Luma<u16>, _>::from_raw(48, 32, data).unwrap();
                let name = CaptureSpec::default_file_name(f, k);
                img.save(dir.join(&name)).unwrap();
                files.push(name);
            }
        }
        let spec = CaptureSpec { pattern, images: ImagesSpec { files }, gray: None };
        std::fs::write(dir.join(CAPTURE_FILE), spec.to_toml()).unwrap();
        std::fs::write(dir.join(RIG_FILE), rig.to_toml()).unwrap();
        let t = dir.join("truth");
        std::fs::create_dir(&t).unwrap();
        npy::write(&t.join("projector_x.npy"), &[h, w], &proj_x).unwrap();
        npy::write(&t.join("depth.npy"), &[h, w], &depth).unwrap();
        std::fs::write(t.join("truth.toml"), "scene = \"plane\"\nnoise_sigma = 2.0\n").unwrap();
        proj_x
    }

    #[test]
    fn reconstructs_a_plane_and_writes_the_folder() {
        let tmp = tempfile::tempdir().unwrap();
        let cap = tmp.path().join("cap");
        std::fs::create_dir(&cap).unwrap();
        let proj_x = write_plane_capture(&cap);
        let out = tmp.path().join("out");
        struct Count(Vec<String>);
        impl Progress for Count {
            fn stage(&mut self, name: &str, _: u64) {
                self.0.push(name.to_owned());
            }
        }
        let mut prog = Count(Vec::new());
        let mut request = crate::plan::Request::default();
        request.options.intermediates = true;
        let s = crate::plan::reconstruct(&cap, &out, request, &mut prog).unwrap();
        assert_eq!(prog.0.first().map(String::as_str), Some("loading frames"));
        assert_eq!(s.unwrap, "heterodyne");
        assert_eq!(s.valid_fraction, 1.0);
        assert_eq!(s.points, 48 * 32);
        // Against the projector columns the capture was rendered from: absolute phase of 73.
        let (_, phase) = npy::read::<f32>(&out.join("phase.npy")).unwrap();
        let worst = phase
            .iter()
            .zip(&proj_x)
            .map(|(&p, &x)| (f64::from(p) - std::f64::consts::TAU * 73.0 * x / 912.0).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-2, "largest phase error {worst} rad");
        for f in [
            "phase.npy",
            "modulation.npy",
            "mask.png",
            "phase.png",
            "modulation.png",
            "depth.npy",
            "points.ply",
            "intermediate/wrapped_f56.npy",
            "intermediate/beat_f12.npy",
            "intermediate/order.npy",
            MANIFEST_FILE,
        ] {
            assert!(out.join(f).is_file(), "{f}");
            assert!(s.files.iter().any(|x| x == f), "{f} not listed");
        }
        let (shape, depth) = npy::read::<f32>(&out.join("depth.npy")).unwrap();
        assert_eq!(shape, vec![32, 48]);
        assert!(depth.iter().all(|z| (z - 500.0).abs() < 0.1));
        let pts = ply::decode(&std::fs::read(out.join("points.ply")).unwrap()).unwrap();
        assert_eq!(pts.len(), 48 * 32);
        assert!((pts[0].quality - 25000.0).abs() < 5.0);
        let m: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join(MANIFEST_FILE)).unwrap()).unwrap();
        assert_eq!(m["phase_reference"], "absolute");
        assert!(m.get("truth").is_none(), "{m}");
        let kinds: Vec<&str> =
            m["panels"].as_array().unwrap().iter().map(|p| p["kind"].as_str().unwrap()).collect();
        for k in ["wrapped_phase", "beat_phase", "fringe_order", "background"] {
            assert!(kinds.contains(&k), "{k} panel");
        }
        let mask = image::open(out.join("mask.png")).unwrap().to_luma8();
        assert!(mask.as_raw().iter().all(|&v| v == 255));
        let t = &m["stage_seconds"];
        for k in ["read", "decode", "triangulate", "write"] {
            assert!(t[k].as_f64().is_some_and(|v| v >= 0.0), "{k}: {t}");
        }
        assert!(t["unwrap"].is_null(), "the streaming decoder unwraps in its pass: {t}");
    }

    #[test]
    fn intermediates_are_written_only_when_asked() {
        let tmp = tempfile::tempdir().unwrap();
        let cap = tmp.path().join("cap");
        std::fs::create_dir(&cap).unwrap();
        write_plane_capture(&cap);
        let out = tmp.path().join("out");
        let s = crate::plan::reconstruct(&cap, &out, Default::default(), &mut NoProgress).unwrap();
        assert!(!out.join(INTERMEDIATE_DIR).exists());
        assert!(s.files.iter().all(|f| !f.starts_with(INTERMEDIATE_DIR)), "{:?}", s.files);
        // The streamed outputs are the bytes of the in-memory encoders.
        let d = std::fs::read(out.join("phase.npy")).unwrap();
        let (shape, phase) = npy::decode::<f32>(&d).unwrap();
        assert_eq!(npy::encode(&shape, &phase), d);
        let p = std::fs::read(out.join("points.ply")).unwrap();
        let pts = ply::decode(&p).unwrap();
        let comment = format!(
            "fringe {} reconstruction of {}\nx y z in mm (camera frame), quality = modulation B",
            env!("CARGO_PKG_VERSION"),
            std::fs::canonicalize(&cap).unwrap().display()
        );
        assert_eq!(ply::encode(&pts, &comment), p);
    }

    #[test]
    fn bad_rig_size_fails_before_writing() {
        let tmp = tempfile::tempdir().unwrap();
        write_plane_capture(tmp.path());
        let mut r = rig();
        r.camera.width = 50;
        std::fs::write(tmp.path().join(RIG_FILE), r.to_toml()).unwrap();
        let elsewhere = tempfile::tempdir().unwrap();
        let out = elsewhere.path().join("out");
        let e = crate::plan::reconstruct(tmp.path(), &out, Default::default(), &mut NoProgress)
            .unwrap_err()
            .to_string();
        assert!(e.contains("rig.toml") && e.contains("50x32") && e.contains("48x32"), "{e}");
        assert!(!out.exists());
    }
}

//! Fringe pattern generation: the images `fringe patterns` writes and the simulator displays.
//!
//! Frame `k` of `N` for frequency `f` (periods across the pattern extent `W`: the width for
//! vertical fringes, the height for horizontal ones) has, at pixel centre index `x` along the
//! phase axis,
//!
//! ```text
//! v = 255 * (0.5 + 0.5 * cos(2*pi*f*x/W + offset + shift*2*pi*k/N))
//! ```
//!
//! and the stored 8-bit value is `round(v)`. Two optional stages come before the rounding:
//!
//! * **gamma pre-compensation** `G`: `v' = 255 * (v/255)^(1/G)`, so that a projector whose light
//!   output is `(value/255)^G` shows the sinusoid;
//! * **bit depth** `b` (1–8): the value is quantised to `2^b` evenly spaced levels spanning 0–255
//!   (`round(round(v'/255 * (2^b-1)) * 255/(2^b-1))`). At `b = 1` plain rounding would destroy the
//!   sinusoid, so 1-bit patterns are **ordered-dithered** with an 8×8 Bayer matrix indexed by
//!   image column and row: a pixel is 255 when `v'/255 > (M[row%8][col%8] + 0.5)/64`, else 0.
//!   Blurred (defocused projector or camera), the local mean recovers the sinusoid.
//!
//! Images are always written as 8-bit grey PNGs, named `f{f}_s{k}.png`, with a `capture.toml`
//! listing them frequency-major, step-minor ([`crate::capture::CaptureSpec`]).
//!
//! Optionally ([`PatternSet::write_with_gray`]) the set also gets the Gray-code bit patterns of
//! one of its frequencies ([`crate::graycode`]): `gray_b{b}.png` and `gray_b{b}_inv.png`, MSB
//! first, 0 or 255 (gamma pre-compensation and bit-depth quantisation leave those two levels
//! unchanged, so they do not apply), listed in a `[gray]` table of `capture.toml`.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::capture::{CAPTURE_FILE, CaptureSpec, ImagesSpec, Orientation, PatternSpec};
use crate::graycode::GraySpec;
use crate::grid::Grid;

/// Largest pattern side accepted (pixels); far above any DMD.
pub const MAX_SIDE: u32 = 16384;
/// Largest number of phase steps accepted.
pub const MAX_STEPS: u32 = 64;

/// What can go wrong generating or writing patterns.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PatternError {
    /// The pattern width or height is out of range.
    #[error("pattern size {width}x{height} is out of range: width and height must be 1..={max}")]
    Size {
        /// Width asked for.
        width: u32,
        /// Height asked for.
        height: u32,
        /// Largest side ([`MAX_SIDE`]).
        max: u32,
    },
    /// The number of phase steps is out of range.
    #[error("steps must be 1..={max} (got {steps})")]
    Steps {
        /// Steps asked for.
        steps: u32,
        /// Most steps ([`MAX_STEPS`]).
        max: u32,
    },
    /// The set lists no frequency.
    #[error("at least one frequency is needed")]
    NoFrequency,
    /// A frequency of 0 periods.
    #[error("frequency 0 has no fringes: frequencies must be at least 1")]
    ZeroFrequency,
    /// A frequency whose period is shorter than 2 pixels.
    #[error(
        "frequency {frequency} is beyond the Nyquist limit of {limit} periods for a pattern \
         {axis} of {extent} pixels (a period needs at least 2 pixels)"
    )]
    BeyondNyquist {
        /// The frequency (periods across the pattern).
        frequency: u32,
        /// Most periods the axis holds (`extent / 2`).
        limit: u32,
        /// `"width"` or `"height"`: the phase axis.
        axis: &'static str,
        /// Pixels along the phase axis.
        extent: u32,
    },
    /// A frequency listed twice.
    #[error("frequency {frequency} is listed twice")]
    DuplicateFrequency {
        /// The frequency.
        frequency: u32,
    },
    /// The shift direction is neither 1 nor -1.
    #[error("shift must be 1 or -1 (got {shift})")]
    Shift {
        /// The shift given.
        shift: i8,
    },
    /// The phase offset is not finite.
    #[error("offset must be a finite number of radians (got {offset})")]
    Offset {
        /// The offset given.
        offset: f64,
    },
    /// The pre-compensation gamma is out of range.
    #[error("gamma must be between {min} and {max} (got {gamma})")]
    Gamma {
        /// The gamma given.
        gamma: f64,
        /// Smallest gamma.
        min: f64,
        /// Largest gamma.
        max: f64,
    },
    /// The bit depth is out of range.
    #[error("bit depth must be 1..={max} (got {depth})")]
    BitDepth {
        /// The depth given.
        depth: u8,
        /// Deepest (8).
        max: u8,
    },
    /// The Gray code's frequency is not one of the set's.
    #[error(
        "Gray-code frequency {frequency} is not one of the pattern frequencies {frequencies:?}"
    )]
    GrayFrequency {
        /// The Gray code's frequency.
        frequency: u32,
        /// The set's frequencies.
        frequencies: Vec<u32>,
    },
    /// The Gray code's bits cannot number the half periods, or exceed 16.
    #[error("Gray code of frequency {frequency} needs {min}..={max} bits (got {bits})")]
    GrayBits {
        /// The Gray code's frequency.
        frequency: u32,
        /// Its bits.
        bits: u32,
        /// Bits needed for `2 * frequency` half periods.
        min: u32,
        /// Most bits (16).
        max: u32,
    },
    /// The Gray code names a different number of files than it has frames.
    #[error("Gray code of {bits} bits needs {needed} file names (got {got})")]
    GrayFiles {
        /// Its bits.
        bits: u32,
        /// Frames (files needed).
        needed: usize,
        /// Files named.
        got: usize,
    },
    /// A file could not be written.
    #[error("{path}: cannot write: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The output folder is refused (another folder, not writable) or could not be put in
    /// place.
    #[error(transparent)]
    Output(#[from] crate::io::out_dir::OutputError),
    /// PNG encoding failed.
    #[error("{path}: cannot encode PNG: {source}")]
    Encode {
        /// The file.
        path: PathBuf,
        /// What the encoder said.
        source: image::ImageError,
    },
}

/// A set of phase-shifted fringe patterns.
#[derive(Debug, Clone, PartialEq)]
pub struct PatternSet {
    /// Pattern width, pixels (912 for the DLP4500).
    pub width: u32,
    /// Pattern height, pixels (1140 for the DLP4500).
    pub height: u32,
    /// Along which axis the phase varies.
    pub orientation: Orientation,
    /// Phase steps per frequency.
    pub steps: u32,
    /// Fringe periods across the extent, in capture order.
    pub frequencies: Vec<u32>,
    /// Sign of the phase shift (+1 or -1).
    pub shift: i8,
    /// Phase origin, radians.
    pub offset: f64,
    /// Projector gamma to pre-compensate (`None` or 1.0: none).
    pub gamma: Option<f64>,
    /// Bits per pixel of the displayed levels, 1–8 (1 is ordered-dithered).
    pub bit_depth: u8,
}

impl Default for PatternSet {
    /// The DLP4500's native 912×1140 with the paper's 73/64/56 four-step set.
    fn default() -> Self {
        Self {
            width: 912,
            height: 1140,
            orientation: Orientation::Vertical,
            steps: 4,
            frequencies: vec![73, 64, 56],
            shift: 1,
            offset: 0.0,
            gamma: None,
            bit_depth: 8,
        }
    }
}

impl PatternSet {
    /// The pattern set a capture description says was displayed (8-bit).
    pub fn from_spec(spec: &PatternSpec) -> Self {
        Self {
            width: spec.width,
            height: spec.height,
            orientation: spec.orientation,
            steps: spec.steps,
            frequencies: spec.frequencies.clone(),
            shift: spec.shift,
            offset: spec.offset,
            gamma: spec.gamma,
            bit_depth: 8,
        }
    }

    /// Checks every parameter; the error names the parameter and its limit.
    pub fn check(&self) -> Result<(), PatternError> {
        let (width, height) = (self.width, self.height);
        if !(1..=MAX_SIDE).contains(&width) || !(1..=MAX_SIDE).contains(&height) {
            return Err(PatternError::Size { width, height, max: MAX_SIDE });
        }
        if !(1..=MAX_STEPS).contains(&self.steps) {
            return Err(PatternError::Steps { steps: self.steps, max: MAX_STEPS });
        }
        if self.frequencies.is_empty() {
            return Err(PatternError::NoFrequency);
        }
        let extent = self.extent();
        let axis = match self.orientation {
            Orientation::Vertical => "width",
            Orientation::Horizontal => "height",
        };
        for (i, &f) in self.frequencies.iter().enumerate() {
            if f == 0 {
                return Err(PatternError::ZeroFrequency);
            }
            if 2 * u64::from(f) > u64::from(extent) {
                let limit = extent / 2;
                return Err(PatternError::BeyondNyquist { frequency: f, limit, axis, extent });
            }
            if self.frequencies[..i].contains(&f) {
                return Err(PatternError::DuplicateFrequency { frequency: f });
            }
        }
        if self.shift != 1 && self.shift != -1 {
            return Err(PatternError::Shift { shift: self.shift });
        }
        if !self.offset.is_finite() {
            return Err(PatternError::Offset { offset: self.offset });
        }
        let (min, max) = (0.1, 10.0);
        if let Some(gamma) = self.gamma
            && !(gamma.is_finite() && (min..=max).contains(&gamma))
        {
            return Err(PatternError::Gamma { gamma, min, max });
        }
        if !(1..=8).contains(&self.bit_depth) {
            return Err(PatternError::BitDepth { depth: self.bit_depth, max: 8 });
        }
        Ok(())
    }

    /// Pixels along the phase axis (`W` of the formula).
    pub fn extent(&self) -> u32 {
        self.orientation.extent(self.width, self.height)
    }

    /// Number of frames: frequencies × steps.
    pub fn frame_count(&self) -> usize {
        self.frequencies.len() * self.steps as usize
    }

    /// The `[pattern]` table describing this set.
    pub fn pattern_spec(&self) -> PatternSpec {
        PatternSpec {
            width: self.width,
            height: self.height,
            orientation: self.orientation,
            steps: self.steps,
            frequencies: self.frequencies.clone(),
            shift: self.shift,
            offset: self.offset,
            gamma: self.gamma.filter(|&g| g != 1.0),
        }
    }

    /// The capture description of the written set (files named `f{f}_s{k}.png`).
    pub fn capture_spec(&self) -> CaptureSpec {
        let files = self
            .frequencies
            .iter()
            .flat_map(|&f| (0..self.steps).map(move |k| CaptureSpec::default_file_name(f, k)))
            .collect();
        CaptureSpec { pattern: self.pattern_spec(), images: ImagesSpec { files }, gray: None }
    }

    /// The ideal (unrounded, uncompensated) value `255*(0.5+0.5cos(..))` at phase-axis
    /// coordinate `x` (pixel centres are integers; fractional `x` is allowed).
    pub fn ideal(&self, f: u32, k: u32, x: f64) -> f64 {
        let phase = 2.0 * PI * f64::from(f) * x / f64::from(self.extent())
            + self.offset
            + f64::from(self.shift) * 2.0 * PI * f64::from(k) / f64::from(self.steps);
        255.0 * (0.5 + 0.5 * phase.cos())
    }

    /// The stored 8-bit value for ideal value `v` at image column `col`, row `row`
    /// (gamma pre-compensation, then bit-depth quantisation or dithering).
    pub fn level(&self, v: f64, col: u32, row: u32) -> u8 {
        let mut v = v.clamp(0.0, 255.0);
        if let Some(g) = self.gamma.filter(|&g| g != 1.0) {
            v = 255.0 * (v / 255.0).powf(1.0 / g);
        }
        match self.bit_depth {
            8 => v.round() as u8,
            1 => {
                let t = (f64::from(fringe_dither::index(col as usize, row as usize)) + 0.5) / 64.0;
                if v / 255.0 > t { 255 } else { 0 }
            }
            b => {
                let levels = f64::from((1u32 << b) - 1);
                ((v / 255.0 * levels).round() * 255.0 / levels).round() as u8
            }
        }
    }

    /// Renders frame `k` of frequency `f` as a `width × height` grid.
    pub fn render(&self, f: u32, k: u32) -> Grid<u8> {
        let (w, h) = (self.width as usize, self.height as usize);
        let mut data = vec![0u8; w * h];
        let vertical = self.orientation == Orientation::Vertical;
        // The ideal value depends on one coordinate only: compute it once per position.
        let line: Vec<f64> = (0..self.extent()).map(|x| self.ideal(f, k, f64::from(x))).collect();
        data.par_chunks_mut(w).enumerate().for_each(|(row, out)| {
            for (col, o) in out.iter_mut().enumerate() {
                let v = if vertical { line[col] } else { line[row] };
                *o = self.level(v, col as u32, row as u32);
            }
        });
        Grid { width: w, height: h, data }
    }

    /// All frames, frequency-major, step-minor.
    pub fn render_all(&self) -> Vec<Grid<u8>> {
        self.frequencies
            .iter()
            .flat_map(|&f| (0..self.steps).map(move |k| (f, k)))
            .map(|(f, k)| self.render(f, k))
            .collect()
    }

    /// The `capture.toml` text, with a `[source]` table naming the generator and bit depth.
    pub fn capture_toml(&self) -> String {
        self.capture_toml_with_gray(None)
    }

    /// Writes the PNGs and `capture.toml` into `dir` (created if missing).
    ///
    /// Each file is written atomically; an old `capture.toml` is removed first and the new one
    /// is written last, so the folder never describes a half-written set.
    pub fn write(&self, dir: &Path) -> Result<CaptureSpec, PatternError> {
        self.write_with_gray(dir, None)
    }

    /// The Gray code numbering the half periods of `frequency`, one of the set's frequencies
    /// (`None`: the highest, whose absolute phase is the most precise and is what the decoder
    /// reports), with the conventional file names ([`GraySpec::new`]).
    pub fn gray_spec(&self, frequency: Option<u32>) -> Result<GraySpec, PatternError> {
        let f = match frequency {
            Some(f) => f,
            None => *self.frequencies.iter().max().ok_or(PatternError::NoFrequency)?,
        };
        let spec = GraySpec::new(f);
        self.check_gray(&spec)?;
        Ok(spec)
    }

    /// Checks that `gray` can be displayed with this set: its frequency is one of the set's,
    /// its bits (at most 16) can number the `2f` half periods, and it names a file per frame.
    pub fn check_gray(&self, gray: &GraySpec) -> Result<(), PatternError> {
        let frequency = gray.frequency;
        if !self.frequencies.contains(&frequency) {
            let frequencies = self.frequencies.clone();
            return Err(PatternError::GrayFrequency { frequency, frequencies });
        }
        let (min, max) = (GraySpec::bits_for(frequency), 16);
        if !(min..=max).contains(&gray.bits) {
            return Err(PatternError::GrayBits { frequency, bits: gray.bits, min, max });
        }
        let (needed, got) = (gray.frame_count(), gray.files.len());
        if got != needed {
            return Err(PatternError::GrayFiles { bits: gray.bits, needed, got });
        }
        Ok(())
    }

    /// Renders Gray-code frame `j` of `gray` (frame `2b`: bit `b`, MSB first; `2b + 1`: its
    /// inverse) at the set's size and orientation: 255 where the bit is lit, else 0.
    pub fn render_gray(&self, gray: &GraySpec, j: usize) -> Grid<u8> {
        let (b, inverse) = gray.frame(j);
        let data = gray.pattern(b, inverse, self.width, self.height, self.orientation);
        Grid { width: self.width as usize, height: self.height as usize, data }
    }

    /// The `capture.toml` text with a `[gray]` table when `gray` is given.
    pub fn capture_toml_with_gray(&self, gray: Option<&GraySpec>) -> String {
        let spec = CaptureSpec { gray: gray.cloned(), ..self.capture_spec() };
        format!(
            "{}\n[source]\ngenerator = \"fringe patterns\"\nbit_depth = {}\ndither = \"{}\"\n",
            spec.to_toml(),
            self.bit_depth,
            if self.bit_depth == 1 { "bayer8" } else { "none" }
        )
    }

    /// [`PatternSet::write`], plus the Gray-code frames of `gray` (checked with
    /// [`PatternSet::check_gray`]) and its `[gray]` table when given.
    pub fn write_with_gray(
        &self,
        dir: &Path,
        gray: Option<&GraySpec>,
    ) -> Result<CaptureSpec, PatternError> {
        self.check()?;
        if let Some(g) = gray {
            self.check_gray(g)?;
        }
        let io = |path: &Path| {
            let path = path.to_owned();
            move |source| PatternError::Io { path, source }
        };
        // Written as a whole: an existing folder must be a pattern folder (or empty), and is
        // replaced only when every file was written.
        crate::io::out_dir::check_output_dir(dir, &[], CAPTURE_FILE)?;
        let staged = crate::io::out_dir::StagedDir::new(dir)?;
        let dir = staged.path();
        let manifest = dir.join(CAPTURE_FILE);
        let spec = self.capture_spec();
        let jobs: Vec<(u32, u32, &String)> = self
            .frequencies
            .iter()
            .flat_map(|&f| (0..self.steps).map(move |k| (f, k)))
            .zip(&spec.images.files)
            .map(|((f, k), name)| (f, k, name))
            .collect();
        jobs.par_iter().try_for_each(|&(f, k, name)| {
            let path = dir.join(name);
            let png = encode_png(&self.render(f, k))
                .map_err(|source| PatternError::Encode { path: path.clone(), source })?;
            crate::io::atomic_write(&path, &png).map_err(io(&path))
        })?;
        if let Some(g) = gray {
            g.files.par_iter().enumerate().try_for_each(|(j, name)| {
                let path = dir.join(name);
                let png = encode_png(&self.render_gray(g, j))
                    .map_err(|source| PatternError::Encode { path: path.clone(), source })?;
                crate::io::atomic_write(&path, &png).map_err(io(&path))
            })?;
        }
        crate::io::atomic_write(&manifest, self.capture_toml_with_gray(gray).as_bytes())
            .map_err(io(&manifest))?;
        staged.commit()?;
        Ok(CaptureSpec { gray: gray.cloned(), ..spec })
    }
}

/// Encodes an 8-bit grey grid as PNG bytes.
pub fn encode_png(img: &Grid<u8>) -> Result<Vec<u8>, image::ImageError> {
    use image::ImageEncoder;
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out).write_image(
        &img.data,
        img.width as u32,
        img.height as u32,
        image::ExtendedColorType::L8,
    )?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pattern formula, restated independently of the implementation.
    fn formula(f: u32, k: u32, n: u32, x: u32, w: u32, offset: f64, shift: f64) -> u8 {
        let p = 2.0 * std::f64::consts::PI * f64::from(f) * f64::from(x) / f64::from(w)
            + offset
            + shift * 2.0 * std::f64::consts::PI * f64::from(k) / f64::from(n);
        (255.0 * (0.5 + 0.5 * p.cos())).round() as u8
    }

    #[test]
    fn default_set_matches_formula_byte_for_byte() {
        let set = PatternSet::default();
        set.check().unwrap();
        let frames = set.render_all();
        assert_eq!(frames.len(), 12);
        for (i, img) in frames.iter().enumerate() {
            let (f, k) = ([73, 64, 56][i / 4], (i % 4) as u32);
            assert_eq!((img.width, img.height), (912, 1140));
            for row in [0usize, 1, 577, 1139] {
                for x in 0..912u32 {
                    assert_eq!(*img.at(x as usize, row), formula(f, k, 4, x, 912, 0.0, 1.0));
                }
            }
        }
    }

    #[test]
    fn horizontal_offset_and_negative_shift_follow_formula() {
        let set = PatternSet {
            width: 64,
            height: 200,
            orientation: Orientation::Horizontal,
            steps: 3,
            frequencies: vec![16, 5],
            shift: -1,
            offset: 0.7,
            ..PatternSet::default()
        };
        set.check().unwrap();
        for &f in &[16, 5] {
            for k in 0..3 {
                let img = set.render(f, k);
                for y in 0..200u32 {
                    let want = formula(f, k, 3, y, 200, 0.7, -1.0);
                    assert!(img.row(y as usize).iter().all(|&v| v == want), "f{f} k{k} y{y}");
                }
            }
        }
    }

    #[test]
    fn gamma_and_bit_depth() {
        let base = PatternSet { width: 100, height: 4, frequencies: vec![3], ..Default::default() };
        let g = PatternSet { gamma: Some(2.2), ..base.clone() };
        let img = g.render(3, 1);
        for x in 0..100u32 {
            let v = base.ideal(3, 1, f64::from(x));
            let want = (255.0 * (v / 255.0).powf(1.0 / 2.2)).round() as u8;
            assert_eq!(*img.at(x as usize, 2), want);
        }
        let q = PatternSet { bit_depth: 2, ..base.clone() };
        let img = q.render(3, 0);
        assert!(img.data.iter().all(|v| [0, 85, 170, 255].contains(v)));
        let x = 10u32;
        let v = base.ideal(3, 0, f64::from(x)) / 255.0 * 3.0;
        assert_eq!(*img.at(x as usize, 0), (v.round() * 85.0) as u8);
    }

    #[test]
    fn one_bit_dither_keeps_local_mean() {
        let set = PatternSet {
            width: 912,
            height: 64,
            frequencies: vec![8],
            bit_depth: 1,
            ..Default::default()
        };
        let img = set.render(8, 0);
        assert!(img.data.iter().all(|&v| v == 0 || v == 255));
        // Over each 8×8 tile the lit fraction follows the sinusoid (each Bayer column holds 8 of
        // the 64 thresholds, so a slope across the tile costs a few percent).
        for tile in 0..(912 / 8) {
            let lit: usize = (0..8)
                .flat_map(|y| (0..8).map(move |x| (x, y)))
                .filter(|&(x, y)| *img.at(tile * 8 + x, y) == 255)
                .count();
            let mean: f64 =
                (0..8).map(|x| set.ideal(8, 0, (tile * 8 + x) as f64) / 255.0).sum::<f64>() / 8.0;
            assert!((lit as f64 / 64.0 - mean).abs() < 0.05, "tile {tile}");
        }
    }

    #[test]
    fn invalid_parameters_name_the_limit() {
        let err = |s: PatternSet| s.check().unwrap_err().to_string();
        let e = err(PatternSet { frequencies: vec![457], ..Default::default() });
        assert!(e.contains("457") && e.contains("Nyquist") && e.contains("456"), "{e}");
        let e = err(PatternSet {
            orientation: Orientation::Horizontal,
            frequencies: vec![571],
            ..Default::default()
        });
        assert!(e.contains("570") && e.contains("height"), "{e}");
        assert!(err(PatternSet { bit_depth: 9, ..Default::default() }).contains("1..=8"));
        assert!(
            err(PatternSet { frequencies: vec![8, 8], ..Default::default() }).contains("twice")
        );
        assert!(err(PatternSet { steps: 0, ..Default::default() }).contains("steps"));
        assert!(err(PatternSet { gamma: Some(-1.0), ..Default::default() }).contains("gamma"));
        assert!(err(PatternSet { width: 0, ..Default::default() }).contains("0x1140"));
        // The typed reasons carry the value and the limit.
        let check = |s: PatternSet| s.check().unwrap_err();
        let e = check(PatternSet { frequencies: vec![457], ..Default::default() });
        let want =
            PatternError::BeyondNyquist { frequency: 457, limit: 456, axis: "width", extent: 912 };
        assert_eq!(format!("{e:?}"), format!("{want:?}"));
        let e = check(PatternSet { steps: 65, ..Default::default() });
        assert!(matches!(e, PatternError::Steps { steps: 65, max: 64 }), "{e:?}");
        let e = check(PatternSet { shift: 2, ..Default::default() });
        assert!(matches!(e, PatternError::Shift { shift: 2 }), "{e:?}");
        let e = PatternSet::default().check_gray(&GraySpec { bits: 17, ..GraySpec::new(73) });
        let e = e.unwrap_err();
        assert!(
            matches!(e, PatternError::GrayBits { frequency: 73, bits: 17, max: 16, .. }),
            "{e:?}"
        );
    }

    #[test]
    fn written_folder_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let set = PatternSet {
            width: 96,
            height: 40,
            frequencies: vec![7, 6],
            steps: 3,
            ..Default::default()
        };
        let spec = set.write(dir.path()).unwrap();
        let back = CaptureSpec::load(dir.path()).unwrap();
        assert_eq!(spec, back);
        assert_eq!(back.images.files[4], "f6_s1.png");
        let img = image::open(dir.path().join("f6_s1.png")).unwrap().to_luma8();
        assert_eq!(img.as_raw(), &set.render(6, 1).data);
        let text = std::fs::read_to_string(dir.path().join("capture.toml")).unwrap();
        assert!(text.contains("[source]") && text.contains("bit_depth = 8"), "{text}");
    }
}

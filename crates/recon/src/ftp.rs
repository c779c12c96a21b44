//! Fourier transform profilometry (paper §2.2.1): the wrapped phase of a single fringe frame.
//!
//! The frame `I = A + B cos(2π f₀·x + φ)` (eq. 3) is, in the frequency domain (eq. 7), a zero
//! order `a(u, v)` at DC and two first-order lobes `c(u − f₀, v)` and `c*(u + f₀, v)`. We
//!
//! 1. subtract the mean (and, if given, a π-shifted second frame or a background frame, which
//!    cancels the zero order almost completely) and zero the masked pixels; then extend the frame
//!    by mirroring: an even reflection about each border (pixel `−1` repeats pixel `0`) fills a
//!    margin of at least [`FtpParams::margin`] of the width and of the height on each side, and
//!    only the margin is apodised (`sin²` from 1 next to the frame to almost 0 at its outer edge),
//!    so the transform's periodic continuation has no step anywhere — a step spreads a line of
//!    leakage across the whole spectrum, through the lobe — while every pixel of the frame keeps
//!    the weight 1. The padded lengths are the next ones whose prime factors are 2, 3, 5 and 7
//!    only (fast FFTs); the margins take the rest, split evenly;
//! 2. take the 2-D FFT — a real-to-complex FFT of every row (`realfft`), which gives only the
//!    half-plane `u ≥ 0`: it holds one lobe of each conjugate pair; then column FFTs, but only
//!    for the band of columns around the lobe;
//! 3. find the +1 order lobe automatically: the peak of the row power spectrum away from DC, then
//!    the 2-D peak inside the band, refined to sub-bin precision by a parabola through the
//!    log-magnitudes (exact for a Gaussian lobe);
//! 4. multiply by a window (rectangular, Hann, Gaussian or Tukey, elliptical) sized by default
//!    from the lobe's measured extent: along `u` out to the valley between the lobe and the zero
//!    order, along `v` as far as the lobe's power stays clearly above the noise floor
//!    ([`Ftp::run`]'s `lobe_extent`). The default flat-top Tukey window passes the measured lobe
//!    unweighted: on the smooth simulated demo relief (2448×2048, σ = 2, 73 periods) this gives
//!    about 0.009 rad RMS over the inner 90% (0.13 rad over the outer 5% of each side), where a
//!    Hann window of radius `|c|` without apodisation gave 0.03–0.05 rad;
//! 5. inverse-transform (band columns, then full rows) to the analytic signal
//!    `g = (B/2)·exp(i(2π f₀·x + φ))`, crop the frame out of the padded rows and take
//!    `atan2(Im g, Re g)` (eq. 8): no pixel is blanked and nothing is divided by a taper.
//!
//! Window centres and radii, given or reported ([`WindowInfo`]), are in bins of a transform of
//! the frame's own size (cycles per frame width and height), whatever the padded size is; the
//! padded size is reported in [`FtpResult::transform`].
//!
//! Mirroring keeps the fringes continuous across the top and bottom borders of vertical
//! fringes, but across the left and right borders the reflection reverses the carrier: the
//! margin's `+1` lobe carries the conjugate object phase. Within about one impulse response of
//! the window (`W / rx` pixels) of those borders the analytic signal blends the two, which pulls
//! the phase towards the real axis: the error is at most π/2 at the border pixel itself and
//! decays inwards, so no order is lost (`tests/tests/ftp_accuracy.rs` bounds it on the
//! simulator's truth).
//!
//! The wrapped phase is returned **with the carrier kept** by default, so it is the wrapped
//! projector phase `Φ` (mod 2π) like a phase-shifting decode; with
//! [`FtpParams::remove_carrier`] the fitted linear carrier `2π(u_c x / W + v_c y / H)` is
//! subtracted and the result is the paper's object phase `φ(x, y)`.
//!
//! The lobe that is kept is the one whose phase increases with the camera `x` (vertical fringes):
//! a camera and projector side by side see the pattern without mirror, so this is `+Φ`.
//! Horizontal fringes are handled by transposing the frame.
//!
//! # Implementation
//!
//! [`Ftp::run`] makes five passes, each parallel over rows or columns, with its inner loops
//! compiled for AVX2 or AVX-512 when the CPU has them (chosen at run time, like
//! [`crate::decode`]):
//!
//! 1. the statistics of the valid pixels, over fixed bands of rows;
//! 2. the forward real-to-complex row FFTs of the padded frame, each task converting its rows
//!    (mean, mask, second frame, mirrored and tapered margins), transforming them and adding
//!    their power to the lobe-detection profile;
//! 3. lobe detection (a few columns);
//! 4. the band's column FFTs, window and inverse column FFTs, in blocks of adjacent columns
//!    gathered one cache line per row;
//! 5. the inverse row FFTs of the frame's rows only (not the margin's), each followed at once by
//!    `atan2` and the modulation of its cropped row, so that the complex analytic signal is never
//!    stored.
//!
//! The half spectrum of the padded frame (`PH·(PW/2+1)` values of each part) is kept in the two
//! output buffers until pass 5 overwrites them. With the default margin it fits in them
//! (`PH·(PW/2+1) ≤ W·H` while the padded area is below about twice the frame's): nothing
//! frame-sized is allocated besides the outputs. A wider margin grows the output buffers to the
//! half spectrum's size for the run, and they are shrunk back before they are returned. Every sum
//! is taken in a fixed order, so the result does not depend on the number of threads.

use std::f32::consts::PI;
use std::sync::Arc;

use rayon::prelude::*;
use realfft::{RealFftPlanner, RealToComplex};
use rustfft::num_complex::Complex32;
use rustfft::{Fft, FftPlanner};

use crate::decode::SimdPath;
use crate::fastmath::atan2;
use crate::grid::Grid;

/// Shape of the band-pass window around the +1 order lobe.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum WindowShape {
    /// 1 inside the ellipse, 0 outside.
    Rectangular,
    /// Raised cosine `½(1 + cos πρ)` for normalised radius `ρ < 1`.
    Hann,
    /// `exp(−2ρ²)` (a Gaussian whose σ is half the radius), truncated at `ρ = 1`.
    Gaussian,
    /// Flat top: 1 for `ρ ≤ ¾`, then a raised-cosine edge to 0 at `ρ = 1` (a Tukey window).
    /// With the automatic size it passes the whole measured lobe unweighted. The default.
    #[default]
    Tukey,
}

impl WindowShape {
    /// The name used on the command line and in `reconstruction.json`.
    pub fn name(self) -> &'static str {
        match self {
            WindowShape::Rectangular => "rectangular",
            WindowShape::Hann => "hann",
            WindowShape::Gaussian => "gaussian",
            WindowShape::Tukey => "tukey",
        }
    }

    /// The normalised radius out to which the weight stays near its peak (1 for the flat
    /// window, the flat top's ¾ for Tukey, ½ for Hann and Gaussian, where they weigh ½ and 0.6):
    /// the automatic window puts the measured edge of the lobe there.
    pub fn pass_fraction(self) -> f32 {
        match self {
            WindowShape::Rectangular => 1.0,
            WindowShape::Tukey => TUKEY_FLAT,
            WindowShape::Hann | WindowShape::Gaussian => 0.5,
        }
    }

    /// Automatic window radius as a fraction of the lobe's distance to DC.
    ///
    /// A Hann window of radius `|c|` weighs DC and the second harmonic (at `2|c|`) by exactly
    /// zero while passing most of a broad lobe; a flat window must stop well short of the zero
    /// order (0.6); the truncated Gaussian sits between (0.85). Chosen on the simulated demo
    /// relief, whose strongly modulated lobe needs a wide pass band.
    pub fn auto_radius_fraction(self) -> f32 {
        match self {
            WindowShape::Rectangular => 0.6,
            WindowShape::Hann => 1.0,
            WindowShape::Gaussian => 0.85,
            WindowShape::Tukey => 0.8,
        }
    }

    /// Weight at normalised elliptical radius `rho` (0 at centre, 1 at the edge).
    pub fn weight(self, rho: f32) -> f32 {
        if rho >= 1.0 {
            return 0.0;
        }
        match self {
            WindowShape::Rectangular => 1.0,
            WindowShape::Hann => 0.5 * (1.0 + (PI * rho).cos()),
            WindowShape::Gaussian => (-2.0 * rho * rho).exp(),
            WindowShape::Tukey if rho <= TUKEY_FLAT => 1.0,
            WindowShape::Tukey => {
                0.5 * (1.0 + (PI * (rho - TUKEY_FLAT) / (1.0 - TUKEY_FLAT)).cos())
            }
        }
    }
}

/// Normalised radius where the [`WindowShape::Tukey`] window's flat top ends.
const TUKEY_FLAT: f32 = 0.75;

impl std::str::FromStr for WindowShape {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "rectangular" | "rect" => Ok(WindowShape::Rectangular),
            "hann" => Ok(WindowShape::Hann),
            "gaussian" => Ok(WindowShape::Gaussian),
            "tukey" => Ok(WindowShape::Tukey),
            other => Err(format!(
                "window must be 'rectangular', 'hann', 'gaussian' or 'tukey', not '{other}'"
            )),
        }
    }
}

/// How a second frame cancels the zero order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum ZeroOrder {
    /// The second frame is the same pattern shifted by π: `I − I_π = 2B cos(…)`.
    #[cfg_attr(feature = "clap", value(name = "pi"))]
    PiShifted,
    /// The second frame is the background `A` (uniform illumination at mean level).
    Background,
}

/// Parameters of [`Ftp::run`].
#[derive(Debug, Clone, PartialEq)]
pub struct FtpParams {
    /// Window shape.
    pub window: WindowShape,
    /// Lobe centre `(u, v)` in bins of a transform of the frame's size (cycles per frame width
    /// and height; `u` along x, `v` along y, signed); `None`: detected.
    pub center: Option<[f32; 2]>,
    /// Window semi-axes `(rx, ry)` in the same bins; `None`: from the lobe's measured extent
    /// ([`Ftp::run`], step 4).
    pub radius: Option<[f32; 2]>,
    /// The mirrored margin: at least this fraction of the width and of the height is added on
    /// each side by reflecting the frame about its borders, and only the margin is tapered to
    /// zero (`sin²`), so that the periodic continuation of the padded frame has no step to leak
    /// into the lobe while every pixel of the frame keeps the weight 1. 0 transforms the frame
    /// itself at its own size; at most 0.25.
    pub margin: f32,
    /// Subtract the fitted linear carrier from the wrapped phase.
    pub remove_carrier: bool,
    /// Also compute the log-magnitude spectrum for display: of the frame at its own size (so its
    /// bins are those of [`WindowInfo`]), its outer [`FtpParams::margin`] tapered; costs a full
    /// 2-D FFT.
    pub spectrum: bool,
    /// Minimum ratio of the lobe peak power to the median power of the half-plane for the lobe
    /// to count as detected.
    pub min_peak_ratio: f32,
}

impl Default for FtpParams {
    fn default() -> Self {
        Self {
            window: WindowShape::Tukey,
            center: None,
            radius: None,
            margin: DEFAULT_MARGIN,
            remove_carrier: false,
            spectrum: false,
            min_peak_ratio: 50.0,
        }
    }
}

/// Default [`FtpParams::margin`]: 5% of each side.
pub const DEFAULT_MARGIN: f32 = 0.05;

/// Largest [`FtpParams::margin`].
pub const MAX_MARGIN: f32 = 0.25;

/// How far above the spectrum's noise floor (its median power) the lobe's power profile along
/// `v` must stay to count as lobe, dB.
const LOBE_EDGE_DB: f64 = 10.0;

/// The filter window actually used (as written to `reconstruction.json`), in bins of a
/// transform of the frame's own size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowInfo {
    /// Shape.
    pub shape: WindowShape,
    /// Lobe centre `(u, v)` in bins of the fft-shifted spectrum relative to DC (signed).
    pub center: [f32; 2],
    /// Semi-axes `(rx, ry)` in bins.
    pub radius: [f32; 2],
}

/// Result of FTP on one frame.
#[derive(Debug, Clone)]
pub struct FtpResult {
    /// Wrapped phase in `(−π, π]`, NaN where masked.
    pub wrapped: Grid<f32>,
    /// Modulation `B = 2|g|`, grey levels (0 where masked).
    pub modulation: Grid<f32>,
    /// The window used.
    pub window: WindowInfo,
    /// Carrier in cycles per pixel `(x, y)`.
    pub carrier: [f32; 2],
    /// Ratio of the lobe peak power to the median power of the half-plane.
    pub peak_ratio: f32,
    /// `log10(1 + |G|)` of the fft-shifted spectrum (DC at `(W/2, H/2)`), if asked for.
    pub spectrum: Option<Grid<f32>>,
    /// Width and height of the transform: the frame and its mirrored margins.
    pub transform: [usize; 2],
    /// Warnings about the input (saturation…), each a full sentence.
    pub warnings: Vec<String>,
}

/// What makes FTP impossible on a frame.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FtpError {
    /// An input does not hold one value per pixel of the plan's frame size.
    #[error("FTP: {what} has {len} values, the plan is {width}x{height} = {}", width * height)]
    Shape {
        /// `frame`, `mask` or `second frame`.
        what: &'static str,
        /// Values it holds.
        len: usize,
        /// The plan's width.
        width: usize,
        /// The plan's height.
        height: usize,
    },
    /// The frame is smaller than 8×8.
    #[error("FTP: frame {width}x{height} is too small (need 8x8)")]
    TooSmall {
        /// Frame width.
        width: usize,
        /// Frame height.
        height: usize,
    },
    /// The frame carries no fringes (constant, or nothing valid).
    #[error(
        "FTP: the frame is blank: standard deviation {std:.3} grey levels over {valid} valid pixels (need > 0.5 over at least 64)"
    )]
    Blank {
        /// Standard deviation of the valid pixels.
        std: f32,
        /// Valid pixels.
        valid: usize,
    },
    /// No first-order lobe stands out of the spectrum.
    #[error(
        "FTP: no first-order lobe detected: peak/median spectral power {ratio:.1} < {limit:.1} (are there fringes in the frame?)"
    )]
    NoLobe {
        /// Measured ratio.
        ratio: f32,
        /// Required ratio.
        limit: f32,
    },
    /// The margin is out of range.
    #[error("FTP: margin {margin} must be between 0 and {MAX_MARGIN} of each side")]
    Margin {
        /// The margin asked for.
        margin: f32,
    },
    /// The window centre is outside the half-plane of the spectrum.
    #[error(
        "FTP: window centre ({}, {}) must have 0 < u < {} and |v| < {}",
        center[0], center[1], limit[0], limit[1]
    )]
    Center {
        /// The centre asked for, bins.
        center: [f32; 2],
        /// The bounds of `u` and `|v|`.
        limit: [usize; 2],
    },
    /// A window semi-axis is not positive.
    #[error("FTP: window radius ({}, {}) must be positive", radius[0], radius[1])]
    Radius {
        /// The semi-axes asked for, bins.
        radius: [f32; 2],
    },
}

/// An FTP plan for one frame size: FFT plans and scratch sizes, reusable across frames.
pub struct Ftp {
    width: usize,
    height: usize,
    /// The plans for the default margin ([`DEFAULT_MARGIN`]); another margin is planned per run.
    plans: Plans,
    /// The compiled version of the vectorised kernels that this CPU runs.
    simd: SimdPath,
}

/// The padded frame: the frame and its mirrored margins.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Geometry {
    /// Frame width and height.
    w: usize,
    h: usize,
    /// Padded (transform) width and height.
    pw: usize,
    ph: usize,
    /// Margin columns left of the frame and rows above it.
    left: usize,
    top: usize,
}

impl Geometry {
    /// The padding of a `w × h` frame for a margin of `fraction` of each side.
    fn new(w: usize, h: usize, fraction: f32) -> Self {
        let ((pw, left), (ph, top)) = (padded(w, fraction), padded(h, fraction));
        Self { w, h, pw, ph, left, top }
    }

    /// Bins of the padded transform per bin of a frame-sized one, along `u` and `v`.
    fn scale(&self) -> [f32; 2] {
        [self.pw as f32 / self.w as f32, self.ph as f32 / self.h as f32]
    }
}

/// `(padded length, margin before)` of `n` samples with margins of at least `fraction · n` on
/// each side: the next length whose prime factors are 2, 3, 5 and 7 only, since the FFTs of such
/// lengths are the fast ones; the extra samples are split evenly between the two margins.
fn padded(n: usize, fraction: f32) -> (usize, usize) {
    if !(fraction > 0.0) || n == 0 {
        return (n, 0);
    }
    let m = ((fraction * n as f32).ceil() as usize).max(1);
    let p = (n + 2 * m..).find(|&k| is_7_smooth(k)).expect("powers of two are 7-smooth");
    (p, (p - n) / 2)
}

/// Whether `k > 0` has no prime factor above 7.
fn is_7_smooth(mut k: usize) -> bool {
    if k == 0 {
        return false;
    }
    for p in [2, 3, 5, 7] {
        while k.is_multiple_of(p) {
            k /= p;
        }
    }
    k == 1
}

/// Index of the frame sample that position `i` (signed, relative to the frame's first sample)
/// of the even extension of `n` samples reads: `…, 1, 0, | 0, 1, …, n−1, | n−1, n−2, …`.
fn reflect(i: isize, n: usize) -> usize {
    let period = 2 * n as isize;
    let m = i.rem_euclid(period) as usize;
    if m < n { m } else { 2 * n - 1 - m }
}

/// FFT plans and margin tables of one [`Geometry`].
struct Plans {
    geom: Geometry,
    /// Real-to-complex forward row transform: `PW/2 + 1` bins.
    row_fwd: Arc<dyn RealToComplex<f32>>,
    row_inv: Arc<dyn Fft<f32>>,
    col_fwd: Arc<dyn Fft<f32>>,
    col_inv: Arc<dyn Fft<f32>>,
    /// The frame column each column of the padded frame reads.
    src_x: Vec<usize>,
    /// Margin weights along x (`PW`) and along y (`PH`): 1 over the frame.
    tx: Vec<f32>,
    ty: Vec<f32>,
}

impl Plans {
    fn new(geom: Geometry) -> Self {
        let mut planner = FftPlanner::<f32>::new();
        let mut real = RealFftPlanner::<f32>::new();
        let g = geom;
        Self {
            geom,
            row_fwd: real.plan_fft_forward(g.pw.max(1)),
            row_inv: planner.plan_fft_inverse(g.pw.max(1)),
            col_fwd: planner.plan_fft_forward(g.ph.max(1)),
            col_inv: planner.plan_fft_inverse(g.ph.max(1)),
            src_x: (0..g.pw).map(|i| reflect(i as isize - g.left as isize, g.w.max(1))).collect(),
            tx: margin_taper(g.pw, g.left, g.w),
            ty: margin_taper(g.ph, g.top, g.h),
        }
    }
}

/// Weights of the `p` samples of a padded line holding `n` frame samples after `before` margin
/// samples: 1 over the frame; over each margin `sin²(π/2 · (d + ½)/m)`, where `d` counts the
/// margin's `m` samples from its outer end — almost 1 next to the frame, almost 0 at the ends of
/// the line, which the transform's periodic continuation joins.
fn margin_taper(p: usize, before: usize, n: usize) -> Vec<f32> {
    let after = p - before - n;
    let ramp = |d: usize, m: usize| (0.5 * PI * (d as f32 + 0.5) / m as f32).sin().powi(2);
    (0..p)
        .map(|i| match i {
            i if i < before => ramp(i, before),
            i if i >= before + n => ramp(p - 1 - i, after),
            _ => 1.0,
        })
        .collect()
}

impl std::fmt::Debug for Ftp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Ftp").field("width", &self.width).field("height", &self.height).finish()
    }
}

/// Wraps an angle to `(−π, π]`.
#[inline(always)]
pub fn wrap(a: f32) -> f32 {
    let two_pi = 2.0 * PI;
    a - two_pi * ((a + PI) / two_pi).floor()
}

impl Ftp {
    /// Plans FTP for `width × height` frames (with the default margin).
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            plans: Plans::new(Geometry::new(width, height, DEFAULT_MARGIN)),
            simd: SimdPath::detect(),
        }
    }

    /// Width and height of the transform for a margin of `margin` (see [`FtpParams::margin`]):
    /// the frame's size plus the mirrored margins, rounded up to lengths with small prime
    /// factors.
    pub fn transform_size(&self, margin: f32) -> [usize; 2] {
        let g = Geometry::new(self.width, self.height, margin);
        [g.pw, g.ph]
    }

    /// Frame width this plan is for.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Frame height this plan is for.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Runs FTP on `frame` (grey levels, row-major `width × height`).
    ///
    /// `mask` (true = valid) excludes pixels; `second` cancels the zero order; `saturation` is
    /// the grey level counted as saturated (255 for 8-bit) for the saturation warning.
    pub fn run(
        &self,
        frame: &[f32],
        mask: Option<&[bool]>,
        second: Option<(&[f32], ZeroOrder)>,
        saturation: f32,
        params: &FtpParams,
    ) -> Result<FtpResult, FtpError> {
        let (w, h) = (self.width, self.height);
        let n = w * h;
        self.check_shape(frame, mask, second)?;
        let mut warnings = Vec::new();
        let scale_second = match second {
            Some((_, ZeroOrder::PiShifted)) => 0.5,
            _ => 1.0,
        };
        let second = second.map(|(s, _)| (s, scale_second));
        let (count, offset) = self.zero_order(frame, mask, second, saturation, &mut warnings)?;
        if !(0.0..=MAX_MARGIN).contains(&params.margin) {
            return Err(FtpError::Margin { margin: params.margin });
        }
        let geom = Geometry::new(w, h, params.margin);
        let other;
        let p = if geom == self.plans.geom {
            &self.plans
        } else {
            other = Plans::new(geom);
            &other
        };
        let (pw, ph) = (geom.pw, geom.ph);
        let input = Input { frame, mask, second, offset, width: w };

        // The outputs, which first hold the half spectrum of the padded frame (real parts in
        // `wrapped`, imaginary parts in `modulation`; `PH·(PW/2+1)` values each, within `W·H`
        // for the default margin) until the last pass overwrites it.
        let hw = pw / 2 + 1;
        let spectrum_len = ph * hw;
        let mut wrapped = vec![0f32; n.max(spectrum_len)];
        let mut modulation = vec![0f32; n.max(spectrum_len)];
        let profile = self.rows_forward(p, &input, &mut wrapped, &mut modulation);
        let (re, im) = (&wrapped[..spectrum_len], &modulation[..spectrum_len]);
        let (center, radius, peak_ratio) = self.window(p, re, im, &profile, params)?;
        let padded_window = WindowInfo { shape: params.window, center, radius };

        // Band of columns the window touches.
        let u_lo = ((center[0] - radius[0]).floor().max(0.0)) as usize;
        let u_hi = ((center[0] + radius[0]).ceil() as usize).min(hw - 1);
        let band = self.filter_band(p, re, im, u_lo, u_hi, &padded_window);
        let spectrum = params.spectrum.then(|| self.display_spectrum(&input, params.margin));
        let pass = InversePass {
            band: &band,
            cols: [u_lo, u_hi],
            carrier: [center[0] / pw as f32, center[1] / ph as f32],
            remove_carrier: params.remove_carrier,
            all_valid: count == n,
        };
        self.rows_inverse(p, &input, &pass, &mut wrapped[..n], &mut modulation[..n]);
        for v in [&mut wrapped, &mut modulation] {
            v.truncate(n);
            v.shrink_to_fit();
        }
        let scale = geom.scale();
        let window = WindowInfo {
            shape: params.window,
            center: [center[0] / scale[0], center[1] / scale[1]],
            radius: [radius[0] / scale[0], radius[1] / scale[1]],
        };
        Ok(FtpResult {
            wrapped: Grid::from_vec(w, h, wrapped).expect("size"),
            modulation: Grid::from_vec(w, h, modulation).expect("size"),
            window,
            carrier: pass.carrier,
            peak_ratio,
            spectrum,
            transform: [pw, ph],
            warnings,
        })
    }

    /// Checks that `frame`, `mask` and `second` are all of this plan's size, at least 8×8.
    fn check_shape(
        &self,
        frame: &[f32],
        mask: Option<&[bool]>,
        second: Option<(&[f32], ZeroOrder)>,
    ) -> Result<(), FtpError> {
        let (w, h) = (self.width, self.height);
        let n = w * h;
        let lens = [
            ("frame", Some(frame.len())),
            ("mask", mask.map(<[bool]>::len)),
            ("second frame", second.map(|(s, _)| s.len())),
        ];
        for (what, len) in lens {
            if let Some(len) = len.filter(|&l| l != n) {
                return Err(FtpError::Shape { what, len, width: w, height: h });
            }
        }
        if w < 8 || h < 8 {
            return Err(FtpError::TooSmall { width: w, height: h });
        }
        Ok(())
    }

    /// The valid pixel count and the zero-order offset (the mean of the frame, or of the scaled
    /// difference with `second`); fails on a blank frame, warns when many pixels saturate.
    fn zero_order(
        &self,
        frame: &[f32],
        mask: Option<&[bool]>,
        second: Option<(&[f32], f32)>,
        saturation: f32,
        warnings: &mut Vec<String>,
    ) -> Result<(usize, f32), FtpError> {
        let stats = self.stats(frame, mask, second, saturation);
        let count = stats.count;
        let mean = if count > 0 { stats.sum / count as f64 } else { 0.0 };
        let std =
            if count > 0 { (stats.sum2 / count as f64 - mean * mean).max(0.0).sqrt() } else { 0.0 };
        if count < 64 || std <= 0.5 {
            return Err(FtpError::Blank { std: std as f32, valid: count });
        }
        if stats.saturated > 0 {
            let frac = stats.saturated as f64 / count as f64;
            if frac > 0.001 {
                warnings.push(format!(
                    "{:.2}% of valid pixels are saturated (>= {saturation}); their fringes are clipped",
                    100.0 * frac
                ));
            }
        }
        let offset = match second {
            Some(_) => (stats.sum_diff / count as f64) as f32,
            None => mean as f32,
        };
        Ok((count, offset))
    }

    /// The filter window in padded bins, `(centre, radius, peak ratio)`: the caller's centre and
    /// radius when given (checked), else the detected lobe (the peak of the row power `profile`
    /// away from DC) and its extent.
    fn window(
        &self,
        p: &Plans,
        re: &[f32],
        im: &[f32],
        profile: &[f64],
        params: &FtpParams,
    ) -> Result<([f32; 2], [f32; 2], f32), FtpError> {
        let (w, h) = (self.width, self.height);
        let scale = p.geom.scale();
        let (center, peak_ratio) = match params.center {
            Some(c) => {
                if !(c[0] > 0.0 && c[0] < (w / 2 + 1) as f32 && c[1].abs() < h as f32 / 2.0) {
                    return Err(FtpError::Center { center: c, limit: [w / 2 + 1, h / 2] });
                }
                ([c[0] * scale[0], c[1] * scale[1]], f32::INFINITY)
            }
            None => self.detect(p, re, im, profile, params.min_peak_ratio)?,
        };
        let radius = match params.radius {
            Some(r) => {
                if !(r[0] > 0.0 && r[1] > 0.0 && r[0].is_finite() && r[1].is_finite()) {
                    return Err(FtpError::Radius { radius: r });
                }
                [r[0] * scale[0], r[1] * scale[1]]
            }
            None => self.lobe_extent(p, re, im, profile, center, params.window),
        };
        Ok((center, radius, peak_ratio))
    }

    /// The last pass: inverse row FFTs of the filtered `pass.band`, then the phase and
    /// modulation of each frame row (the padded row cropped) into `wrapped` and `modulation`.
    fn rows_inverse(
        &self,
        p: &Plans,
        input: &Input<'_>,
        pass: &InversePass<'_>,
        wrapped: &mut [f32],
        modulation: &mut [f32],
    ) {
        let (w, pw, ph) = (input.width, p.geom.pw, p.geom.ph);
        let [u_lo, u_hi] = pass.cols;
        let carrier = pass.carrier;
        let norm = 2.0 / ((pw * ph) as f32);
        let scratch_len = p.row_inv.get_inplace_scratch_len();
        let zero = Complex32::new(0.0, 0.0);
        let (left, top) = (p.geom.left, p.geom.top);
        wrapped.par_chunks_mut(w).zip(modulation.par_chunks_mut(w)).enumerate().for_each_init(
            || (vec![zero; pw], vec![zero; scratch_len]),
            |(g, scratch), (y, (ph_row, md))| {
                // Only the band is non-zero in this row's spectrum.
                g.fill(zero);
                for (b, dst) in g[u_lo..=u_hi].chunks_mut(BAND_LANES).enumerate() {
                    let src = (b * ph + top + y) * BAND_LANES;
                    dst.copy_from_slice(&pass.band[src..src + dst.len()]);
                }
                p.row_inv.process_with_scratch(g, scratch);
                let cy = 2.0 * PI * carrier[1] * y as f32;
                let rows = y * w..(y + 1) * w;
                // Pixels to blank: none when every pixel counted as valid.
                let check = (!pass.all_valid)
                    .then(|| (&input.frame[rows.clone()], input.mask.map(|m| &m[rows])));
                phase_row(
                    self.simd,
                    &g[left..left + w],
                    check,
                    norm,
                    pass.remove_carrier.then_some([2.0 * PI * carrier[0], cy]),
                    ph_row,
                    md,
                );
            },
        );
    }

    /// Statistics of the valid pixels, in parallel over fixed bands of rows and summed in band
    /// order, so the result does not depend on the number of threads.
    fn stats(
        &self,
        frame: &[f32],
        mask: Option<&[bool]>,
        second: Option<(&[f32], f32)>,
        saturation: f32,
    ) -> Stats {
        let w = self.width;
        let bands: Vec<Stats> = (0..self.height.div_ceil(STATS_ROWS))
            .into_par_iter()
            .map_init(
                || ColumnSums::new(w),
                |sums, b| {
                    let r = b * STATS_ROWS * w..((b + 1) * STATS_ROWS).min(self.height) * w;
                    let m = mask.map(|m| &m[r.clone()]);
                    let s = second.map(|(s, k)| (&s[r.clone()], k));
                    stats_kernel(self.simd, &frame[r], m, s, saturation, sums)
                },
            )
            .collect();
        bands.into_iter().fold(Stats::default(), Stats::merge)
    }

    /// Real-to-complex row FFTs of the padded `input`: writes the half spectrum
    /// `u = 0..=PW/2` of every padded row into `re` and `im` (real and imaginary parts,
    /// row-major `PH × (PW/2+1)`) and returns the power profile `Σ_y |F(u, y)|²` for lobe
    /// detection.
    ///
    /// Each task converts, transforms and unpacks [`ROW_GROUP`] rows in its own buffers
    /// ([`forward_rows`]), and the groups' profiles are summed in order (independent of the
    /// thread count).
    fn rows_forward(
        &self,
        p: &Plans,
        input: &Input<'_>,
        re: &mut [f32],
        im: &mut [f32],
    ) -> Vec<f64> {
        let (pw, ph) = (p.geom.pw, p.geom.ph);
        let hw = pw / 2 + 1;
        let scratch_len = p.row_fwd.get_scratch_len();
        let group = ROW_GROUP * hw;
        let profiles: Vec<Vec<f64>> = re[..ph * hw]
            .par_chunks_mut(group)
            .zip(im[..ph * hw].par_chunks_mut(group))
            .enumerate()
            .map_init(
                || RowScratch::new(input.width, pw, scratch_len),
                |s, (g, (re, im))| {
                    let mut profile = vec![0f64; hw];
                    forward_rows(self.simd, p, input, g * ROW_GROUP, re, im, s, &mut profile);
                    profile
                },
            )
            .collect();
        let mut profile = vec![0f64; hw];
        for p in profiles {
            for (a, b) in profile.iter_mut().zip(p) {
                *a += b;
            }
        }
        profile
    }

    /// Finds the +1 order lobe from the row power `profile` and the half spectrum `re`, `im`:
    /// `(centre, peak ratio)`.
    fn detect(
        &self,
        p: &Plans,
        re: &[f32],
        im: &[f32],
        profile: &[f64],
        min_ratio: f32,
    ) -> Result<([f32; 2], f32), FtpError> {
        let (w, h) = (p.geom.pw, p.geom.ph);
        let hw = w / 2 + 1;
        // Skip the zero order: start after the profile stops falling from DC (at least 2 bins).
        let mut u_min = 2usize;
        while u_min + 1 < hw && profile[u_min + 1] < profile[u_min] {
            u_min += 1;
        }
        if u_min + 1 >= hw {
            return Err(FtpError::NoLobe { ratio: 0.0, limit: min_ratio });
        }
        let (u0, _) = profile[u_min..]
            .iter()
            .enumerate()
            .fold((u_min, f64::MIN), |b, (i, &p)| if p > b.1 { (u_min + i, p) } else { b });
        // Column FFTs of a narrow band around u0 give the 2-D peak.
        let lo = u0.saturating_sub(2).max(1);
        let hi = (u0 + 2).min(hw - 1);
        let mut best = (0usize, 0usize, 0f32);
        let mut col = vec![Complex32::new(0.0, 0.0); (hi + 1 - lo) * h];
        gather_columns(re, im, hw, lo, hi + 1 - lo, &mut col);
        let mut scratch = vec![Complex32::new(0.0, 0.0); p.col_fwd.get_inplace_scratch_len()];
        let mut cols: Vec<Vec<f32>> = Vec::new();
        for (u, col) in (lo..=hi).zip(col.chunks_mut(h)) {
            p.col_fwd.process_with_scratch(col, &mut scratch);
            let p: Vec<f32> = col.iter().map(|c| c.norm_sqr()).collect();
            for (v, &pv) in p.iter().enumerate() {
                if pv > best.2 {
                    best = (u, v, pv);
                }
            }
            cols.push(p);
        }
        // Peak-to-background ratio: the median of the band's power.
        let mut all: Vec<f32> = cols.iter().flatten().copied().collect();
        let mid = all.len() / 2;
        let median = *all.select_nth_unstable_by(mid, |a, b| a.total_cmp(b)).1;
        let ratio = if median > 0.0 { best.2 / median } else { f32::INFINITY };
        if !(ratio >= min_ratio) || best.2 <= 0.0 {
            return Err(FtpError::NoLobe { ratio, limit: min_ratio });
        }
        let (bu, bv) = (best.0, best.1);
        let ln = |p: f32| (p.max(1e-30)).ln();
        // Sub-bin along u (parabola through log power of neighbours).
        let ci = bu - lo;
        let du = if ci > 0 && ci + 1 < cols.len() {
            parabola(ln(cols[ci - 1][bv]), ln(cols[ci][bv]), ln(cols[ci + 1][bv]))
        } else {
            0.0
        };
        let c = &cols[ci];
        let dv = parabola(ln(c[(bv + h - 1) % h]), ln(c[bv]), ln(c[(bv + 1) % h]));
        let v_signed = if bv > h / 2 { bv as f32 - h as f32 } else { bv as f32 };
        Ok(([bu as f32 + du, v_signed + dv], ratio))
    }

    /// The automatic window semi-axes for the lobe at `center`, from its measured extent:
    ///
    /// * along `u`, the distance from the lobe's peak to the valley between it and the zero
    ///   order (the least power of the row profile between DC and the peak), so the window
    ///   reaches as far towards DC as the lobe does and no further;
    /// * along `v`, the half-width over which the power of the columns under the window stays
    ///   [`LOBE_EDGE_DB`] above the noise floor (the median of that power over `v`), divided by
    ///   the shape's [`WindowShape::pass_fraction`] so the whole measured lobe passes.
    fn lobe_extent(
        &self,
        p: &Plans,
        re: &[f32],
        im: &[f32],
        profile: &[f64],
        center: [f32; 2],
        shape: WindowShape,
    ) -> [f32; 2] {
        let (w, h) = (p.geom.pw, p.geom.ph);
        let hw = w / 2 + 1;
        let u0 = (center[0].round() as usize).clamp(1, hw - 1);
        let valley = (1..u0).min_by(|&a, &b| profile[a].total_cmp(&profile[b])).unwrap_or(0);
        let rx = (center[0] - valley as f32).max(1.0);
        let lo = ((center[0] - rx).ceil().max(1.0) as usize).min(hw - 1);
        let hi = ((center[0] + rx).floor() as usize).clamp(lo, hw - 1);
        let power = self.column_power(p, re, im, lo, hi);
        let mut sorted = power.clone();
        let mid = sorted.len() / 2;
        let floor = *sorted.select_nth_unstable_by(mid, f64::total_cmp).1;
        let edge = floor * 10f64.powf(LOBE_EDGE_DB / 10.0);
        let at = |v: isize| power[v.rem_euclid(h as isize) as usize];
        let v0 = center[1].round() as isize;
        let reach = |step: isize| {
            let mut k = 0isize;
            while k + 1 < h as isize / 2 && at(v0 + step * (k + 1)) > edge {
                k += 1;
            }
            k
        };
        let half = reach(1).max(reach(-1)) as f32 + 1.0;
        let ry = (half / shape.pass_fraction()).min(h as f32 / 2.0 - 1.0).max(1.0);
        [rx, ry]
    }

    /// `Σ_u |G(u, v)|²` over the columns `lo..=hi` of the half spectrum `re`, `im`, for every
    /// row `v` (FFT order), summed in column order.
    fn column_power(&self, p: &Plans, re: &[f32], im: &[f32], lo: usize, hi: usize) -> Vec<f64> {
        let (w, h) = (p.geom.pw, p.geom.ph);
        let hw = w / 2 + 1;
        let nb = hi + 1 - lo;
        let scratch_len = p.col_fwd.get_inplace_scratch_len();
        let parts: Vec<Vec<f64>> = (0..nb.div_ceil(BAND_LANES))
            .into_par_iter()
            .map_init(
                || {
                    let cols = vec![Complex32::new(0.0, 0.0); BAND_LANES * h];
                    (cols, vec![Complex32::new(0.0, 0.0); scratch_len])
                },
                |(cols, scratch), b| {
                    let u0 = lo + b * BAND_LANES;
                    let lanes = BAND_LANES.min(nb - b * BAND_LANES);
                    gather_columns(re, im, hw, u0, lanes, cols);
                    let mut part = vec![0f64; h];
                    for col in cols.chunks_mut(h).take(lanes) {
                        p.col_fwd.process_with_scratch(col, scratch);
                        for (a, c) in part.iter_mut().zip(col.iter()) {
                            *a += f64::from(c.norm_sqr());
                        }
                    }
                    part
                },
            )
            .collect();
        let mut power = vec![0f64; h];
        for part in parts {
            for (a, b) in power.iter_mut().zip(part) {
                *a += b;
            }
        }
        power
    }

    /// Column FFT, window and inverse column FFT for the band of columns `u_lo..=u_hi` of the
    /// half spectrum `re`, `im`.
    ///
    /// Parallel over blocks of [`BAND_LANES`] adjacent columns, each gathered from one short
    /// run per row. The result is block-major: `[block][y][lane]`, so that row `y` of block
    /// `b` (columns `u_lo + b·BAND_LANES…`) is contiguous for the inverse row FFTs.
    fn filter_band(
        &self,
        p: &Plans,
        re: &[f32],
        im: &[f32],
        u_lo: usize,
        u_hi: usize,
        win: &WindowInfo,
    ) -> Vec<Complex32> {
        let (w, h) = (p.geom.pw, p.geom.ph);
        let hw = w / 2 + 1;
        let nb = u_hi + 1 - u_lo;
        let mut band = vec![Complex32::new(0.0, 0.0); nb.div_ceil(BAND_LANES) * h * BAND_LANES];
        let scratch_len =
            p.col_fwd.get_inplace_scratch_len().max(p.col_inv.get_inplace_scratch_len());
        band.par_chunks_mut(h * BAND_LANES).enumerate().for_each_init(
            || {
                let cols = vec![Complex32::new(0.0, 0.0); BAND_LANES * h];
                (cols, vec![Complex32::new(0.0, 0.0); scratch_len])
            },
            |(cols, scratch), (b, out)| {
                let u0 = u_lo + b * BAND_LANES;
                let lanes = BAND_LANES.min(nb - b * BAND_LANES);
                gather_columns(re, im, hw, u0, lanes, cols);
                for (l, col) in cols.chunks_mut(h).take(lanes).enumerate() {
                    filter_column(p, col, u0 + l, win, scratch);
                    for (y, &c) in col.iter().enumerate() {
                        out[y * BAND_LANES + l] = c;
                    }
                }
            },
        );
        band
    }

    /// The display spectrum of `input` at the frame's own size, the outer `margin` of each side
    /// tapered ([`taper`]): a plain transform, planned here since it is only asked for display.
    fn display_spectrum(&self, input: &Input<'_>, margin: f32) -> Grid<f32> {
        let (w, h) = (self.width, self.height);
        let hw = w / 2 + 1;
        let row_fwd = RealFftPlanner::<f32>::new().plan_fft_forward(w);
        let col_fwd = FftPlanner::<f32>::new().plan_fft_forward(h);
        let (tx, ty) = (taper(w, margin), taper(h, margin));
        let mut re = vec![0f32; h * hw];
        let mut im = vec![0f32; h * hw];
        re.par_chunks_mut(hw).zip(im.par_chunks_mut(hw)).enumerate().for_each_init(
            || (vec![0f32; w], row_fwd.make_output_vec(), row_fwd.make_scratch_vec()),
            |(row, spec, scratch), (y, (re, im))| {
                input.load_row(y, row);
                row.iter_mut().zip(&tx).for_each(|(v, t)| *v *= t * ty[y]);
                // The lengths are the planned ones, so the transform cannot fail.
                let done = row_fwd.process_with_scratch(row, spec, scratch);
                debug_assert!(done.is_ok());
                for ((r, i), z) in re.iter_mut().zip(im.iter_mut()).zip(spec.iter()) {
                    (*r, *i) = (z.re, z.im);
                }
            },
        );
        log_spectrum_from_half(&re, &im, w, h, &*col_fwd)
    }

    /// The log-magnitude spectrum of a frame (mean removed, non-finite values zeroed),
    /// fft-shifted, for display.
    pub fn log_spectrum(&self, frame: &[f32]) -> Grid<f32> {
        let mean = frame.iter().map(|&v| f64::from(v)).sum::<f64>() / frame.len().max(1) as f64;
        let input =
            Input { frame, mask: None, second: None, offset: mean as f32, width: self.width };
        self.display_spectrum(&input, 0.0)
    }
}

/// Column FFT, window and inverse column FFT of column `u` in place; all zero when the
/// window misses the column.
///
/// The window weight is only evaluated where `|dv| < 1` (elsewhere `ρ ≥ 1` and the weight
/// is zero), and a column with `|du| ≥ 1` is not transformed at all.
fn filter_column(
    p: &Plans,
    col: &mut [Complex32],
    u: usize,
    win: &WindowInfo,
    scratch: &mut [Complex32],
) {
    let h = p.geom.ph;
    let zero = Complex32::new(0.0, 0.0);
    let du = (u as f32 - win.center[0]) / win.radius[0];
    if !(du.abs() < 1.0) {
        col.fill(zero);
        return;
    }
    p.col_fwd.process_with_scratch(col, scratch);
    let mut any = false;
    for (v, c) in col.iter_mut().enumerate() {
        let vs = if v > h / 2 { v as f32 - h as f32 } else { v as f32 };
        let dv = (vs - win.center[1]) / win.radius[1];
        if dv.abs() < 1.0 {
            let wt = win.shape.weight((du * du + dv * dv).sqrt());
            *c *= wt;
            any |= wt > 0.0;
        } else {
            *c = zero;
        }
    }
    if any {
        p.col_inv.process_with_scratch(col, scratch);
    } else {
        col.fill(zero);
    }
}

/// `log10(1 + |G|)` of the full fft-shifted `w × h` spectrum from the half spectrum of the
/// rows.
fn log_spectrum_from_half(
    re: &[f32],
    im: &[f32],
    w: usize,
    h: usize,
    col_fwd: &dyn Fft<f32>,
) -> Grid<f32> {
    let hw = w / 2 + 1;
    let mut cols = vec![0f32; hw * h]; // column-major log magnitudes
    let scratch_len = col_fwd.get_inplace_scratch_len();
    cols.par_chunks_mut(h * BAND_LANES).enumerate().for_each_init(
        || {
            let buf = vec![Complex32::new(0.0, 0.0); BAND_LANES * h];
            (buf, vec![Complex32::new(0.0, 0.0); scratch_len])
        },
        |(buf, scratch), (b, out)| {
            let lanes = out.len() / h;
            gather_columns(re, im, hw, b * BAND_LANES, lanes, buf);
            let buf = &mut buf[..lanes * h];
            col_fwd.process_with_scratch(buf, scratch);
            for (o, c) in out.iter_mut().zip(buf.iter()) {
                *o = (1.0 + c.norm()).log10();
            }
        },
    );
    // Shifted: output column X holds u = X - W/2, row Y holds v = Y - H/2.
    let mut data = vec![0f32; w * h];
    data.par_chunks_mut(w).enumerate().for_each(|(yy, row)| {
        let v = (yy + h - h / 2) % h;
        for (xx, o) in row.iter_mut().enumerate() {
            let u = xx as isize - (w / 2) as isize;
            *o = if u >= 0 {
                cols[u as usize * h + v]
            } else {
                // Hermitian symmetry: G(-u, -v) = conj G(u, v).
                cols[(-u) as usize * h + (h - v) % h]
            };
        }
    });
    Grid::from_vec(w, h, data).expect("size")
}

/// Rows of the frame per task of the statistics pass.
const STATS_ROWS: usize = 64;

/// Rows per task of the forward row FFTs.
const ROW_GROUP: usize = 16;

/// Adjacent band columns filtered per task: 8 complex values are one 64-byte cache line.
const BAND_LANES: usize = 8;

/// What the last pass takes from the filtered spectrum.
struct InversePass<'a> {
    /// The filtered band, block-major as [`Ftp::filter_band`] leaves it.
    band: &'a [Complex32],
    /// The band's first and last columns `u_lo`, `u_hi` (padded bins).
    cols: [usize; 2],
    /// The carrier in cycles per padded pixel, `(u/PW, v/PH)`.
    carrier: [f32; 2],
    /// Whether the carrier's linear phase is subtracted.
    remove_carrier: bool,
    /// Whether every pixel counted as valid (so none are blanked).
    all_valid: bool,
}

/// The frame as the row FFTs read it: zero order removed, invalid pixels zeroed.
struct Input<'a> {
    /// The frame, row-major.
    frame: &'a [f32],
    /// True = valid.
    mask: Option<&'a [bool]>,
    /// The second frame and its scale (½ for a π-shifted frame, 1 for a background).
    second: Option<(&'a [f32], f32)>,
    /// Subtracted from every valid pixel: the mean of the frame, or of the scaled difference.
    offset: f32,
    /// Row length.
    width: usize,
}

/// Weights of `n` samples for the display spectrum: `sin²(π/2 · (i + ½)/m)` over the
/// `m = fraction · n` samples at each end, 1 between.
fn taper(n: usize, fraction: f32) -> Vec<f32> {
    let m = ((fraction * n as f32) as usize).min(n / 2);
    let mut t = vec![1f32; n];
    for i in 0..m {
        let s = (0.5 * PI * (i as f32 + 0.5) / m as f32).sin();
        t[i] = s * s;
        t[n - 1 - i] = s * s;
    }
    t
}

impl Input<'_> {
    /// Row `y` into `out`: `I − offset`, or `(I − I₂)·scale − offset` with a second frame
    /// (`−offset` where only the second frame is not finite), and 0 where the pixel is masked
    /// or `I` is not finite.
    fn load_row(&self, y: usize, out: &mut [f32]) {
        let r = y * self.width..(y + 1) * self.width;
        let (frame, off) = (&self.frame[r.clone()], self.offset);
        let mask = self.mask.map(|m| &m[r.clone()]);
        match (mask, self.second) {
            (None, None) => {
                for (o, &v) in out.iter_mut().zip(frame) {
                    *o = if v.is_finite() { v - off } else { 0.0 };
                }
            }
            (Some(mask), None) => {
                for ((o, &v), &ok) in out.iter_mut().zip(frame).zip(mask) {
                    *o = if ok && v.is_finite() { v - off } else { 0.0 };
                }
            }
            (mask, Some((second, scale))) => {
                let second = &second[r];
                for x in 0..out.len() {
                    let (v, s) = (frame[x], second[x]);
                    let d = if s.is_finite() { (v - s) * scale } else { 0.0 };
                    let ok = mask.is_none_or(|m| m[x]) && v.is_finite();
                    out[x] = if ok { d - off } else { 0.0 };
                }
            }
        }
    }

    /// Row `py` of the padded frame into `out` (`PW` values), with `row` (`W` values) as
    /// scratch: the frame row that the even reflection about the top and bottom borders puts
    /// there ([`Input::load_row`]), reflected about the left and right borders into the margins,
    /// and weighted by the margins' taper.
    fn load_padded_row(&self, p: &Plans, py: usize, row: &mut [f32], out: &mut [f32]) {
        let g = p.geom;
        self.load_row(reflect(py as isize - g.top as isize, g.h), row);
        let frame = g.left..g.left + g.w;
        out[frame.clone()].copy_from_slice(row);
        for i in (0..g.left).chain(frame.end..g.pw) {
            out[i] = row[p.src_x[i]] * p.tx[i];
        }
        let ky = p.ty[py];
        if ky != 1.0 {
            out.iter_mut().for_each(|o| *o *= ky);
        }
    }
}

/// Per-thread buffers of the forward row FFTs.
struct RowScratch {
    /// One frame row.
    frame_row: Vec<f32>,
    /// One padded row (the transform uses it as scratch too).
    row: Vec<f32>,
    /// Its half spectrum, `PW/2 + 1` bins.
    spec: Vec<Complex32>,
    scratch: Vec<Complex32>,
}

impl RowScratch {
    fn new(w: usize, pw: usize, scratch_len: usize) -> Self {
        Self {
            frame_row: vec![0.0; w],
            row: vec![0.0; pw],
            spec: vec![Complex32::new(0.0, 0.0); pw / 2 + 1],
            scratch: vec![Complex32::new(0.0, 0.0); scratch_len],
        }
    }
}

/// Copies columns `u0..u0 + lanes` of the half spectrum `re`, `im` (row length `hw`) into
/// `cols`, column after column (`cols[l·H + y]`, `H = re.len() / hw`): one short contiguous
/// run per row rather than one cache line per value.
fn gather_columns(
    re: &[f32],
    im: &[f32],
    hw: usize,
    u0: usize,
    lanes: usize,
    cols: &mut [Complex32],
) {
    let h = re.len() / hw;
    for (y, (re, im)) in re.chunks_exact(hw).zip(im.chunks_exact(hw)).enumerate() {
        for (l, (&r, &i)) in re[u0..u0 + lanes].iter().zip(&im[u0..u0 + lanes]).enumerate() {
            cols[l * h + y] = Complex32::new(r, i);
        }
    }
}

/// Sums over the valid pixels (not masked, finite) of part of a frame.
#[derive(Debug, Clone, Copy, Default)]
struct Stats {
    /// Valid pixels.
    count: usize,
    /// Valid pixels at or above the saturation level.
    saturated: usize,
    /// `Σ I`.
    sum: f64,
    /// `Σ I²`.
    sum2: f64,
    /// `Σ (I − I₂)·scale` over the pixels where the second frame is finite too.
    sum_diff: f64,
}

impl Stats {
    fn merge(self, o: Self) -> Self {
        Self {
            count: self.count + o.count,
            saturated: self.saturated + o.saturated,
            sum: self.sum + o.sum,
            sum2: self.sum2 + o.sum2,
            sum_diff: self.sum_diff + o.sum_diff,
        }
    }
}

crate::simd::simd_fn! {
    /// [`Stats`] of whole rows of `frame` (and the difference to `second`), vectorised.
    fn stats_kernel = stats_generic(
        frame: &[f32],
        mask: Option<&[bool]>,
        second: Option<(&[f32], f32)>,
        saturation: f32,
        sums: &mut ColumnSums,
    ) -> Stats
}

crate::simd::simd_fn! {
    /// Phase and modulation of one row of the analytic signal, vectorised.
    fn phase_row = phase_generic(
        g: &[Complex32],
        check: Option<(&[f32], Option<&[bool]>)>,
        norm: f32,
        carrier: Option<[f32; 2]>,
        ph: &mut [f32],
        md: &mut [f32],
    )
}

crate::simd::simd_fn! {
    /// [`forward_rows_generic`], vectorised.
    fn forward_rows = forward_rows_generic(
        plan: &Plans,
        input: &Input<'_>,
        y0: usize,
        re: &mut [f32],
        im: &mut [f32],
        s: &mut RowScratch,
        profile: &mut [f64],
    )
}

/// Real-to-complex forward FFTs of the padded rows `y0…` whose half spectra `re`, `im` hold
/// (whole rows), adding their power to `profile`.
#[inline(always)]
fn forward_rows_generic(
    plan: &Plans,
    input: &Input<'_>,
    y0: usize,
    re: &mut [f32],
    im: &mut [f32],
    s: &mut RowScratch,
    profile: &mut [f64],
) {
    let hw = plan.geom.pw / 2 + 1;
    for (r, (re, im)) in re.chunks_mut(hw).zip(im.chunks_mut(hw)).enumerate() {
        input.load_padded_row(plan, y0 + r, &mut s.frame_row, &mut s.row);
        // The lengths are the planned ones, so the transform cannot fail.
        let done = plan.row_fwd.process_with_scratch(&mut s.row, &mut s.spec, &mut s.scratch);
        debug_assert!(done.is_ok());
        for (((r, i), p), z) in
            re.iter_mut().zip(im.iter_mut()).zip(profile.iter_mut()).zip(&s.spec)
        {
            (*r, *i) = (z.re, z.im);
            *p += f64::from(z.norm_sqr());
        }
    }
}

/// [`Stats`] of whole rows of `frame` where `mask` is true and the value finite, with
/// `Σ (I − I₂)·scale` over the pixels where the second frame is finite too.
#[inline(always)]
fn stats_generic(
    frame: &[f32],
    mask: Option<&[bool]>,
    second: Option<(&[f32], f32)>,
    saturation: f32,
    sums: &mut ColumnSums,
) -> Stats {
    let w = sums.sum.len();
    sums.clear();
    for (y, row) in frame.chunks_exact(w).enumerate() {
        let r = y * w..(y + 1) * w;
        let mask = mask.map(|m| &m[r.clone()]);
        sums.add_row(row, mask, saturation);
        if let Some((s, k)) = second {
            sums.add_diff(row, mask, &s[r], k);
        }
    }
    sums.total()
}

/// Per-column sums over a band of rows for [`stats_generic`]: element-wise adds along a row
/// vectorise, where one running `f64` sum could not (the compiler may not reorder it).
struct ColumnSums {
    count: Vec<u64>,
    saturated: Vec<u64>,
    sum: Vec<f64>,
    sum2: Vec<f64>,
    sum_diff: Vec<f64>,
}

impl ColumnSums {
    fn new(w: usize) -> Self {
        Self {
            count: vec![0; w],
            saturated: vec![0; w],
            sum: vec![0.0; w],
            sum2: vec![0.0; w],
            sum_diff: vec![0.0; w],
        }
    }

    fn clear(&mut self) {
        self.count.fill(0);
        self.saturated.fill(0);
        self.sum.fill(0.0);
        self.sum2.fill(0.0);
        self.sum_diff.fill(0.0);
    }

    /// Adds the valid values of `row`.
    #[inline(always)]
    fn add_row(&mut self, row: &[f32], mask: Option<&[bool]>, saturation: f32) {
        let w = row.len();
        let (count, saturated) = (&mut self.count[..w], &mut self.saturated[..w]);
        let (sum, sum2) = (&mut self.sum[..w], &mut self.sum2[..w]);
        let mut add = |x: usize, ok: bool| {
            let v = if ok { f64::from(row[x]) } else { 0.0 };
            count[x] += u64::from(ok);
            saturated[x] += u64::from(ok & (row[x] >= saturation));
            sum[x] += v;
            sum2[x] += v * v;
        };
        match mask {
            None => (0..w).for_each(|x| add(x, row[x].is_finite())),
            Some(m) => (0..w).for_each(|x| add(x, m[x] & row[x].is_finite())),
        }
    }

    /// Adds `(I − I₂)·k` where the pixel is valid and `I₂` finite.
    #[inline(always)]
    fn add_diff(&mut self, row: &[f32], mask: Option<&[bool]>, second: &[f32], k: f32) {
        let (sum_diff, second) = (&mut self.sum_diff[..row.len()], &second[..row.len()]);
        for x in 0..row.len() {
            let (v, s) = (row[x], second[x]);
            let ok = mask.is_none_or(|m| m[x]) & v.is_finite() & s.is_finite();
            sum_diff[x] += if ok { f64::from((v - s) * k) } else { 0.0 };
        }
    }

    /// The columns added up in order.
    fn total(&self) -> Stats {
        Stats {
            count: self.count.iter().sum::<u64>() as usize,
            saturated: self.saturated.iter().sum::<u64>() as usize,
            sum: self.sum.iter().sum(),
            sum2: self.sum2.iter().sum(),
            sum_diff: self.sum_diff.iter().sum(),
        }
    }
}

/// Wrapped phase `atan2(Im g, Re g)` (minus the carrier `kx·x + cy` if given) and modulation
/// `|g|·norm` of one row; with `check = Some((frame, mask))`, NaN and 0 where the pixel is
/// masked or the frame is not finite.
#[inline(always)]
fn phase_generic(
    g: &[Complex32],
    check: Option<(&[f32], Option<&[bool]>)>,
    norm: f32,
    carrier: Option<[f32; 2]>,
    ph: &mut [f32],
    md: &mut [f32],
) {
    // Every pixel first, in branch-free loops, then the invalid ones.
    match carrier {
        None => {
            for ((p, m), c) in ph.iter_mut().zip(md.iter_mut()).zip(g) {
                *p = atan2(c.im, c.re);
                *m = (c.re * c.re + c.im * c.im).sqrt() * norm;
            }
        }
        Some([kx, cy]) => {
            for (x, ((p, m), c)) in ph.iter_mut().zip(md.iter_mut()).zip(g).enumerate() {
                // `x` fits in i32 (frames are far narrower), whose conversion vectorises.
                *p = wrap(atan2(c.im, c.re) - (kx * x as i32 as f32 + cy));
                *m = (c.re * c.re + c.im * c.im).sqrt() * norm;
            }
        }
    }
    let blank = |p: &mut f32, m: &mut f32, ok: bool| {
        *p = if ok { *p } else { f32::NAN };
        *m = if ok { *m } else { 0.0 };
    };
    match check {
        None => {}
        Some((frame, None)) => {
            for ((p, m), v) in ph.iter_mut().zip(md.iter_mut()).zip(frame) {
                blank(p, m, v.is_finite());
            }
        }
        Some((frame, Some(mask))) => {
            for (((p, m), v), &ok) in ph.iter_mut().zip(md.iter_mut()).zip(frame).zip(mask) {
                blank(p, m, ok && v.is_finite());
            }
        }
    }
}

/// Vertex offset of a parabola through `(−1, a), (0, b), (1, c)`, clamped to ±0.5.
fn parabola(a: f32, b: f32, c: f32) -> f32 {
    let d = a - 2.0 * b + c;
    if d.abs() < 1e-12 || !d.is_finite() {
        return 0.0;
    }
    (0.5 * (a - c) / d).clamp(-0.5, 0.5)
}

/// Transposes a row-major `w × h` grid (for horizontal fringes).
pub fn transpose<T: Copy + Default + Send + Sync>(data: &[T], w: usize, h: usize) -> Vec<T> {
    let mut out = vec![T::default(); w * h];
    const B: usize = 32;
    out.par_chunks_mut(h * B.min(w.max(1))).enumerate().for_each(|(bx, chunk)| {
        let x0 = bx * B;
        let x1 = (x0 + B).min(w);
        for y0 in (0..h).step_by(B) {
            let y1 = (y0 + B).min(h);
            for x in x0..x1 {
                for y in y0..y1 {
                    chunk[(x - x0) * h + y] = data[y * w + x];
                }
            }
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn wrap_range() {
        for a in [-10.0f32, -PI, -1.0, 0.0, 3.0, PI, 7.5] {
            let w = wrap(a);
            assert!(w > -PI - 1e-6 && w <= PI + 1e-6);
            let k = (a - w) / (2.0 * PI);
            assert!((k - k.round()).abs() < 1e-5);
        }
    }

    /// A smooth bump object on a carrier, with varying background and modulation.
    fn scene(w: usize, h: usize, period: f32, sigma: f32, seed: u64) -> (Vec<f32>, Vec<f32>) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let noise = Normal::new(0.0f32, sigma.max(1e-9)).unwrap();
        let mut img = vec![0f32; w * h];
        let mut truth = vec![0f32; w * h];
        for y in 0..h {
            for x in 0..w {
                let (xf, yf) = (x as f32 - w as f32 / 2.0, y as f32 - h as f32 / 2.0);
                let r2 = (xf * xf + yf * yf) / (0.09 * (w * w) as f32);
                let obj = 6.0 * (-r2).exp();
                let phi = 2.0 * PI * x as f32 / period + obj;
                let a = 120.0 + 20.0 * (x as f32 / w as f32);
                let b = 80.0 - 10.0 * (y as f32 / h as f32);
                let n = if sigma > 0.0 { noise.sample(&mut rng) } else { 0.0 };
                img[y * w + x] = a + b * phi.cos() + n;
                truth[y * w + x] = wrap(phi);
            }
        }
        (img, truth)
    }

    fn rms_inner(a: &[f32], b: &[f32], w: usize, h: usize, margin: usize) -> f32 {
        let mut s = 0f64;
        let mut n = 0usize;
        for y in margin..h - margin {
            for x in margin..w - margin {
                let d = wrap(a[y * w + x] - b[y * w + x]);
                s += f64::from(d * d);
                n += 1;
            }
        }
        (s / n as f64).sqrt() as f32
    }

    #[test]
    fn ftp_recovers_smooth_phase_at_sigma_2() {
        let (w, h) = (320, 256);
        let (img, truth) = scene(w, h, 10.0, 2.0, 7);
        let ftp = Ftp::new(w, h);
        let r = ftp.run(&img, None, None, 255.0, &FtpParams::default()).unwrap();
        // The carrier: 1/10 cycle per pixel along x.
        assert!((r.carrier[0] - 0.1).abs() < 0.004, "carrier {:?}", r.carrier);
        assert!(r.carrier[1].abs() < 0.004);
        let rms = rms_inner(&r.wrapped.data, &truth, w, h, 20);
        eprintln!("FTP RMS at sigma 2: {rms}");
        assert!(rms < 0.08, "FTP RMS {rms}");
        // Every pixel up to the border has a phase and its modulation.
        assert!(r.wrapped.data.iter().all(|p| p.is_finite()));
        assert!(r.modulation.data.iter().all(|&m| m > 20.0));
        assert!(rms_inner(&r.wrapped.data, &truth, w, h, 0) < 0.5);
        // Modulation close to B (70..80).
        let b = r.modulation.data[(h / 2) * w + w / 2];
        assert!((b - 75.0).abs() < 6.0, "B {b}");
    }

    #[test]
    fn ftp_pi_shift_and_carrier_removal() {
        let (w, h) = (256, 200);
        let (img, truth) = scene(w, h, 8.0, 0.0, 1);
        // π-shifted frame: A - B cos.
        let shifted: Vec<f32> = img
            .iter()
            .enumerate()
            .map(|(i, &v)| {
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                let a = 120.0 + 20.0 * (x / w as f32);
                let _ = y;
                2.0 * a - v
            })
            .collect();
        let ftp = Ftp::new(w, h);
        let p = FtpParams { remove_carrier: true, ..FtpParams::default() };
        let r = ftp.run(&img, None, Some((&shifted, ZeroOrder::PiShifted)), 255.0, &p).unwrap();
        // Truth minus the carrier = the object phase (up to a constant from the sub-bin carrier).
        let obj: Vec<f32> = truth
            .iter()
            .enumerate()
            .map(|(i, &t)| {
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                wrap(t - 2.0 * PI * (r.carrier[0] * x + r.carrier[1] * y))
            })
            .collect();
        let rms = rms_inner(&r.wrapped.data, &obj, w, h, 16);
        assert!(rms < 0.05, "rms {rms}");
    }

    #[test]
    fn blank_and_lobeless_frames_are_errors() {
        let ftp = Ftp::new(64, 64);
        let blank = vec![100f32; 64 * 64];
        let e = ftp.run(&blank, None, None, 255.0, &FtpParams::default()).unwrap_err();
        assert!(matches!(e, FtpError::Blank { .. }), "{e}");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let noise = Normal::new(100.0f32, 10.0).unwrap();
        let noisy: Vec<f32> = (0..64 * 64).map(|_| noise.sample(&mut rng)).collect();
        let e = ftp.run(&noisy, None, None, 255.0, &FtpParams::default()).unwrap_err();
        assert!(matches!(e, FtpError::NoLobe { .. }), "{e}");
        let none = vec![false; 64 * 64];
        let e = ftp.run(&noisy, Some(&none), None, 255.0, &FtpParams::default()).unwrap_err();
        assert!(matches!(e, FtpError::Blank { valid: 0, .. }), "{e}");
    }

    #[test]
    fn spectrum_has_lobe_at_carrier() {
        let (w, h) = (128, 96);
        let (img, _) = scene(w, h, 8.0, 0.0, 1);
        let ftp = Ftp::new(w, h);
        let p = FtpParams { spectrum: true, ..FtpParams::default() };
        let r = ftp.run(&img, None, None, 255.0, &p).unwrap();
        let s = r.spectrum.unwrap();
        // +1 lobe at u = W/8 = 16 bins right of DC, and its mirror.
        let at = |dx: isize| *s.at((w as isize / 2 + dx) as usize, h / 2);
        assert!(at(16) > at(40) + 1.0 && (at(16) - at(-16)).abs() < 1e-3);
        assert!((r.window.center[0] - 16.0).abs() < 1.0);
    }

    /// The slow, obvious FTP of the zero-mean `input` with `win`: full 2-D complex FFTs,
    /// the window over the half plane `u ≤ W/2`, and `atan2` in `f64`:
    /// `(wrapped phase, modulation)`.
    fn reference(input: &[f32], w: usize, h: usize, win: &WindowInfo) -> (Vec<f64>, Vec<f64>) {
        let mut planner = FftPlanner::<f32>::new();
        let (row_f, col_f) = (planner.plan_fft_forward(w), planner.plan_fft_forward(h));
        let (row_i, col_i) = (planner.plan_fft_inverse(w), planner.plan_fft_inverse(h));
        let mut g: Vec<Complex32> = input.iter().map(|&v| Complex32::new(v, 0.0)).collect();
        let columns = |g: &mut Vec<Complex32>, fft: &Arc<dyn Fft<f32>>| {
            let mut t = transpose(g, w, h);
            fft.process(&mut t);
            *g = transpose(&t, h, w);
        };
        row_f.process(&mut g);
        columns(&mut g, &col_f);
        for (i, c) in g.iter_mut().enumerate() {
            let (u, v) = (i % w, i / w);
            let vs = if v > h / 2 { v as f32 - h as f32 } else { v as f32 };
            let du = (u as f32 - win.center[0]) / win.radius[0];
            let dv = (vs - win.center[1]) / win.radius[1];
            let wt = if u <= w / 2 { win.shape.weight((du * du + dv * dv).sqrt()) } else { 0.0 };
            *c *= wt;
        }
        columns(&mut g, &col_i);
        row_i.process(&mut g);
        let norm = 2.0 / (w * h) as f64;
        g.iter()
            .map(|c| {
                let (re, im) = (f64::from(c.re), f64::from(c.im));
                (im.atan2(re), re.hypot(im) * norm)
            })
            .unzip()
    }

    /// The zero-mean frame `input` (`g.w × g.h`) extended the slow way to `g.pw × g.ph`: each
    /// padded pixel reads the frame pixel that repeated mirror images about the borders put
    /// there (pixel −1 is pixel 0), weighted by the product of the margins' `sin²` ramps.
    fn extend(input: &[f32], g: Geometry) -> Vec<f32> {
        let mirror = |mut i: isize, n: usize| loop {
            if i < 0 {
                i = -1 - i;
            } else if i >= n as isize {
                i = 2 * n as isize - 1 - i;
            } else {
                return i as usize;
            }
        };
        let ramp = |i: usize, before: usize, n: usize, p: usize| {
            let s2 = |d: usize, m: usize| (0.5 * PI * (d as f32 + 0.5) / m as f32).sin().powi(2);
            if i < before {
                s2(i, before)
            } else if i >= before + n {
                s2(p - 1 - i, p - before - n)
            } else {
                1.0
            }
        };
        let mut out = vec![0f32; g.pw * g.ph];
        for py in 0..g.ph {
            let y = mirror(py as isize - g.top as isize, g.h);
            for px in 0..g.pw {
                let x = mirror(px as isize - g.left as isize, g.w);
                let wt = ramp(px, g.left, g.w, g.pw) * ramp(py, g.top, g.h, g.ph);
                out[py * g.pw + px] = input[y * g.w + x] * wt;
            }
        }
        out
    }

    /// Largest phase (rad) and relative modulation differences to [`reference`] of the padded
    /// `input` (`g.pw × g.ph`), cropped to the frame, over the valid pixels; checks the invalid
    /// ones are NaN and 0.
    fn compare(r: &FtpResult, input: &[f32], valid: &[bool], g: Geometry) -> (f64, f64) {
        assert_eq!(r.transform, [g.pw, g.ph]);
        // The reported window is in frame bins; the reference filters in padded bins.
        let [sx, sy] = [g.pw as f32 / g.w as f32, g.ph as f32 / g.h as f32];
        let (c, rad) = (r.window.center, r.window.radius);
        let win = WindowInfo {
            shape: r.window.shape,
            center: [c[0] * sx, c[1] * sy],
            radius: [rad[0] * sx, rad[1] * sy],
        };
        let (ph, md) = reference(input, g.pw, g.ph, &win);
        let at = |i: usize| (i / g.w + g.top) * g.pw + i % g.w + g.left;
        let md_max = (0..g.w * g.h).map(|i| md[at(i)]).fold(0.0, f64::max);
        let (mut dph, mut dmd) = (0f64, 0f64);
        for i in 0..g.w * g.h {
            let (p, m) = (r.wrapped.data[i], r.modulation.data[i]);
            if !valid[i] {
                assert!(p.is_nan() && m == 0.0, "pixel {i}: {p} {m}");
                continue;
            }
            let d = f64::from(p) - ph[at(i)];
            dph = dph.max((d - TAU64 * (d / TAU64).round()).abs());
            dmd = dmd.max((f64::from(m) - md[at(i)]).abs() / md_max);
        }
        (dph, dmd)
    }

    const TAU64: f64 = std::f64::consts::TAU;

    #[test]
    fn matches_a_plain_full_spectrum_reference() {
        // Odd sizes (an unpaired last row, no Nyquist column, unequal margins), a mask,
        // non-finite pixels.
        let (w, h) = (203, 97);
        let (img, _) = scene(w, h, 9.0, 1.0, 5);
        let ftp = Ftp::new(w, h);

        let plain = FtpParams { margin: 0.0, ..FtpParams::default() };
        let r = ftp.run(&img, None, None, 255.0, &plain).unwrap();
        let mean = img.iter().map(|&v| f64::from(v)).sum::<f64>() / (w * h) as f64;
        let input: Vec<f32> = img.iter().map(|&v| v - mean as f32).collect();
        let g0 = Geometry { w, h, pw: w, ph: h, left: 0, top: 0 };
        let (dph, dmd) = compare(&r, &input, &vec![true; w * h], g0);
        assert!(dph < 2e-5 && dmd < 1e-5, "phase {dph:e}, modulation {dmd:e}");

        // Mirrored margins: the reference transforms the extended frame and crops it. The
        // padded lengths: 203 + 2·11 = 225 = 3²·5², and 97 + 2·5 = 107 → 108 = 2²·3³.
        let r = ftp.run(&img, None, None, 255.0, &FtpParams::default()).unwrap();
        let g = Geometry { w, h, pw: 225, ph: 108, left: 11, top: 5 };
        assert_eq!(Geometry::new(w, h, DEFAULT_MARGIN), g);
        let (dph, dmd) = compare(&r, &extend(&input, g), &vec![true; w * h], g);
        assert!(dph < 2e-5 && dmd < 1e-5, "mirrored: phase {dph:e}, modulation {dmd:e}");

        let mut frame = img.clone();
        frame[3 * w + 40] = f32::NAN;
        frame[60 * w + 7] = f32::INFINITY;
        let mask: Vec<bool> = (0..w * h).map(|i| (i % w) as f32 > 0.1 * (i / w) as f32).collect();
        let background: Vec<f32> =
            (0..w * h).map(|i| 120.0 + 20.0 * ((i % w) as f32 / w as f32)).collect();
        let second = Some((&background[..], ZeroOrder::Background));
        let valid: Vec<bool> = (0..w * h).map(|i| mask[i] && frame[i].is_finite()).collect();
        let diff: Vec<f32> = (0..w * h).map(|i| frame[i] - background[i]).collect();
        let m = (0..w * h).filter(|&i| valid[i]).map(|i| f64::from(diff[i])).sum::<f64>()
            / valid.iter().filter(|&&v| v).count() as f64;
        let input: Vec<f32> =
            (0..w * h).map(|i| if valid[i] { diff[i] - m as f32 } else { 0.0 }).collect();
        for (margin, geom) in [(0.0, g0), (DEFAULT_MARGIN, g)] {
            let p = FtpParams { window: WindowShape::Gaussian, margin, ..FtpParams::default() };
            let r = ftp.run(&frame, Some(&mask), second, 255.0, &p).unwrap();
            let (dph, dmd) = compare(&r, &extend(&input, geom), &valid, geom);
            assert!(dph < 2e-5 && dmd < 1e-5, "margin {margin}: phase {dph:e}, mod. {dmd:e}");
        }
    }

    #[test]
    fn padded_lengths_are_the_next_with_small_factors() {
        // Largest prime factor by trial division.
        let largest = |mut k: usize| {
            let (mut f, mut big) = (2, 1);
            while f * f <= k {
                while k.is_multiple_of(f) {
                    (k, big) = (k / f, f);
                }
                f += 1;
            }
            if k > 1 { k } else { big }
        };
        for n in (8..5000).step_by(7).chain([2448, 2048, 1280, 800, 1024]) {
            for fraction in [0.01, DEFAULT_MARGIN, MAX_MARGIN] {
                let (p, before) = padded(n, fraction);
                let m = (fraction * n as f32).ceil() as usize;
                assert!(largest(p) <= 7, "{n}: {p}");
                assert!((n + 2 * m..p).all(|k| largest(k) > 7), "{n}: {p} is not the next");
                assert!(before >= m && p - n - before >= m && p - n - 2 * before <= 1);
            }
        }
        assert_eq!(padded(2448, 0.0), (2448, 0));
    }

    #[test]
    fn transpose_round_trip() {
        let d: Vec<u32> = (0..35 * 70).collect();
        let t = transpose(&d, 35, 70);
        assert_eq!(t[3 * 70 + 5], d[5 * 35 + 3]);
        assert_eq!(transpose(&t, 70, 35), d);
    }
}

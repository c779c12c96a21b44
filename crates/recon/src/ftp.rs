//! Fourier transform profilometry (paper §2.2.1): the wrapped phase of a single fringe frame.
//!
//! The frame `I = A + B cos(2π f₀·x + φ)` (eq. 3) is, in the frequency domain (eq. 7), a zero
//! order `a(u, v)` at DC and two first-order lobes `c(u − f₀, v)` and `c*(u + f₀, v)`. We
//!
//! 1. subtract the mean (and, if given, a π-shifted second frame or a background frame, which
//!    cancels the zero order almost completely) and zero the masked pixels;
//! 2. take the 2-D FFT — real rows two at a time packed into one complex FFT (the classic
//!    real-to-complex trick: `Z = FFT(a + i b)` gives `A[u] = (Z[u] + Z*[−u])/2`,
//!    `B[u] = (Z[u] − Z*[−u])/2i`), keeping only the half-plane `u ≥ 0` which holds one lobe of
//!    each conjugate pair; then column FFTs, but only for the band of columns around the lobe;
//! 3. find the +1 order lobe automatically: the peak of the row power spectrum away from DC, then
//!    the 2-D peak inside the band, refined to sub-bin precision by a parabola through the
//!    log-magnitudes (exact for a Gaussian lobe);
//! 4. multiply by a window (rectangular, Hann or Gaussian, elliptical), whose size is by
//!    default set from the lobe's distance to DC `|c|` ([`WindowShape::auto_radius_fraction`]):
//!    a Hann of radius `|c|` reaches zero weight exactly at DC and at the second harmonic
//!    (`2|c|`); a flat window stops at `0.6|c|`;
//! 5. inverse-transform (band columns, then full rows) to the analytic signal
//!    `g = (B/2)·exp(i(2π f₀·x + φ))` and take `atan2(Im g, Re g)` (eq. 8).
//!
//! The wrapped phase is returned **with the carrier kept** by default, so it is the wrapped
//! projector phase `Φ` (mod 2π) like a phase-shifting decode; with
//! [`FtpParams::remove_carrier`] the fitted linear carrier `2π(u_c x / W + v_c y / H)` is
//! subtracted and the result is the paper's object phase `φ(x, y)`.
//!
//! The lobe that is kept is the one whose phase increases with the camera `x` (vertical fringes):
//! a camera and projector side by side see the pattern without mirror, so this is `+Φ`.
//! Horizontal fringes are handled by transposing the frame.

use std::f32::consts::PI;
use std::sync::Arc;

use rayon::prelude::*;
use rustfft::num_complex::Complex32;
use rustfft::{Fft, FftPlanner};

use crate::fastmath::atan2;
use crate::grid::Grid;

/// Shape of the band-pass window around the +1 order lobe.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WindowShape {
    /// 1 inside the ellipse, 0 outside.
    Rectangular,
    /// Raised cosine `½(1 + cos πρ)` for normalised radius `ρ < 1`.
    #[default]
    Hann,
    /// `exp(−2ρ²)` (a Gaussian whose σ is half the radius), truncated at `ρ = 1`.
    Gaussian,
}

impl WindowShape {
    /// The name used on the command line and in `reconstruction.json`.
    pub fn name(self) -> &'static str {
        match self {
            WindowShape::Rectangular => "rectangular",
            WindowShape::Hann => "hann",
            WindowShape::Gaussian => "gaussian",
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
        }
    }
}

impl std::str::FromStr for WindowShape {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "rectangular" | "rect" => Ok(WindowShape::Rectangular),
            "hann" => Ok(WindowShape::Hann),
            "gaussian" => Ok(WindowShape::Gaussian),
            other => {
                Err(format!("window must be 'rectangular', 'hann' or 'gaussian', not '{other}'"))
            }
        }
    }
}

/// How a second frame cancels the zero order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ZeroOrder {
    /// The second frame is the same pattern shifted by π: `I − I_π = 2B cos(…)`.
    PiShifted,
    /// The second frame is the background `A` (uniform illumination at mean level).
    Background,
}

/// Parameters of [`Ftp::run`].
#[derive(Debug, Clone, PartialEq)]
pub struct FtpParams {
    /// Window shape.
    pub window: WindowShape,
    /// Lobe centre `(u, v)` in FFT bins (`u` along x, `v` along y, signed); `None`: detected.
    pub center: Option<[f32; 2]>,
    /// Window semi-axes `(rx, ry)` in bins; `None`: from the lobe's distance to DC.
    pub radius: Option<[f32; 2]>,
    /// Subtract the fitted linear carrier from the wrapped phase.
    pub remove_carrier: bool,
    /// Also compute the log-magnitude spectrum for display (costs a full 2-D FFT).
    pub spectrum: bool,
    /// Minimum ratio of the lobe peak power to the median power of the half-plane for the lobe
    /// to count as detected.
    pub min_peak_ratio: f32,
}

impl Default for FtpParams {
    fn default() -> Self {
        Self {
            window: WindowShape::Hann,
            center: None,
            radius: None,
            remove_carrier: false,
            spectrum: false,
            min_peak_ratio: 50.0,
        }
    }
}

/// The filter window actually used (as written to `reconstruction.json`).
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
    /// Warnings about the input (saturation…), each a full sentence.
    pub warnings: Vec<String>,
}

/// What makes FTP impossible on a frame.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FtpError {
    /// Sizes disagree.
    #[error("FTP: {0}")]
    Shape(String),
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
    /// A parameter is out of range.
    #[error("FTP: {0}")]
    Parameter(String),
}

/// An FTP plan for one frame size: FFT plans and scratch sizes, reusable across frames.
pub struct Ftp {
    width: usize,
    height: usize,
    row_fwd: Arc<dyn Fft<f32>>,
    row_inv: Arc<dyn Fft<f32>>,
    col_fwd: Arc<dyn Fft<f32>>,
    col_inv: Arc<dyn Fft<f32>>,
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
    /// Plans FTP for `width × height` frames.
    pub fn new(width: usize, height: usize) -> Self {
        let mut planner = FftPlanner::<f32>::new();
        Self {
            width,
            height,
            row_fwd: planner.plan_fft_forward(width.max(1)),
            row_inv: planner.plan_fft_inverse(width.max(1)),
            col_fwd: planner.plan_fft_forward(height.max(1)),
            col_inv: planner.plan_fft_inverse(height.max(1)),
        }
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
        if frame.len() != n {
            return Err(FtpError::Shape(format!(
                "frame has {} values, plan is {w}x{h} = {n}",
                frame.len()
            )));
        }
        if mask.is_some_and(|m| m.len() != n) || second.is_some_and(|(s, _)| s.len() != n) {
            return Err(FtpError::Shape(format!("mask/second frame size differs from {w}x{h}")));
        }
        if w < 8 || h < 8 {
            return Err(FtpError::Shape(format!("frame {w}x{h} is too small (need 8x8)")));
        }
        let mut warnings = Vec::new();
        // Statistics of the valid pixels.
        let valid = |i: usize| mask.is_none_or(|m| m[i]);
        let (mut count, mut sum, mut sum2, mut sat) = (0usize, 0f64, 0f64, 0usize);
        for (i, &v) in frame.iter().enumerate() {
            if valid(i) && v.is_finite() {
                count += 1;
                sum += f64::from(v);
                sum2 += f64::from(v) * f64::from(v);
                if v >= saturation {
                    sat += 1;
                }
            }
        }
        let mean = if count > 0 { sum / count as f64 } else { 0.0 };
        let std = if count > 0 { (sum2 / count as f64 - mean * mean).max(0.0).sqrt() } else { 0.0 };
        if count < 64 || std <= 0.5 {
            return Err(FtpError::Blank { std: std as f32, valid: count });
        }
        if sat > 0 {
            let frac = sat as f64 / count as f64;
            if frac > 0.001 {
                warnings.push(format!(
                    "{:.2}% of valid pixels are saturated (>= {saturation}); their fringes are clipped",
                    100.0 * frac
                ));
            }
        }
        // Zero-order cancellation input.
        let scale_second = match second {
            Some((_, ZeroOrder::PiShifted)) => 0.5,
            _ => 1.0,
        };
        let mut input = vec![0f32; n];
        match second {
            Some((s, _)) => {
                for i in 0..n {
                    if valid(i) && frame[i].is_finite() && s[i].is_finite() {
                        input[i] = (frame[i] - s[i]) * scale_second;
                    }
                }
                let m: f64 = input.iter().map(|&v| f64::from(v)).sum::<f64>() / count as f64;
                for (i, v) in input.iter_mut().enumerate() {
                    if valid(i) && frame[i].is_finite() {
                        *v -= m as f32;
                    }
                }
            }
            None => {
                for i in 0..n {
                    if valid(i) && frame[i].is_finite() {
                        input[i] = frame[i] - mean as f32;
                    }
                }
            }
        }

        let hw = w / 2 + 1;
        let half = self.rows_forward(&input);

        // Lobe detection: row power profile peak away from DC.
        let (center, peak_ratio) = match params.center {
            Some(c) => {
                if !(c[0] > 0.0 && c[0] < hw as f32 && c[1].abs() < h as f32 / 2.0) {
                    return Err(FtpError::Parameter(format!(
                        "window centre ({}, {}) must have 0 < u < {hw} and |v| < {}",
                        c[0],
                        c[1],
                        h / 2
                    )));
                }
                (c, f32::INFINITY)
            }
            None => self.detect(&half, params.min_peak_ratio)?,
        };
        let dist = ((center[0] / w as f32).powi(2) + (center[1] / h as f32).powi(2)).sqrt();
        let radius = match params.radius {
            Some(r) => {
                if !(r[0] > 0.0 && r[1] > 0.0 && r[0].is_finite() && r[1].is_finite()) {
                    return Err(FtpError::Parameter(format!(
                        "window radius ({}, {}) must be positive",
                        r[0], r[1]
                    )));
                }
                r
            }
            None => {
                let k = params.window.auto_radius_fraction();
                [k * dist * w as f32, k * dist * h as f32]
            }
        };
        let window = WindowInfo { shape: params.window, center, radius };

        // Band of columns the window touches.
        let u_lo = ((center[0] - radius[0]).floor().max(0.0)) as usize;
        let u_hi = ((center[0] + radius[0]).ceil() as usize).min(hw - 1);
        let analytic = self.filter_and_invert(&half, u_lo, u_hi, &window);

        // Phase and modulation.
        let carrier = [center[0] / w as f32, center[1] / h as f32];
        let norm = 2.0 / (n as f32);
        let mut wrapped = vec![0f32; n];
        let mut modulation = vec![0f32; n];
        let remove = params.remove_carrier;
        wrapped
            .par_chunks_mut(w)
            .zip(modulation.par_chunks_mut(w))
            .zip(analytic.par_chunks(w))
            .enumerate()
            .for_each(|(y, ((ph, md), g))| {
                let cy = 2.0 * PI * carrier[1] * y as f32;
                for x in 0..w {
                    let i = y * w + x;
                    if !(mask.is_none_or(|m| m[i]) && frame[i].is_finite()) {
                        ph[x] = f32::NAN;
                        md[x] = 0.0;
                        continue;
                    }
                    let c = g[x];
                    let mut p = atan2(c.im, c.re);
                    if remove {
                        p = wrap(p - (2.0 * PI * carrier[0] * x as f32 + cy));
                    }
                    ph[x] = p;
                    md[x] = (c.re * c.re + c.im * c.im).sqrt() * norm;
                }
            });
        let spectrum = params.spectrum.then(|| self.log_spectrum_from_half(&half));
        Ok(FtpResult {
            wrapped: Grid::from_vec(w, h, wrapped).expect("size"),
            modulation: Grid::from_vec(w, h, modulation).expect("size"),
            window,
            carrier,
            peak_ratio,
            spectrum,
            warnings,
        })
    }

    /// Row FFTs of a real image, two rows per complex FFT: the half spectrum `u = 0..=W/2` of every
    /// row, row-major `H × (W/2+1)`.
    fn rows_forward(&self, input: &[f32]) -> Vec<Complex32> {
        let (w, h) = (self.width, self.height);
        let hw = w / 2 + 1;
        let mut half = vec![Complex32::new(0.0, 0.0); h * hw];
        let scratch_len = self.row_fwd.get_inplace_scratch_len();
        half.par_chunks_mut(2 * hw).enumerate().for_each_init(
            || (vec![Complex32::new(0.0, 0.0); w], vec![Complex32::new(0.0, 0.0); scratch_len]),
            |(buf, scratch), (pair, out)| {
                let y0 = 2 * pair;
                let a = &input[y0 * w..(y0 + 1) * w];
                let b = (y0 + 1 < h).then(|| &input[(y0 + 1) * w..(y0 + 2) * w]);
                match b {
                    Some(b) => {
                        for x in 0..w {
                            buf[x] = Complex32::new(a[x], b[x]);
                        }
                    }
                    None => {
                        for x in 0..w {
                            buf[x] = Complex32::new(a[x], 0.0);
                        }
                    }
                }
                self.row_fwd.process_with_scratch(buf, scratch);
                let (oa, ob) = out.split_at_mut(hw.min(out.len()));
                for u in 0..hw {
                    let z = buf[u];
                    let zc = buf[(w - u) % w].conj();
                    oa[u] = (z + zc) * 0.5;
                    if !ob.is_empty() {
                        // (z - zc) / 2i = (z - zc) * (-i/2)
                        let d = z - zc;
                        ob[u] = Complex32::new(d.im * 0.5, -d.re * 0.5);
                    }
                }
            },
        );
        half
    }

    /// Finds the +1 order lobe in the half spectrum: `(centre, peak ratio)`.
    fn detect(&self, half: &[Complex32], min_ratio: f32) -> Result<([f32; 2], f32), FtpError> {
        let (w, h) = (self.width, self.height);
        let hw = w / 2 + 1;
        // Power profile along u, summed over rows.
        let profile = half
            .par_chunks(hw)
            .fold(
                || vec![0f64; hw],
                |mut acc, row| {
                    for (a, c) in acc.iter_mut().zip(row) {
                        *a += f64::from(c.norm_sqr());
                    }
                    acc
                },
            )
            .reduce(
                || vec![0f64; hw],
                |mut a, b| {
                    for (x, y) in a.iter_mut().zip(b) {
                        *x += y;
                    }
                    a
                },
            );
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
        let mut col = vec![Complex32::new(0.0, 0.0); h];
        let mut scratch = vec![Complex32::new(0.0, 0.0); self.col_fwd.get_inplace_scratch_len()];
        let mut cols: Vec<Vec<f32>> = Vec::new();
        for u in lo..=hi {
            for y in 0..h {
                col[y] = half[y * hw + u];
            }
            self.col_fwd.process_with_scratch(&mut col, &mut scratch);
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

    /// Column FFT, window, inverse column FFT for columns `u_lo..=u_hi`, then inverse row FFTs:
    /// the (unnormalised) analytic signal, row-major `H × W`.
    fn filter_and_invert(
        &self,
        half: &[Complex32],
        u_lo: usize,
        u_hi: usize,
        win: &WindowInfo,
    ) -> Vec<Complex32> {
        let (w, h) = (self.width, self.height);
        let hw = w / 2 + 1;
        let nb = u_hi + 1 - u_lo;
        let mut band = vec![Complex32::new(0.0, 0.0); nb * h]; // column-major
        let scratch_len =
            self.col_fwd.get_inplace_scratch_len().max(self.col_inv.get_inplace_scratch_len());
        band.par_chunks_mut(h).enumerate().for_each_init(
            || vec![Complex32::new(0.0, 0.0); scratch_len],
            |scratch, (j, col)| {
                let u = u_lo + j;
                for y in 0..h {
                    col[y] = half[y * hw + u];
                }
                self.col_fwd.process_with_scratch(col, scratch);
                let du = (u as f32 - win.center[0]) / win.radius[0];
                let mut any = false;
                for (v, c) in col.iter_mut().enumerate() {
                    let vs = if v > h / 2 { v as f32 - h as f32 } else { v as f32 };
                    let dv = (vs - win.center[1]) / win.radius[1];
                    let wt = win.shape.weight((du * du + dv * dv).sqrt());
                    *c *= wt;
                    any |= wt > 0.0;
                }
                if any {
                    self.col_inv.process_with_scratch(col, scratch);
                } else {
                    col.fill(Complex32::new(0.0, 0.0));
                }
            },
        );
        let mut out = vec![Complex32::new(0.0, 0.0); w * h];
        let scratch_len = self.row_inv.get_inplace_scratch_len();
        out.par_chunks_mut(w).enumerate().for_each_init(
            || vec![Complex32::new(0.0, 0.0); scratch_len],
            |scratch, (y, row)| {
                for j in 0..nb {
                    row[u_lo + j] = band[j * h + y];
                }
                self.row_inv.process_with_scratch(row, scratch);
            },
        );
        out
    }

    /// `log10(1 + |G|)` of the full fft-shifted spectrum from the half spectrum of the rows.
    fn log_spectrum_from_half(&self, half: &[Complex32]) -> Grid<f32> {
        let (w, h) = (self.width, self.height);
        let hw = w / 2 + 1;
        let mut cols = vec![0f32; hw * h]; // column-major log magnitudes
        let scratch_len = self.col_fwd.get_inplace_scratch_len();
        cols.par_chunks_mut(h).enumerate().for_each_init(
            || (vec![Complex32::new(0.0, 0.0); h], vec![Complex32::new(0.0, 0.0); scratch_len]),
            |(buf, scratch), (u, out)| {
                for y in 0..h {
                    buf[y] = half[y * hw + u];
                }
                self.col_fwd.process_with_scratch(buf, scratch);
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

    /// The log-magnitude spectrum of a frame (mean removed), fft-shifted, for display.
    pub fn log_spectrum(&self, frame: &[f32]) -> Grid<f32> {
        let mean = frame.iter().map(|&v| f64::from(v)).sum::<f64>() / frame.len().max(1) as f64;
        let input: Vec<f32> = frame.iter().map(|&v| v - mean as f32).collect();
        let half = self.rows_forward(&input);
        self.log_spectrum_from_half(&half)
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

    #[test]
    fn transpose_round_trip() {
        let d: Vec<u32> = (0..35 * 70).collect();
        let t = transpose(&d, 35, 70);
        assert_eq!(t[3 * 70 + 5], d[5 * 35 + 3]);
        assert_eq!(transpose(&t, 70, 35), d);
    }
}

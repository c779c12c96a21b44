//! Measured error of a reconstruction against the simulator's ground truth.
//!
//! * Phase: the true absolute phase of frequency `f` is `2π f x / W` with `x` from
//!   `truth/projector_x.npy`. A pixel has a **wrong fringe order** when the decoded phase differs
//!   from it by more than π; the RMS phase error is taken over the other pixels, of the error
//!   wrapped to (−π, π].
//! * Theory: for N-step phase shifting with Gaussian noise σ the phase error of a pixel has
//!   standard deviation `sqrt(2/N)·σ/B`; the reported bound is the RMS of that over the same
//!   pixels, from the true `B` (`truth/modulation.npy`). It leaves out the 8-bit rounding of the
//!   camera (σ_q = 1/√12 grey, about +1% at σ = 2).
//! * Depth: RMS of decoded minus true z over compared pixels with correct orders and a finite
//!   decoded depth.
//! * Relative phase: a spatially unwrapped phase (`phase_reference = "relative"` in the
//!   manifest) is right only up to a constant `2πk`; [`evaluate`] first shifts it by the median
//!   `k` against the truth ([`align_relative`]) and reports that `k`; its depth, triangulated
//!   from the unaligned phase, is not compared.
//!
//! This is the one place where a reconstruction meets the truth: the reconstruction itself
//! never reads `truth/`.

use std::f64::consts::{PI, TAU};
use std::path::{Path, PathBuf};

use fringe_recon::io::npy;
use fringe_recon::manifest::{MANIFEST_FILE, Manifest};

use crate::SimError;
use crate::capture::TRUTH_DIR;

/// Ground-truth maps needed for comparisons.
#[derive(Debug, Clone, PartialEq)]
pub struct TruthMaps {
    /// Width.
    pub width: usize,
    /// Height.
    pub height: usize,
    /// True depth, mm (NaN: no surface).
    pub depth: Vec<f32>,
    /// True projector coordinate (NaN: unlit).
    pub projector_x: Vec<f64>,
    /// True modulation B (NaN: unlit).
    pub modulation: Vec<f32>,
}

impl TruthMaps {
    /// Reads `DIR/truth/{depth,projector_x,modulation}.npy`.
    pub fn load(capture_dir: &Path) -> Result<Self, SimError> {
        let dir = capture_dir.join(TRUTH_DIR);
        let read_err = |path: PathBuf| move |source| SimError::Npy { path, source };
        let p = dir.join("depth.npy");
        let (shape, depth) = npy::read::<f32>(&p).map_err(read_err(p))?;
        let p = dir.join("projector_x.npy");
        let (shape_x, projector_x) = npy::read::<f64>(&p).map_err(read_err(p))?;
        let p = dir.join("modulation.npy");
        let (shape_b, modulation) = npy::read::<f32>(&p).map_err(read_err(p))?;
        if shape.len() != 2 || shape != shape_x || shape != shape_b {
            return Err(SimError::TruthShapes {
                dir,
                depth: shape,
                projector_x: shape_x,
                modulation: shape_b,
            });
        }
        Ok(Self { width: shape[1], height: shape[0], depth, projector_x, modulation })
    }
}

/// Errors of a decoded phase (and depth) map.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorStats {
    /// Pixels compared: decoded valid, truly lit, true B ≥ the threshold.
    pub compared: usize,
    /// Pixels the decoder called valid where the truth is unlit or has no surface.
    pub valid_but_unlit: usize,
    /// Pixels with a fringe-order error (|error| > π).
    pub wrong_orders: usize,
    /// `wrong_orders / compared`.
    pub wrong_order_fraction: f64,
    /// RMS phase error over compared pixels with correct orders, rad.
    pub rms_phase_error_rad: f64,
    /// RMS of `sqrt(2/N)·σ/B` over the same pixels, rad.
    pub theory_rms_phase_rad: f64,
    /// RMS depth error over compared pixels with correct orders and decoded depth, mm.
    pub rms_depth_error_mm: Option<f64>,
    /// Pixels in the depth statistic.
    pub depth_compared: usize,
}

impl ErrorStats {
    /// Measured over theoretical RMS phase error.
    pub fn theory_ratio(&self) -> f64 {
        self.rms_phase_error_rad / self.theory_rms_phase_rad
    }
}

/// What to compare.
#[derive(Debug, Clone, Copy)]
pub struct Comparison<'a> {
    /// Decoded absolute phase of frequency `frequency` (NaN invalid).
    pub phase: &'a [f32],
    /// Decoded depth (NaN invalid), if any.
    pub depth: Option<&'a [f32]>,
    /// Frequency of `phase` (periods across the extent).
    pub frequency: u32,
    /// Pattern extent along the phase axis, pixels.
    pub extent: u32,
    /// Phase steps N.
    pub steps: u32,
    /// Gaussian noise σ of the simulation, grey levels.
    pub noise_sigma: f64,
    /// Only pixels with true B at least this are compared (0: all lit pixels).
    pub min_modulation: f64,
}

/// Compares decoded maps with the truth.
///
/// # Panics
/// If the map sizes differ.
pub fn compare(truth: &TruthMaps, c: &Comparison<'_>) -> ErrorStats {
    let n = truth.projector_x.len();
    assert_eq!(c.phase.len(), n, "phase map size differs from the truth");
    if let Some(d) = c.depth {
        assert_eq!(d.len(), n, "depth map size differs from the truth");
    }
    let scale = TAU * f64::from(c.frequency) / f64::from(c.extent);
    let var_k = 2.0 / f64::from(c.steps) * c.noise_sigma * c.noise_sigma;
    let (mut compared, mut unlit, mut wrong, mut good) = (0usize, 0usize, 0usize, 0usize);
    let (mut se, mut st, mut sd, mut nd) = (0.0, 0.0, 0.0, 0usize);
    for i in 0..n {
        let phi = f64::from(c.phase[i]);
        if !phi.is_finite() {
            continue;
        }
        let x = truth.projector_x[i];
        let b = f64::from(truth.modulation[i]);
        if !(x.is_finite() && b.is_finite()) {
            unlit += 1;
            continue;
        }
        if b < c.min_modulation {
            continue;
        }
        compared += 1;
        let e = phi - scale * x;
        if e.abs() > PI {
            wrong += 1;
            continue;
        }
        good += 1;
        se += e * e;
        st += var_k / (b * b);
        if let Some(d) = c.depth {
            let dz = f64::from(d[i]) - f64::from(truth.depth[i]);
            if dz.is_finite() {
                sd += dz * dz;
                nd += 1;
            }
        }
    }
    let rms = |s: f64, k: usize| if k == 0 { f64::NAN } else { (s / k as f64).sqrt() };
    ErrorStats {
        compared,
        valid_but_unlit: unlit,
        wrong_orders: wrong,
        wrong_order_fraction: if compared == 0 { 0.0 } else { wrong as f64 / compared as f64 },
        rms_phase_error_rad: rms(se, good),
        theory_rms_phase_rad: rms(st, good),
        rms_depth_error_mm: c.depth.map(|_| rms(sd, nd)),
        depth_compared: nd,
    }
}

/// The `2πk` a relative phase map (of `frequency`, NaN invalid) is off from the truth: the
/// median over lit pixels of the rounded difference in periods. Adds it to `phase` and returns
/// `k` (0 when no pixel is comparable).
pub fn align_relative(truth: &TruthMaps, phase: &mut [f32], frequency: u32, extent: u32) -> i64 {
    let scale = TAU * f64::from(frequency) / f64::from(extent);
    let mut ks: Vec<i64> = phase
        .iter()
        .zip(&truth.projector_x)
        .filter(|(p, x)| p.is_finite() && x.is_finite())
        .map(|(&p, &x)| ((scale * x - f64::from(p)) / TAU).round() as i64)
        .collect();
    if ks.is_empty() {
        return 0;
    }
    let mid = ks.len() / 2;
    let k = *ks.select_nth_unstable(mid).1;
    let add = (TAU * k as f64) as f32;
    phase.iter_mut().for_each(|p| *p += add);
    k
}

/// Errors of a written reconstruction folder against its simulated capture's truth.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// Over every valid lit pixel.
    pub all: ErrorStats,
    /// Over pixels whose true B is at least `strong_modulation`.
    pub strong: ErrorStats,
    /// The threshold of `strong`, grey levels.
    pub strong_modulation: f64,
    /// Frequency of the phase map.
    pub frequency: u32,
    /// The phase was relative (spatial unwrapping) and aligned by `aligned_orders · 2π`.
    pub relative: bool,
    /// The `k` of the alignment (0 for an absolute phase).
    pub aligned_orders: i64,
    /// Camera noise σ of the simulation (from `truth.toml`), grey levels.
    pub noise_sigma: f64,
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// Per-pixel phase error after alignment, rad (NaN where not compared).
    pub phase_error: Vec<f32>,
}

fn read_map(path: &Path) -> Result<Vec<f32>, SimError> {
    npy::read::<f32>(path)
        .map(|(_, d)| d)
        .map_err(|source| SimError::Npy { path: path.to_owned(), source })
}

fn missing(path: PathBuf, field: &'static str) -> SimError {
    SimError::MissingField { path, field }
}

/// The manifest fields the evaluation needs: phase frequency and whether it is relative.
fn manifest_phase(recon_dir: &Path) -> Result<(u32, bool), SimError> {
    let m = Manifest::load(recon_dir)?;
    let f = m
        .phase_frequency
        .ok_or_else(|| missing(recon_dir.join(MANIFEST_FILE), "phase_frequency"))?;
    Ok((f, m.is_relative()))
}

/// `noise_sigma` of the capture's `truth/truth.toml`.
fn truth_noise_sigma(capture_dir: &Path) -> Result<f64, SimError> {
    let path = capture_dir.join(TRUTH_DIR).join("truth.toml");
    let text = fringe_recon::io::safe_read::read_text(&path)?;
    let t: toml::Table =
        text.parse().map_err(|source| SimError::Toml { path: path.clone(), source })?;
    t.get("noise_sigma")
        .and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
        .ok_or_else(|| missing(path, "noise_sigma"))
}

/// True modulation (grey levels) above which pixels are "strong": the figures of
/// [`Evaluation::strong`], where the demo and a scan expect no wrong fringe order at σ = 2.
pub const STRONG_MODULATION: f64 = 60.0;

/// Compares the reconstruction folder `recon_dir` (its `phase.npy`, `depth.npy` when present
/// and `reconstruction.json`) with the truth of the capture folder `capture_dir`.
pub fn evaluate(
    recon_dir: &Path,
    capture_dir: &Path,
    strong_modulation: f64,
) -> Result<Evaluation, SimError> {
    let truth = TruthMaps::load(capture_dir)?;
    let spec = fringe_recon::CaptureSpec::load(capture_dir)?;
    let (frequency, relative) = manifest_phase(recon_dir)?;
    let phase_path = recon_dir.join("phase.npy");
    let mut phase = read_map(&phase_path)?;
    if phase.len() != truth.projector_x.len() {
        let (width, height) = (truth.width, truth.height);
        return Err(SimError::MapSize { path: phase_path, pixels: phase.len(), width, height });
    }
    let depth_path = recon_dir.join("depth.npy");
    // The depth of a relative phase is offset by its unknown 2πk: not comparable.
    let depth = if depth_path.is_file() && !relative { Some(read_map(&depth_path)?) } else { None };
    if let Some(d) = depth.as_ref().filter(|d| d.len() != phase.len()) {
        let (width, height) = (truth.width, truth.height);
        return Err(SimError::MapSize { path: depth_path, pixels: d.len(), width, height });
    }
    let extent = spec.pattern.extent();
    let aligned_orders =
        if relative { align_relative(&truth, &mut phase, frequency, extent) } else { 0 };
    let noise_sigma = truth_noise_sigma(capture_dir)?;
    let base = Comparison {
        phase: &phase,
        depth: depth.as_deref(),
        frequency,
        extent,
        steps: spec.pattern.steps,
        noise_sigma,
        min_modulation: 0.0,
    };
    let all = compare(&truth, &base);
    let strong = compare(&truth, &Comparison { min_modulation: strong_modulation, ..base });
    let scale = TAU * f64::from(frequency) / f64::from(extent);
    let phase_error = phase
        .iter()
        .zip(&truth.projector_x)
        .map(|(&p, &x)| (f64::from(p) - scale * x) as f32)
        .collect();
    Ok(Evaluation {
        all,
        strong,
        strong_modulation,
        frequency,
        relative,
        aligned_orders,
        noise_sigma,
        width: truth.width,
        height: truth.height,
        phase_error,
    })
}

/// File name of the evaluation in the reconstruction folder.
pub const EVALUATION_FILE: &str = "evaluation.json";
/// The per-pixel phase error map (f32 `.npy`, rad) in the reconstruction folder.
pub const PHASE_ERROR_NPY: &str = "phase_error.npy";
/// The phase error map as a picture (diverging colours, symmetric about zero).
pub const PHASE_ERROR_PNG: &str = "phase_error.png";

fn stats_json(s: &ErrorStats) -> serde_json::Value {
    serde_json::json!({
        "compared_pixels": s.compared,
        "valid_but_unlit": s.valid_but_unlit,
        "wrong_orders": s.wrong_orders,
        "wrong_order_fraction": s.wrong_order_fraction,
        "rms_phase_error_rad": s.rms_phase_error_rad,
        "theory_rms_phase_rad": s.theory_rms_phase_rad,
        "theory_ratio": s.theory_ratio(),
        "rms_depth_error_mm": s.rms_depth_error_mm,
        "depth_compared_pixels": s.depth_compared,
    })
}

impl Evaluation {
    /// The `evaluation.json` document.
    pub fn to_json(&self, capture_dir: &Path) -> serde_json::Value {
        let mut all = stats_json(&self.all);
        let obj = all.as_object_mut().expect("object");
        obj.insert("capture".into(), capture_dir.display().to_string().into());
        obj.insert("phase_frequency".into(), self.frequency.into());
        obj.insert("noise_sigma".into(), self.noise_sigma.into());
        obj.insert(
            "phase_reference".into(),
            if self.relative { "relative" } else { "absolute" }.into(),
        );
        obj.insert("aligned_orders".into(), self.aligned_orders.into());
        obj.insert("phase_error_map".into(), PHASE_ERROR_NPY.into());
        obj.insert("phase_error_png".into(), PHASE_ERROR_PNG.into());
        let mut strong = stats_json(&self.strong);
        strong
            .as_object_mut()
            .expect("object")
            .insert("min_modulation".into(), self.strong_modulation.into());
        obj.insert("strong_modulation".into(), strong);
        obj.insert(
            "definition".into(),
            "phase error = decoded − 2π·f·x/W against truth/projector_x.npy; theory = RMS of \
             sqrt(2/N)·σ/B with the true B of truth/modulation.npy"
                .into(),
        );
        all
    }

    /// Writes `evaluation.json`, the phase error map (`.npy`) and its picture (`.png`) into the
    /// reconstruction folder `recon_dir`, each atomically.
    pub fn write(&self, recon_dir: &Path, capture_dir: &Path) -> Result<(), SimError> {
        use fringe_viz::{self as viz, Colormap, MapStyle, Range};
        let io = |path: std::path::PathBuf| move |source| SimError::Io { path, source };
        let (w, h) = (self.width, self.height);
        let npy_bytes = npy::encode(&[h, w], &self.phase_error);
        let style = MapStyle::new(Colormap::Diverging, "phase error", "rad")
            .with_title(&format!("Phase error vs. ground truth, f = {}", self.frequency))
            .with_range(Range::Symmetric);
        let png = viz::render_map(&self.phase_error, w, h, &style)
            .and_then(|img| viz::encode_png(&img))
            .map_err(|source| SimError::Picture {
                path: recon_dir.join(PHASE_ERROR_PNG),
                source,
            })?;
        let json = serde_json::to_vec_pretty(&self.to_json(capture_dir)).expect("json serialises");
        for (name, bytes) in
            [(PHASE_ERROR_NPY, npy_bytes), (PHASE_ERROR_PNG, png), (EVALUATION_FILE, json)]
        {
            let path = recon_dir.join(name);
            fringe_recon::io::atomic_write(&path, &bytes).map_err(io(path))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_orders_and_rms() {
        let truth = TruthMaps {
            width: 4,
            height: 1,
            depth: vec![500.0; 4],
            projector_x: vec![100.0, 200.0, f64::NAN, 300.0],
            modulation: vec![80.0, 80.0, f32::NAN, 40.0],
        };
        let s = TAU * 73.0 / 912.0;
        let phase =
            [(s * 100.0 + 0.01) as f32, (s * 200.0 - TAU) as f32, 1.0, (s * 300.0 - 0.02) as f32];
        let depth = [500.1f32, 400.0, 1.0, 499.8];
        let c = Comparison {
            phase: &phase,
            depth: Some(&depth),
            frequency: 73,
            extent: 912,
            steps: 4,
            noise_sigma: 2.0,
            min_modulation: 0.0,
        };
        let st = compare(&truth, &c);
        assert_eq!((st.compared, st.wrong_orders, st.valid_but_unlit), (3, 1, 1));
        assert!((st.rms_phase_error_rad - (0.0005f64 / 2.0).sqrt()).abs() < 1e-4);
        let want = ((0.5 * 4.0 / 6400.0 + 0.5 * 4.0 / 1600.0) / 2.0f64).sqrt();
        assert!((st.theory_rms_phase_rad - want).abs() < 1e-12);
        assert!((st.rms_depth_error_mm.unwrap() - (0.025f64).sqrt()).abs() < 1e-4);
        let st = compare(&truth, &Comparison { min_modulation: 60.0, ..c });
        assert_eq!(st.compared, 2);
    }
}

//! Writing a simulated capture folder with its ground truth.
//!
//! ```text
//! DIR/capture.toml            [pattern] + [images] (+ [source] simulator = "fringe-sim", …,
//!                             + [gray] with a Gray code)
//! DIR/f{f}_s{k}.png           the frames, frequency-major, step-minor
//! DIR/gray_b{b}[_inv].png     with a Gray code: its bit patterns and inverses, MSB first
//! DIR/rig.toml                the exact rig
//! DIR/truth/depth.npy         f32 H×W camera-frame z, mm (NaN: ray hits nothing)
//! DIR/truth/projector_x.npy   f64 H×W projector coordinate along the phase axis (NaN: not lit)
//! DIR/truth/modulation.npy    f32 H×W true B, grey levels (NaN: not lit)
//! DIR/truth/points.ply        the surface points seen by the camera (quality = true B)
//! DIR/truth/truth.toml        parameters and B statistics (TruthInfo)
//! ```
//!
//! A new folder is built under a temporary sibling name and renamed into place; into an
//! existing folder every file is written atomically, the old `capture.toml` removed first and
//! the new one written last.

use std::path::{Path, PathBuf};

use fringe_recon::capture::{CAPTURE_FILE, CaptureSpec, ImagesSpec, RIG_FILE};
use fringe_recon::io::out_dir::StagedDir;
use fringe_recon::io::{atomic_write, npy, ply};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::SimError;
use crate::render::{Simulator, Truth};

/// Name of the ground-truth sub-folder.
pub const TRUTH_DIR: &str = "truth";

/// Statistics of the true modulation `B` over lit pixels, grey levels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModulationStats {
    /// Smallest B.
    pub min: f64,
    /// 5th percentile.
    pub p05: f64,
    /// Median.
    pub median: f64,
    /// Mean.
    pub mean: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Largest B.
    pub max: f64,
}

/// `truth/truth.toml`: what was simulated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthInfo {
    /// Scene name.
    pub scene: String,
    /// Gaussian read noise, grey levels.
    pub noise_sigma: f64,
    /// Projector gamma.
    pub gamma: f64,
    /// Noise seed.
    pub seed: u64,
    /// Whether shot noise was added.
    pub shot_noise: bool,
    /// Electrons at grey 255 (shot noise).
    pub full_well: f64,
    /// Defocus blur, camera pixels.
    pub blur_sigma: f64,
    /// Ambient light fraction.
    pub ambient: f64,
    /// Camera gain, grey levels per unit light.
    pub gain: f64,
    /// `analytic` or `pixels`.
    pub sampling: String,
    /// Bits of the displayed patterns (pixel sampling).
    pub bit_depth: u8,
    /// Camera width, height.
    pub camera: [u32; 2],
    /// Fraction of camera pixels whose ray hits a surface.
    pub hit_fraction: f64,
    /// Fraction of camera pixels that see a lit surface.
    pub lit_fraction: f64,
    /// Definition of `modulation` (for readers of the file).
    pub modulation_note: String,
    /// True B statistics over lit pixels.
    pub modulation: ModulationStats,
}

impl TruthInfo {
    /// Reads `DIR/truth/truth.toml`.
    pub fn load(capture_dir: &Path) -> Result<Self, SimError> {
        let path = capture_dir.join(TRUTH_DIR).join("truth.toml");
        let text = fringe_recon::io::safe_read::read_text(&path)?;
        toml::from_str(&text).map_err(|source| SimError::Toml { path, source })
    }
}

/// Summary of a written capture.
#[derive(Debug, Clone, PartialEq)]
pub struct Written {
    /// The capture description (with the `[gray]` table of a Gray code written with the
    /// frames).
    pub spec: CaptureSpec,
    /// The ground-truth parameters.
    pub info: TruthInfo,
}

fn stats(values: &mut [f32]) -> ModulationStats {
    if values.is_empty() {
        return ModulationStats { min: 0.0, p05: 0.0, median: 0.0, mean: 0.0, p95: 0.0, max: 0.0 };
    }
    values.sort_unstable_by(f32::total_cmp);
    let q = |p: f64| f64::from(values[((values.len() - 1) as f64 * p).round() as usize]);
    let mean = values.iter().map(|&v| f64::from(v)).sum::<f64>() / values.len() as f64;
    ModulationStats { min: q(0.0), p05: q(0.05), median: q(0.5), mean, p95: q(0.95), max: q(1.0) }
}

impl Simulator {
    /// The ground-truth parameters of this simulation.
    pub fn truth_info(&self, truth: &Truth) -> TruthInfo {
        let o = self.options();
        let mut b: Vec<f32> = truth.modulation.iter().copied().filter(|v| v.is_finite()).collect();
        let n = truth.depth.len().max(1) as f64;
        TruthInfo {
            scene: self.scene().name.clone(),
            noise_sigma: o.noise_sigma,
            gamma: o.gamma,
            seed: o.seed,
            shot_noise: o.shot_noise,
            full_well: o.full_well,
            blur_sigma: o.blur_sigma,
            ambient: o.ambient,
            gain: o.gain,
            sampling: o.sampling.name().to_owned(),
            bit_depth: self.patterns().bit_depth,
            camera: [self.rig().camera.width, self.rig().camera.height],
            hit_fraction: truth.depth.iter().filter(|z| z.is_finite()).count() as f64 / n,
            lit_fraction: truth.lit_fraction(),
            modulation_note: "first-harmonic amplitude B of I = A + B cos(phase), grey levels, \
                              before blur and noise, over lit pixels"
                .to_owned(),
            modulation: stats(&mut b),
        }
    }

    /// The `capture.toml` description of a simulated capture.
    pub fn capture_spec(&self) -> CaptureSpec {
        let set = self.patterns();
        let files = set
            .frequencies
            .iter()
            .flat_map(|&f| (0..set.steps).map(move |k| CaptureSpec::default_file_name(f, k)))
            .collect();
        CaptureSpec {
            pattern: self.pattern_spec(),
            images: ImagesSpec { files },
            gray: self.gray().cloned(),
        }
    }

    /// Writes `DIR/truth/` (depth, projector coordinate, modulation, points, truth.toml) and
    /// `DIR/rig.toml` for `truth`, each file atomically.
    pub fn write_truth(&self, dir: &Path, truth: &Truth, info: &TruthInfo) -> Result<(), SimError> {
        let io = |path: PathBuf| move |source| SimError::Io { path, source };
        let staging = dir;
        let truth_dir = staging.join(TRUTH_DIR);
        std::fs::create_dir_all(&truth_dir).map_err(io(truth_dir.clone()))?;
        let shape = [truth.height, truth.width];
        let p = truth_dir.join("depth.npy");
        npy::write(&p, &shape, &truth.depth).map_err(io(p))?;
        let p = truth_dir.join("projector_x.npy");
        npy::write(&p, &shape, &truth.projector_x).map_err(io(p))?;
        let p = truth_dir.join("modulation.npy");
        npy::write(&p, &shape, &truth.modulation).map_err(io(p))?;
        let p = truth_dir.join("points.ply");
        let comment = format!(
            "fringe-sim ground truth, scene {}, camera frame, mm\nquality = true modulation B (0 = shadow)",
            info.scene
        );
        ply::write(&p, &truth.points, &comment).map_err(io(p))?;
        let p = truth_dir.join("truth.toml");
        let text = format!(
            "# fringe-sim ground truth (see truth/*.npy, truth/points.ply)\n{}",
            toml::to_string(&info).expect("truth info serialises")
        );
        atomic_write(&p, text.as_bytes()).map_err(io(p))?;
        let p = staging.join(RIG_FILE);
        atomic_write(&p, self.rig().to_toml().as_bytes()).map_err(io(p))?;
        Ok(())
    }

    /// The `[source]` table of a simulated capture's `capture.toml`.
    pub fn source_toml(&self) -> String {
        let o = self.options();
        format!(
            "[source]\nsimulator = \"fringe-sim\"\nscene = \"{}\"\nseed = {}\nnoise_sigma = {:?}\ngamma = {:?}\nsampling = \"{}\"\n",
            self.scene().name,
            o.seed,
            o.noise_sigma,
            o.gamma,
            o.sampling.name()
        )
    }

    /// Renders every frame and writes the capture folder with its ground truth to `dir`.
    pub fn write_capture(&self, dir: &Path) -> Result<Written, SimError> {
        let spec = self.capture_spec();
        let truth = self.truth();
        let info = self.truth_info(&truth);
        let manifest = format!("{}\n{}", spec.to_toml(), self.source_toml());
        write_folder(dir, CAPTURE_FILE, |staging| {
            let io = |path: PathBuf| move |source| SimError::Io { path, source };
            spec.images.files.par_iter().enumerate().try_for_each(|(i, name)| {
                let path = staging.join(name);
                let png = fringe_recon::patterns::encode_png(&self.render(i))
                    .map_err(|source| SimError::Encode { path: path.clone(), source })?;
                atomic_write(&path, &png).map_err(io(path.clone()))
            })?;
            let gray_files = spec.gray.as_ref().map_or(&[][..], |g| &g.files[..]);
            gray_files.par_iter().enumerate().try_for_each(|(j, name)| {
                let path = staging.join(name);
                let png = fringe_recon::patterns::encode_png(&self.render_gray(j))
                    .map_err(|source| SimError::Encode { path: path.clone(), source })?;
                atomic_write(&path, &png).map_err(io(path.clone()))
            })?;
            self.write_truth(staging, &truth, &info)?;
            let p = staging.join(CAPTURE_FILE);
            atomic_write(&p, manifest.as_bytes()).map_err(io(p))
        })?;
        Ok(Written { spec, info })
    }
}

/// Fills folder `dir` through `fill(staging)` and puts it in place as a whole
/// ([`StagedDir`]): a failed run leaves the previous folder as it was. An existing `dir` must
/// be empty or hold `marker` (a folder this simulator wrote: `capture.toml`, `calib.toml`),
/// so no other folder is ever replaced.
pub fn write_folder(
    dir: &Path,
    marker: &str,
    fill: impl FnOnce(&Path) -> Result<(), SimError>,
) -> Result<(), SimError> {
    fringe_recon::io::out_dir::check_output_dir(dir, &[], marker)?;
    let staged = StagedDir::new(dir)?;
    fill(staged.path())?;
    Ok(staged.commit()?)
}

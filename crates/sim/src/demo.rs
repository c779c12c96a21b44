//! The figures of `fringe demo`: what the built-in scan was, how accurate its reconstruction is
//! against the ground truth, as printed and as `demo.json`.

use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Duration;

use fringe_recon::patterns::PatternSet;
use fringe_recon::pipeline::ReconstructSummary;
use serde_json::json;

use crate::eval::{ErrorStats, Evaluation};
use crate::{SimError, TruthInfo};

pub use crate::eval::STRONG_MODULATION;

/// The lines printed before the demo runs: the scene, the rig and the patterns.
pub fn intro([w, h]: [u32; 2], noise: f64) -> String {
    format!(
        "fringe demo: a complete structured-light scan on the built-in virtual rig\n  \
         scene     smooth bust-like relief on a reference plane 555 mm from the camera\n  \
         rig       DLP4500 projector (912x1140) 175 mm beside a {w}x{h} camera, toed in 17.5°\n  \
         patterns  frequencies 73, 64, 56 (heterodyne beats 9, 8, 1), 4 phase steps = 12 frames; \
         camera noise σ = {noise} grey levels\n"
    )
}

/// One finished demo run.
#[derive(Debug)]
pub struct DemoRun<'a> {
    /// The output folder (`capture/`, `reconstruction/`, `demo.json`).
    pub out: PathBuf,
    /// The camera size, columns and rows.
    pub camera: [u32; 2],
    /// The patterns.
    pub set: &'a PatternSet,
    /// Camera noise σ, grey levels.
    pub noise: f64,
    /// Noise seed.
    pub seed: u64,
    /// What the simulator wrote.
    pub info: &'a TruthInfo,
    /// The reconstruction's summary.
    pub summary: &'a ReconstructSummary,
    /// The errors against the truth.
    pub eval: &'a Evaluation,
    /// Seconds spent tracing, rendering and writing, reconstructing.
    pub times: [Duration; 3],
}

impl DemoRun<'_> {
    /// The figures, machine-readable.
    pub fn json(&self) -> serde_json::Value {
        let (all, strong) = (&self.eval.all, &self.eval.strong);
        let [trace, write, recon] = self.times.map(|t| t.as_secs_f64());
        json!({
            "scene": "demo",
            "camera": self.camera,
            "frequencies": self.set.frequencies,
            "steps": self.set.steps,
            "noise_sigma": self.noise,
            "seed": self.seed,
            "valid_fraction": self.summary.valid_fraction,
            "points": self.summary.points,
            "compared_pixels": all.compared,
            "rms_phase_error_rad": all.rms_phase_error_rad,
            "theory_rms_phase_rad": all.theory_rms_phase_rad,
            "theory_ratio": all.theory_ratio(),
            "rms_depth_error_mm": all.rms_depth_error_mm,
            "wrong_orders": all.wrong_orders,
            "wrong_order_fraction": all.wrong_order_fraction,
            "valid_but_unlit": all.valid_but_unlit,
            "strong_modulation": {
                "min_modulation": STRONG_MODULATION,
                "compared_pixels": strong.compared,
                "wrong_orders": strong.wrong_orders,
                "rms_phase_error_rad": strong.rms_phase_error_rad,
                "theory_rms_phase_rad": strong.theory_rms_phase_rad,
            },
            "seconds": { "trace": trace, "render_and_write": write, "reconstruct": recon },
            "capture": "capture",
            "reconstruction": "reconstruction",
        })
    }

    /// Writes `OUT/demo.json` atomically.
    pub fn write(&self) -> Result<PathBuf, SimError> {
        let path = self.out.join("demo.json");
        let io = |source| SimError::Io { path: path.clone(), source };
        let bytes = serde_json::to_vec_pretty(&self.json()).map_err(|e| io(e.into()))?;
        fringe_recon::io::atomic_write(&path, &bytes).map_err(io)?;
        Ok(path)
    }
}

impl fmt::Display for DemoRun<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (info, s) = (self.info, self.summary);
        let [trace, write, recon] = self.times;
        writeln!(
            f,
            "\n  simulated in {:.1} s (true modulation B: median {:.0}, 5–95% {:.0}–{:.0} grey levels), reconstructed in {:.1} s",
            (trace + write).as_secs_f64(),
            info.modulation.median,
            info.modulation.p05,
            info.modulation.p95,
            recon.as_secs_f64()
        )?;
        let rest = match s.valid_fraction < 0.9995 {
            true => " (the rest is in projector shadow, outside the pattern or too dark)",
            false => "",
        };
        writeln!(f, "  valid pixels: {:.1}% of the image{rest}", 100.0 * s.valid_fraction)?;
        accuracy(f, &self.eval.all, &self.eval.strong)?;
        for w in &s.warnings {
            writeln!(f, "  note: {w}")?;
        }
        files(f, &self.out)
    }
}

/// The accuracy lines.
fn accuracy(f: &mut fmt::Formatter<'_>, all: &ErrorStats, strong: &ErrorStats) -> fmt::Result {
    writeln!(f, "\nAccuracy against the ground truth, over {} valid lit pixels:", all.compared)?;
    writeln!(
        f,
        "  RMS phase error (f = 73)     {:.4} rad   theory sqrt(2/N)·σ/B = {:.4} rad, ratio {:.2}",
        all.rms_phase_error_rad,
        all.theory_rms_phase_rad,
        all.theory_ratio()
    )?;
    match all.rms_depth_error_mm {
        Some(d) => writeln!(f, "  RMS depth error              {d:.4} mm")?,
        None => {
            writeln!(f, "  RMS depth error              (no depth: the capture has no rig.toml)")?
        }
    }
    writeln!(
        f,
        "  wrong fringe orders          {} pixels ({:.4}%); where B ≥ {STRONG_MODULATION:.0}: {} of {}",
        all.wrong_orders,
        100.0 * all.wrong_order_fraction,
        strong.wrong_orders,
        strong.compared
    )?;
    if all.valid_but_unlit > 0 {
        writeln!(
            f,
            "  ({} pixels were decoded where the truth says the projector does not reach)",
            all.valid_but_unlit
        )?;
    }
    Ok(())
}

/// The list of files written.
fn files(f: &mut fmt::Formatter<'_>, out: &Path) -> fmt::Result {
    let d = out.display();
    writeln!(f, "\nFiles:")?;
    writeln!(f, "  {d}/capture/          the simulated frames, capture.toml, rig.toml and truth/")?;
    writeln!(
        f,
        "  {d}/reconstruction/   phase.npy, modulation.npy, mask.png, phase.png, depth.npy, points.ply (MeshLab, CloudCompare, Open3D)"
    )?;
    writeln!(f, "  {d}/demo.json         these figures")?;
    writeln!(f, "Next: `fringe report {d}/reconstruction` writes an HTML report of every step.")
}

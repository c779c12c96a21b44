//! `fringe demo`: the main job on the built-in simulated rig.
//!
//! Simulates the `demo` scene (a smooth bust on a reference plane) with the paper's parameters
//! (frequencies 73/64/56, four phase steps), reconstructs it with the three-frequency heterodyne
//! decoder, and prints the error against the ground truth (`fringe_sim::eval`, also written as
//! `reconstruction/evaluation.json`). Layout of the output folder:
//!
//! ```text
//! OUT/capture/          capture.toml, f73_s0.png … f56_s3.png, rig.toml, truth/
//! OUT/reconstruction/   phase.npy, modulation.npy, mask.png, phase.png, modulation.png,
//!                       depth.npy, points.ply, intermediate/, reconstruction.json,
//!                       evaluation.json, phase_error.npy, phase_error.png
//! OUT/demo.json         the printed figures, machine-readable
//! ```

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context;
use fringe_recon::patterns::PatternSet;
use fringe_recon::plan::{Request, reconstruct};
use fringe_sim::eval::{ErrorStats, evaluate};
use fringe_sim::{SceneKind, SimOptions};
use serde_json::json;

use fringe_sim::args::SimArgs;

use crate::{Bar, simulate};

/// Modulation above which the issue requires zero wrong fringe orders (at σ = 2).
const STRONG_MODULATION: f64 = 60.0;

/// Arguments of `fringe demo`.
#[derive(Debug, clap::Args)]
pub struct Cmd {
    /// Output folder (capture/, reconstruction/, demo.json).
    #[arg(long, default_value = "demo-out")]
    pub out: PathBuf,
    #[command(flatten)]
    pub sim: SimArgs,
}

impl Cmd {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        let capture = self.out.join("capture");
        let recon = self.out.join("reconstruction");
        let camera = self.sim.camera;
        let set = PatternSet::default();
        let options = SimOptions {
            noise_sigma: self.sim.noise,
            seed: self.sim.seed,
            ..SimOptions::default()
        };
        options.check()?;
        println!("fringe demo: a complete structured-light scan on the built-in virtual rig");
        println!("  scene     smooth bust-like relief on a reference plane 555 mm from the camera");
        println!(
            "  rig       DLP4500 projector (912x1140) 175 mm beside a {camera} camera, toed in 17.5°"
        );
        println!(
            "  patterns  frequencies 73, 64, 56 (heterodyne beats 9, 8, 1), 4 phase steps = 12 frames; camera noise σ = {} grey levels",
            self.sim.noise
        );

        let (written, [trace, write]) = simulate(
            || {
                Ok(fringe_sim::builtin(
                    SceneKind::Demo,
                    camera.width,
                    camera.height,
                    set.clone(),
                    options.clone(),
                )?)
            },
            &capture,
        )?;

        let t = std::time::Instant::now();
        // The demo ends by pointing at `fringe report`, which shows the intermediate maps.
        let mut request = Request::default();
        request.options.intermediates = true;
        let summary = reconstruct(&capture, &recon, request, &mut Bar::new())
            .with_context(|| format!("reconstructing {}", capture.display()))?;
        let t_recon = t.elapsed();

        let eval = evaluate(&recon, &capture, STRONG_MODULATION)?;
        eval.write(&recon, &capture)?;
        let (all, strong) = (&eval.all, &eval.strong);
        print_summary(&self.out, &written.info, all, strong, [trace, write, t_recon], &summary);
        let report = json!({
            "scene": "demo",
            "camera": [camera.width, camera.height],
            "frequencies": set.frequencies,
            "steps": set.steps,
            "noise_sigma": self.sim.noise,
            "seed": self.sim.seed,
            "valid_fraction": summary.valid_fraction,
            "points": summary.points,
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
            "seconds": {
                "trace": trace.as_secs_f64(),
                "render_and_write": write.as_secs_f64(),
                "reconstruct": t_recon.as_secs_f64(),
            },
            "capture": "capture",
            "reconstruction": "reconstruction",
        });
        let path = self.out.join("demo.json");
        let bytes = serde_json::to_vec_pretty(&report).expect("json serialises");
        fringe_recon::io::atomic_write(&path, &bytes)
            .with_context(|| format!("writing {}", path.display()))?;
        Ok(())
    }
}

fn print_summary(
    out: &Path,
    info: &fringe_sim::TruthInfo,
    all: &ErrorStats,
    strong: &ErrorStats,
    [trace, write, recon]: [Duration; 3],
    summary: &fringe_recon::pipeline::ReconstructSummary,
) {
    println!(
        "\n  simulated in {:.1} s (true modulation B: median {:.0}, 5–95% {:.0}–{:.0} grey levels), reconstructed in {:.1} s",
        (trace + write).as_secs_f64(),
        info.modulation.median,
        info.modulation.p05,
        info.modulation.p95,
        recon.as_secs_f64()
    );
    let rest = if summary.valid_fraction < 0.9995 {
        " (the rest is in projector shadow, outside the pattern or too dark)"
    } else {
        ""
    };
    println!("  valid pixels: {:.1}% of the image{rest}", 100.0 * summary.valid_fraction);
    println!("\nAccuracy against the ground truth, over {} valid lit pixels:", all.compared);
    println!(
        "  RMS phase error (f = 73)     {:.4} rad   theory sqrt(2/N)·σ/B = {:.4} rad, ratio {:.2}",
        all.rms_phase_error_rad,
        all.theory_rms_phase_rad,
        all.theory_ratio()
    );
    match all.rms_depth_error_mm {
        Some(d) => println!("  RMS depth error              {d:.4} mm"),
        None => println!("  RMS depth error              (no depth: the capture has no rig.toml)"),
    }
    println!(
        "  wrong fringe orders          {} pixels ({:.4}%); where B ≥ {STRONG_MODULATION:.0}: {} of {}",
        all.wrong_orders,
        100.0 * all.wrong_order_fraction,
        strong.wrong_orders,
        strong.compared
    );
    if all.valid_but_unlit > 0 {
        println!(
            "  ({} pixels were decoded where the truth says the projector does not reach)",
            all.valid_but_unlit
        );
    }
    for w in &summary.warnings {
        println!("  note: {w}");
    }
    let d = out.display();
    println!("\nFiles:");
    println!("  {d}/capture/          the simulated frames, capture.toml, rig.toml and truth/");
    println!(
        "  {d}/reconstruction/   phase.npy, modulation.npy, mask.png, phase.png, depth.npy, points.ply (MeshLab, CloudCompare, Open3D)"
    );
    println!("  {d}/demo.json         these figures");
    println!("Next: `fringe report {d}/reconstruction` writes an HTML report of every step.");
}

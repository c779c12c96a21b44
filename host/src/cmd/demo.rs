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

use std::path::PathBuf;

use anyhow::Context;
use fringe_recon::patterns::PatternSet;
use fringe_recon::plan::{Request, reconstruct};
use fringe_sim::demo;
use fringe_sim::eval::evaluate;
use fringe_sim::{SceneKind, SimOptions};

use fringe_sim::args::SimArgs;

use crate::term::{Bar, simulate};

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
        let size = [camera.width, camera.height];
        print!("{}", demo::intro(size, self.sim.noise));
        let (written, [trace, write]) = simulate(
            || {
                let (w, h) = (camera.width, camera.height);
                Ok(fringe_sim::builtin(SceneKind::Demo, w, h, set.clone(), options.clone())?)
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
        let eval = evaluate(&recon, &capture, demo::STRONG_MODULATION)?;
        eval.write(&recon, &capture)?;
        let run = demo::DemoRun {
            out: self.out.clone(),
            camera: size,
            set: &set,
            noise: self.sim.noise,
            seed: self.sim.seed,
            info: &written.info,
            summary: &summary,
            eval: &eval,
            times: [trace, write, t_recon],
        };
        print!("{run}");
        run.write()?;
        Ok(())
    }
}

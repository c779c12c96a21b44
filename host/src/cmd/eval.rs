//! `fringe eval RECONSTRUCTION CAPTURE`: errors of a reconstruction against the ground truth of
//! its simulated capture (`fringe_sim::eval`), written to `RECONSTRUCTION/evaluation.json` with
//! a phase error map (`phase_error.npy`, `phase_error.png`) for the report.

use std::path::PathBuf;

use anyhow::Context;
use fringe_sim::eval::{EVALUATION_FILE, Evaluation, STRONG_MODULATION, evaluate};

/// Arguments of `fringe eval`.
#[derive(Debug, clap::Args)]
pub struct Cmd {
    /// Reconstruction folder (`fringe reconstruct --out`).
    pub reconstruction: PathBuf,
    /// The simulated capture folder it was reconstructed from (with `truth/`).
    pub capture: PathBuf,
}

impl Cmd {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        let e = evaluate(&self.reconstruction, &self.capture, STRONG_MODULATION)
            .with_context(|| format!("evaluating {}", self.reconstruction.display()))?;
        e.write(&self.reconstruction, &self.capture)
            .with_context(|| format!("writing into {}", self.reconstruction.display()))?;
        print_evaluation(&e);
        println!("written: {}", self.reconstruction.join(EVALUATION_FILE).display());
        Ok(())
    }
}

/// Prints the figures of an evaluation.
pub fn print_evaluation(e: &Evaluation) {
    let a = &e.all;
    if e.relative {
        println!(
            "relative phase (spatial unwrapping): aligned to the truth by {} periods",
            e.aligned_orders
        );
    }
    println!(
        "RMS phase error (f = {}) {:.5} rad, theory sqrt(2/N)·σ/B {:.5} rad (ratio {:.2}), over {} pixels",
        e.frequency,
        a.rms_phase_error_rad,
        a.theory_rms_phase_rad,
        a.theory_ratio(),
        a.compared
    );
    if let Some(d) = a.rms_depth_error_mm {
        println!("RMS depth error {d:.4} mm");
    }
    println!(
        "wrong fringe orders {} ({:.4}%); where true B ≥ {:.0}: {} of {}",
        a.wrong_orders,
        100.0 * a.wrong_order_fraction,
        e.strong_modulation,
        e.strong.wrong_orders,
        e.strong.compared
    );
}

//! `fringe scan`: capture (`OUT/capture/`) then reconstruct (`OUT/reconstruction/`), one
//! progress display per stage. On the virtual rig (`--rig sim`) the capture holds `truth/`
//! and the scan prints its error against it, as `fringe demo` does.

use std::path::PathBuf;

use anyhow::Context;
use fringe_capture::CaptureOptions;
use fringe_capture::scan::{evaluate, reconstruct};
use fringe_capture::session::{self, Hooks};
use fringe_sim::eval::STRONG_MODULATION;

use fringe_capture::args::{PatternFlags, RigFlags, request};

use crate::term::{Bar, INTERRUPTED, catch_interrupts};

/// Arguments of `fringe scan`.
#[derive(Debug, clap::Args)]
pub struct Cmd {
    /// Output folder (capture/, reconstruction/).
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub rig: RigFlags,
    #[command(flatten)]
    pub patterns: PatternFlags,
}

impl Cmd {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        let req = request(&self.patterns, &self.rig)?;
        let capture = self.out.join("capture");
        let recon = self.out.join("reconstruction");
        catch_interrupts();
        println!(
            "fringe scan: virtual rig (DLPC350 emulator + simulated camera on TRIG_OUT_1), scene {}, seed {}",
            req.rig.scene, req.rig.seed
        );
        let mut bar = Bar::new();
        let mut note = bar.printer();
        let hooks = Hooks {
            faults: &self.rig.sim_fault,
            pace: self.rig.pace(),
            options: CaptureOptions {
                retries: self.rig.retries,
                interrupt: Some(&INTERRUPTED),
                ..Default::default()
            },
            progress: &mut bar,
            note: &mut note,
        };
        let done = session::start(&req, &capture, hooks)
            .with_context(|| format!("capturing into {}", capture.display()))?;
        print!("{done}");
        let mut bar = Bar::new();
        let summary = reconstruct(&capture, &recon, &mut bar)
            .with_context(|| format!("reconstructing {}", capture.display()))?;
        println!(
            "  reconstructed: {:.1}% valid pixels, {} points into {}",
            100.0 * summary.valid_fraction,
            summary.points,
            recon.display()
        );
        let e = evaluate(&capture, &recon)?;
        println!(
            "  against the truth: RMS phase error {:.4} rad, theory {:.4} rad, ratio {:.2}; wrong orders where B ≥ {STRONG_MODULATION:.0}: {} of {}",
            e.all.rms_phase_error_rad,
            e.all.theory_rms_phase_rad,
            e.all.theory_ratio(),
            e.strong.wrong_orders,
            e.strong.compared
        );
        if let Some(d) = e.all.rms_depth_error_mm {
            println!("  RMS depth error {d:.4} mm");
        }
        Ok(())
    }
}

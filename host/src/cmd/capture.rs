//! `fringe capture`: a hardware-triggered synchronized capture into a capture folder.
//!
//! Plans the sequence and the camera timing with the planner, loads it, arms the camera,
//! starts the projector, receives and verifies one frame per pattern and writes
//! `OUT.partial/` (frames, `frames.jsonl`), then `capture.toml` last and renames it to `OUT`.
//! `--resume OUT.partial` completes an interrupted capture, `--discard OUT.partial` removes it.

use std::path::PathBuf;

use anyhow::Context;
use fringe_capture::CaptureOptions;
use fringe_capture::session::{self, Hooks};

use fringe_capture::args::{PatternFlags, RigFlags, request};

use crate::term::{Bar, INTERRUPTED, catch_interrupts};

/// Arguments of `fringe capture`.
#[derive(Debug, clap::Args)]
pub struct Cmd {
    /// Output capture folder (built as OUT.partial/, renamed when complete).
    #[arg(long, required_unless_present_any = ["resume", "discard"])]
    pub out: Option<PathBuf>,
    /// Complete an interrupted capture OUT.partial (its request is read from the folder).
    #[arg(long, conflicts_with_all = ["out", "discard"])]
    pub resume: Option<PathBuf>,
    /// Remove an interrupted capture OUT.partial.
    #[arg(long, conflicts_with = "out")]
    pub discard: Option<PathBuf>,
    #[command(flatten)]
    pub rig: RigFlags,
    #[command(flatten)]
    pub patterns: PatternFlags,
}

impl Cmd {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        if let Some(partial) = &self.discard {
            fringe_capture::store::discard(partial)?;
            println!("removed {}", partial.display());
            return Ok(());
        }
        catch_interrupts();
        let mut bar = Bar::new();
        let mut note = bar.printer();
        let hooks = |progress, note| Hooks {
            faults: &self.rig.sim_fault,
            pace: self.rig.pace(),
            options: CaptureOptions {
                retries: self.rig.retries,
                interrupt: Some(&INTERRUPTED),
                ..Default::default()
            },
            progress,
            note,
        };
        let done = match (&self.resume, &self.out) {
            (Some(partial), _) => {
                println!("fringe capture: resuming {}", partial.display());
                session::resume(partial, hooks(&mut bar, &mut note))
                    .with_context(|| format!("resuming {}", partial.display()))?
            }
            (None, Some(out)) => {
                let req = request(&self.patterns, &self.rig)?;
                println!(
                    "fringe capture: {} patterns on the virtual rig (scene {}, seed {})",
                    req.prepare()?.files.len(),
                    req.rig.scene,
                    req.rig.seed
                );
                session::start(&req, out, hooks(&mut bar, &mut note))
                    .with_context(|| format!("capturing into {}", out.display()))?
            }
            (None, None) => {
                anyhow::bail!("give --out DIR, --resume DIR.partial or --discard DIR.partial")
            }
        };
        print!("{done}");
        Ok(())
    }
}

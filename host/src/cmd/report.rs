//! `fringe report OUT`: the teaching report of a reconstruction — a self-contained HTML page
//! (`OUT/report.html`) with every intermediate labelled by the paper's equation, PNGs of every
//! panel (`OUT/report/NN_kind.png`) and a WebGL point-cloud viewer.

use std::path::PathBuf;

use anyhow::Context as _;
use fringe_report::{ReportOptions, build};

/// Arguments of `fringe report`.
#[derive(Debug, clap::Args)]
pub struct Cmd {
    /// The OUT folder written by `fringe reconstruct` (holds reconstruction.json).
    pub out: PathBuf,
    /// The HTML file to write [default: OUT/report.html].
    #[arg(long = "out", value_name = "FILE")]
    pub html: Option<PathBuf>,
    /// Most points in the 3-D view (evenly subsampled).
    #[arg(long, default_value_t = 200_000, value_name = "N")]
    pub max_points: usize,
    /// Longest side of a map panel in pixels (larger maps are block-averaged).
    #[arg(long, default_value_t = 1024, value_name = "PX")]
    pub panel_size: usize,
    /// Open the page in the desktop's browser afterwards (xdg-open).
    #[arg(long)]
    pub open: bool,
}

impl Cmd {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        let opts = ReportOptions {
            html: self.html.clone(),
            max_points: self.max_points,
            panel_side: self.panel_size,
            ..ReportOptions::default()
        };
        let summary =
            build(&self.out, &opts).with_context(|| format!("report of {}", self.out.display()))?;
        for note in &summary.notes {
            eprintln!("note: {note}");
        }
        println!(
            "wrote {} ({:.1} MB, {} panels, {} of {} points in the 3-D view)",
            summary.html.display(),
            summary.html_bytes as f64 / 1e6,
            summary.pngs.len(),
            summary.points_shown,
            summary.points_total
        );
        if let Some(dir) = summary.pngs.first().and_then(|p| p.parent()) {
            println!("panel PNGs in {}", dir.display());
        }
        if self.open {
            match std::process::Command::new("xdg-open").arg(&summary.html).status() {
                Ok(s) if s.success() => {}
                Ok(s) => eprintln!(
                    "note: xdg-open exited with {s}; open {} by hand",
                    summary.html.display()
                ),
                Err(e) => eprintln!(
                    "note: cannot run xdg-open ({e}); open {} by hand",
                    summary.html.display()
                ),
            }
        }
        Ok(())
    }
}

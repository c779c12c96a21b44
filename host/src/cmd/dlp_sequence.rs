//! `fringe dlp sequence` (not yet implemented).

/// Arguments of `fringe dlp sequence`.
#[derive(Debug, clap::Args)]
pub struct Cmd {}

impl Cmd {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        anyhow::bail!("`fringe dlp sequence` is not implemented yet")
    }
}

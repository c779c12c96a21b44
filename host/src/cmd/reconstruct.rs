//! `fringe reconstruct` (not yet implemented).

/// Arguments of `fringe reconstruct`.
#[derive(Debug, clap::Args)]
pub struct Cmd {}

impl Cmd {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        anyhow::bail!("`fringe reconstruct` is not implemented yet")
    }
}

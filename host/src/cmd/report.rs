//! `fringe report` (not yet implemented).

/// Arguments of `fringe report`.
#[derive(Debug, clap::Args)]
pub struct Cmd {}

impl Cmd {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        anyhow::bail!("`fringe report` is not implemented yet")
    }
}

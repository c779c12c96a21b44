//! `fringe bench` (not yet implemented).

/// Arguments of `fringe bench`.
#[derive(Debug, clap::Args)]
pub struct Cmd {}

impl Cmd {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        anyhow::bail!("`fringe bench` is not implemented yet")
    }
}

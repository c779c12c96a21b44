//! `fringe firmware` (not yet implemented).

/// Arguments of `fringe firmware`.
#[derive(Debug, clap::Args)]
pub struct Cmd {}

impl Cmd {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        anyhow::bail!("`fringe firmware` is not implemented yet")
    }
}

//! `fringe simulate` (not yet implemented).

/// Arguments of `fringe simulate`.
#[derive(Debug, clap::Args)]
pub struct Cmd {}

impl Cmd {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        anyhow::bail!("`fringe simulate` is not implemented yet")
    }
}

//! `fringe patterns` (not yet implemented).

/// Arguments of `fringe patterns`.
#[derive(Debug, clap::Args)]
pub struct Cmd {}

impl Cmd {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        anyhow::bail!("`fringe patterns` is not implemented yet")
    }
}

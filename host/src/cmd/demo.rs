//! `fringe demo` (not yet implemented).

/// Arguments of `fringe demo`.
#[derive(Debug, clap::Args)]
pub struct Cmd {}

impl Cmd {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        anyhow::bail!("`fringe demo` is not implemented yet")
    }
}

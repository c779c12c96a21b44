//! `fringe dlp`: talk to the DLPC350 (real projector over USB HID, or the emulator).

use clap::Subcommand;

/// Arguments of `fringe dlp`.
#[derive(Debug, clap::Args)]
pub struct Cmd {
    #[command(subcommand)]
    command: DlpCommand,
}

#[derive(Debug, Subcommand)]
enum DlpCommand {
    /// Plan, validate and send a pattern sequence.
    Sequence(super::dlp_sequence::Cmd),
}

impl Cmd {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        match self.command {
            DlpCommand::Sequence(c) => c.run(),
        }
    }
}

//! `fringe turntable home|goto DEG|status`: drive the turntable controller over its serial
//! port (or the controller simulator, `--sim`).

use anyhow::Context;
use fringe_protocol::link::Status;
use fringe_rig::turntable::{self, SimController, SimOptions, Turntable, status_deg};

/// Turntable commands.
#[derive(Debug, clap::Args)]
pub struct Cmd {
    /// Serial port of the controller (e.g. /dev/ttyACM0).
    #[arg(long, required_unless_present = "sim", conflicts_with = "sim")]
    port: Option<String>,
    /// Use the controller simulator (the firmware core on a pseudo-terminal) instead.
    #[arg(long)]
    sim: bool,
    #[command(subcommand)]
    action: Action,
}

#[derive(Debug, clap::Subcommand)]
enum Action {
    /// Energise the motor and find the home switch (angle zero).
    Home,
    /// Turn to an absolute angle in degrees, the short way.
    Goto {
        /// Target angle, degrees (taken modulo 360).
        #[arg(allow_hyphen_values = true)]
        deg: f64,
    },
    /// Print position and state.
    Status,
}

impl Cmd {
    /// Runs the command.
    pub fn run(self) -> anyhow::Result<()> {
        if self.sim {
            let (_sim, mut tt) = SimController::spawn(SimOptions::default())?;
            // The simulator starts unhomed at power-up, like a board: home it for goto.
            if matches!(self.action, Action::Goto { .. }) {
                tt.home()?;
            }
            return act(&mut tt, &self.action);
        }
        let port = self.port.as_deref().unwrap_or_default();
        let mut tt = turntable::open_serial(port)?;
        act(&mut tt, &self.action)
    }
}

fn act(tt: &mut impl Turntable, action: &Action) -> anyhow::Result<()> {
    let info = tt.hello().context("turntable hello")?;
    println!(
        "controller: {} firmware {}.{}.{} link v{}",
        info.board, info.firmware.major, info.firmware.minor, info.firmware.patch, info.protocol
    );
    let status = match action {
        Action::Home => tt.home()?,
        Action::Goto { deg } => tt.goto_deg(*deg)?,
        Action::Status => tt.status()?,
    };
    print_status(&status);
    Ok(())
}

fn print_status(s: &Status) {
    println!(
        "angle {:.4}°  position {} / {} microsteps per turn  homed {}  enabled {}  triggers {} (camera {})",
        status_deg(s),
        s.position_steps,
        s.steps_per_rev,
        s.homed,
        s.enabled,
        s.triggers,
        s.camera_triggers
    );
}

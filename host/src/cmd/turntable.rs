//! `fringe turntable home|goto DEG|status`: drive the turntable controller over its serial
//! port (or the controller simulator, `--sim`). `fringe turntable calibrate`: the rotation axis
//! from a scan of a sphere target, stored in `rig.toml`.

use anyhow::Context;
use fringe_protocol::link::Status;
use fringe_rig::turntable::{self, SimController, SimOptions, Turntable, status_deg};

/// Turntable commands.
#[derive(Debug, clap::Args)]
pub struct Cmd {
    /// Serial port of the controller (e.g. /dev/ttyACM0).
    #[arg(long, conflicts_with = "sim")]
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
    /// Estimate the rotation axis from a multi-angle scan of a sphere target
    /// (`SCAN/angle_NNN/view.ply`) and store it as `[turntable]` in the rig file.
    Calibrate {
        /// The scan folder.
        #[arg(long)]
        scan: std::path::PathBuf,
        /// The rig file to update (created when missing).
        #[arg(long)]
        rig: std::path::PathBuf,
        /// Nominal sphere radius, mm (speeds up and guards the search).
        #[arg(long)]
        radius: Option<f64>,
        /// Inlier distance from the sphere surface, mm.
        #[arg(long, default_value_t = 0.3)]
        tol: f64,
    },
}

impl Cmd {
    /// Runs the command.
    pub fn run(self) -> anyhow::Result<()> {
        if let Action::Calibrate { scan, rig, radius, tol } = &self.action {
            return calibrate(scan, rig, *radius, *tol);
        }
        if self.sim {
            let (_sim, mut tt) = SimController::spawn(SimOptions::default())?;
            // The simulator starts unhomed at power-up, like a board: home it for goto.
            if matches!(self.action, Action::Goto { .. }) {
                tt.home()?;
            }
            return act(&mut tt, &self.action);
        }
        let Some(port) = self.port.as_deref() else {
            anyhow::bail!("give the controller's serial port with --port PATH, or --sim");
        };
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
        Action::Status | Action::Calibrate { .. } => tt.status()?,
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

fn calibrate(
    scan: &std::path::Path,
    rig: &std::path::Path,
    radius: Option<f64>,
    tol: f64,
) -> anyhow::Result<()> {
    if !(tol > 0.0 && tol.is_finite()) {
        anyhow::bail!("--tol {tol} must be a positive number of mm");
    }
    let views = fringe_merge::read_scan(scan)?;
    let fit = fringe_merge::calibrate_from_views(&views, radius, tol)
        .with_context(|| format!("axis from {} views in {}", views.len(), scan.display()))?;
    fringe_merge::store_axis(rig, &fit)?;
    let (p, d) = (fit.axis.point, fit.axis.dir);
    println!(
        "axis through ({:.3}, {:.3}, {:.3}) mm along ({:.5}, {:.5}, {:.5}); sphere centres on a \
         {:.2} mm circle, RMS {:.4} mm; written to {}",
        p.x,
        p.y,
        p.z,
        d.x,
        d.y,
        d.z,
        fit.radius,
        fit.rms_mm,
        rig.display()
    );
    Ok(())
}

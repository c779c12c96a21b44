//! `fringe studio`: the measurement studio, a web interface served on loopback.

use std::net::IpAddr;
use std::path::PathBuf;

use fringe_studio::source::SimParams;
use fringe_studio::{Config, DEFAULT_PORT, RigChoice};

use fringe_sim::args::CameraSize;

/// Arguments of `fringe studio`.
#[derive(Debug, clap::Args)]
pub struct Cmd {
    /// `sim` for the simulated rig, or a RIG.toml of a real rig.
    #[arg(long, default_value = "sim")]
    pub rig: String,
    /// A capture folder to open: its frames are the live view and scans reconstruct it.
    #[arg(long)]
    pub open: Option<PathBuf>,
    /// Port (0 picks a free one and prints it).
    #[arg(long, default_value_t = DEFAULT_PORT)]
    pub port: u16,
    /// Expose the studio on this address (e.g. 0.0.0.0) instead of 127.0.0.1 only; a random
    /// access token is then required and printed in the URL.
    #[arg(long)]
    pub listen: Option<IpAddr>,
    /// Folder of the scans (one sub-folder per scan; created when missing).
    #[arg(long, default_value = "fringe-scans")]
    pub scans: PathBuf,
    /// Simulated camera size WIDTHxHEIGHT.
    #[arg(long, default_value = "1280x1024")]
    pub camera: CameraSize,
}

impl Cmd {
    /// Runs the subcommand (until interrupted).
    pub fn run(self) -> anyhow::Result<()> {
        let rig = if self.rig == "sim" {
            RigChoice::Sim(SimParams {
                width: self.camera.width,
                height: self.camera.height,
                ..SimParams::default()
            })
        } else {
            RigChoice::Real(PathBuf::from(&self.rig))
        };
        let config = Config {
            rig,
            open: self.open,
            scans: self.scans,
            port: self.port,
            listen: self.listen,
        };
        if config.bind().1 {
            eprintln!(
                "warning: the studio is exposed on {}: anyone who can reach this address and has the URL below can drive the rig",
                config.bind().0.ip()
            );
        }
        config.serve(|running| {
            println!("fringe studio on {}", running.url);
            println!("listening on {} (Ctrl-C stops)", running.addr);
        })?;
        Ok(())
    }
}

//! What `fringe studio` was asked to serve, resolved before anything is opened.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::PathBuf;

use crate::error::StudioError;
use crate::guard::random_token;
use crate::paths::Roots;
use crate::server::{Rig, Running, start};
use crate::source::{CameraSettings, CaptureSource, SimParams, SimSource};

/// Default port.
pub const DEFAULT_PORT: u16 = 8350;

/// The camera to use.
#[derive(Debug, Clone, PartialEq)]
pub enum RigChoice {
    /// The simulated rig.
    Sim(SimParams),
    /// A real rig described by this `rig.toml`.
    Real(PathBuf),
}

/// A studio request from the command line.
#[derive(Debug, Clone)]
pub struct Config {
    /// Camera.
    pub rig: RigChoice,
    /// Capture folder to open (its frames become the live view; scans reconstruct it).
    pub open: Option<PathBuf>,
    /// Scans folder.
    pub scans: PathBuf,
    /// Port (0: any free one).
    pub port: u16,
    /// Address to expose on instead of 127.0.0.1 (then an access token is required).
    pub listen: Option<IpAddr>,
}

impl Config {
    /// The socket address to bind and whether a token is needed.
    pub fn bind(&self) -> (SocketAddr, bool) {
        match self.listen {
            Some(ip) if !ip.is_loopback() => (SocketAddr::new(ip, self.port), true),
            Some(ip) => (SocketAddr::new(ip, self.port), false),
            None => (SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), self.port), false),
        }
    }

    /// Opens the camera and the folders.
    pub fn open_rig(&self) -> Result<(Rig, Roots), StudioError> {
        let roots = Roots::new(&self.scans, self.open.as_deref())?;
        let rig = match (&roots.open, &self.rig) {
            (Some(dir), _) => Rig::Other(Box::new(CaptureSource::open(dir)?)),
            (None, RigChoice::Sim(p)) => {
                Rig::Sim(Box::new(SimSource::new(p.clone(), CameraSettings::default())?))
            }
            (None, RigChoice::Real(path)) => {
                return Err(StudioError::param(
                    "rig",
                    format!(
                        "{}: this build has no camera driver to attach to a real rig; use --rig sim or --open CAPTURE_DIR",
                        path.display()
                    ),
                ));
            }
        };
        Ok((rig, roots))
    }

    /// Serves until the process ends; `ready` is called with the running server first.
    pub fn serve(&self, ready: impl FnOnce(&Running)) -> Result<(), StudioError> {
        let (rig, roots) = self.open_rig()?;
        let (addr, needs_token) = self.bind();
        let token = needs_token.then(random_token);
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .map_err(|e| StudioError::io(PathBuf::from("tokio runtime"), e))?;
        rt.block_on(async move {
            let running = start(addr, token, roots, rig).await?;
            ready(&running);
            running.wait().await.map_err(|e| StudioError::io(PathBuf::from(addr.to_string()), e))
        })
    }
}

//! `fringe calibrate`: estimate a rig's `rig.toml` from a calibration folder.
//!
//! * `fringe calibrate CALIB --out rig.toml` calibrates an existing folder;
//! * `fringe calibrate --rig sim --out rig.toml [--poses 15 --noise 1]` simulates a folder first
//!   (next to `--out`, or in `CALIB` when given), with its truth, then calibrates it and prints
//!   the errors against the truth;
//! * `fringe calibrate --rig RIG.toml --out rig.toml` is the guided capture: pose by pose, a
//!   live frame, the corners found in it (or why not) and the image coverage so far, each
//!   found pose captured into `CALIB` (or a folder next to `--out`), then the calibration. This
//!   build runs it with the simulated camera (`[devices.camera] backend = "sim"`), the board
//!   moved through `--poses` poses by a simulated user, on the rig of `RIG.toml`.
//!
//! The report goes next to the output: `calibration.txt` and `calibration.html`. Nothing is
//! written when the calibration fails.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use fringe_calib::board::Board;
use fringe_calib::model::DistortionModel;
use fringe_calib::{CalibFolder, CalibOptions, calibrate, guided, report};
use fringe_recon::io::atomic_write;
use fringe_recon::rig::Addressing;

/// Arguments of `fringe calibrate`.
#[derive(Debug, clap::Args)]
pub struct Cmd {
    /// The calibration folder (pose_*/board.png, vertical/, horizontal/, calib.toml).
    pub calib: Option<PathBuf>,
    /// Where to write the estimated rig.toml.
    #[arg(long)]
    pub out: PathBuf,
    /// `sim` to simulate the folder first, or a real rig's RIG.toml for the guided capture.
    #[arg(long)]
    pub rig: Option<String>,
    /// Board inner corners COLSxROWS when the folder has no calib.toml.
    #[arg(long)]
    pub board: Option<String>,
    /// Square side of --board, mm.
    #[arg(long, default_value_t = 20.0)]
    pub square: f64,
    /// Simulated poses (with --rig sim).
    #[arg(long, default_value_t = 15)]
    pub poses: usize,
    /// Simulated camera noise σ, grey levels (with --rig sim).
    #[arg(long, default_value_t = 1.0)]
    pub noise: f64,
    /// Simulated camera WIDTHxHEIGHT (with --rig sim).
    #[arg(long, default_value = "1280x1024")]
    pub camera: fringe_sim::args::CameraSize,
    /// Noise seed (with --rig sim).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Projector column addressing: native (912 on the DLP4500) or doubled (1824).
    #[arg(long, default_value = "native")]
    pub addressing: Addressing,
    /// Distortion terms estimated for both devices: none, k1k2, k1k2p1p2, k1k2p1p2k3.
    #[arg(long, default_value = "k1k2p1p2")]
    pub distortion: DistortionModel,
    /// Drop poses whose board is not found instead of refusing the folder.
    #[arg(long)]
    pub skip_failed: bool,
}

impl Cmd {
    /// Runs the command.
    pub fn run(self) -> anyhow::Result<()> {
        let board = match &self.board {
            Some(b) => {
                Some(Board::from_args(b, self.square).context("invalid --board or --square")?)
            }
            None => None,
        };
        let mut truth = None;
        let dir = match self.rig.as_deref() {
            Some("sim") => {
                let dir = self.calib.clone().unwrap_or_else(|| sibling(&self.out, "_calib"));
                let sim = fringe_sim::calib::CalibSim {
                    poses: self.poses,
                    noise_sigma: self.noise,
                    seed: self.seed,
                    ..Default::default()
                };
                let rig = fringe_sim::setup::default_rig(self.camera.width, self.camera.height);
                eprintln!("simulating {} poses into {}", self.poses, dir.display());
                truth = Some(sim.write(&rig, &dir)?);
                dir
            }
            Some(rig) => self.guided(Path::new(rig), board.as_ref())?,
            None => {
                self.calib.clone().context("give the calibration folder CALIB, or --rig sim")?
            }
        };
        let folder = CalibFolder::open(&dir, board)?;
        let mut opts = CalibOptions {
            camera_model: self.distortion,
            projector_model: self.distortion,
            skip_failed: self.skip_failed,
            ..Default::default()
        };
        opts.decode.addressing = self.addressing;
        let cal = calibrate(&folder, &opts)?;
        let mut summary = report::summary(&cal);
        if let Some(t) = &truth {
            let corners: Vec<Vec<[f64; 2]>> = cal.poses.iter().map(|p| p.camera.clone()).collect();
            let scale = cal.rig.addressing().column_scale();
            let e = t.compare(&cal.rig.rig, scale, &corners, &folder.board.points());
            summary.push_str(&format!(
                "{e}, camera reprojection RMS {:.4} px\n",
                report::total_rms(&cal, true)
            ));
        }
        print!("{summary}");
        let out_dir = match self.out.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_owned(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&out_dir).with_context(|| out_dir.display().to_string())?;
        let stem = self.out.file_stem().and_then(|s| s.to_str()).unwrap_or("rig");
        for (name, text) in [
            (format!("{stem}.calibration.txt"), summary),
            (format!("{stem}.calibration.html"), report::html(&cal)),
        ] {
            let p = out_dir.join(name);
            atomic_write(&p, text.as_bytes()).with_context(|| p.display().to_string())?;
        }
        atomic_write(&self.out, cal.rig.to_toml().as_bytes())
            .with_context(|| self.out.display().to_string())?;
        eprintln!("wrote {}", self.out.display());
        Ok(())
    }
}

impl Cmd {
    /// The guided capture with the rig of `rig_path`: pose by pose, live corner detection and
    /// coverage feedback, into `CALIB` (or a folder next to `--out`). Returns the folder.
    fn guided(&self, rig_path: &Path, board: Option<&Board>) -> anyhow::Result<PathBuf> {
        use fringe_rig::devices::{CameraBackend, DevicesConfig};
        let file = fringe_recon::rig::RigFile::load(rig_path)?;
        let devices = DevicesConfig::load(rig_path)?;
        if devices.camera.backend != CameraBackend::Sim {
            bail!(
                "guided capture needs a live camera: this build drives the guided loop with the simulated camera only ([devices.camera] backend = \"sim\"), not the {} camera of {}; capture the poses with `fringe capture` and run `fringe calibrate CALIB --out {}`",
                devices.camera.backend.name(),
                rig_path.display(),
                self.out.display()
            );
        }
        let board = match board {
            Some(b) => b.clone(),
            None => Board::checkerboard(9, 7, self.square).context("invalid --square")?,
        };
        if board.kind != fringe_calib::BoardKind::Checkerboard {
            bail!("the simulated camera shows a checkerboard: give --board COLSxROWS --square MM");
        }
        let dir = self.calib.clone().unwrap_or_else(|| sibling(&self.out, "_calib"));
        if dir.exists() {
            bail!("{} exists: the guided capture writes a new folder", dir.display());
        }
        let sim = fringe_sim::calib::CalibSim {
            poses: self.poses,
            noise_sigma: self.noise,
            seed: self.seed,
            cols: board.cols,
            rows: board.rows,
            square_mm: board.pitch(),
            ..Default::default()
        };
        sim.check()?;
        let mut source = fringe_sim::guided::SimulatedUser::new(sim, file.rig);
        eprintln!(
            "guided capture on the simulated camera of {}: {} poses of a {}x{} board into {}",
            rig_path.display(),
            self.poses,
            board.cols,
            board.rows,
            dir.display()
        );
        let opts = guided::GuidedOptions { poses: self.poses, max_frames: self.poses + 10 };
        guided::run(&mut source, &dir, &board, &opts, &mut |m| eprintln!("  {m}"))?;
        Ok(dir)
    }
}

/// `path` with `suffix` appended to its file stem, as a folder next to it.
fn sibling(path: &Path, suffix: &str) -> PathBuf {
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("rig");
    path.with_file_name(format!("{stem}{suffix}"))
}

//! `fringe simulate`: render a capture on the virtual rig, with ground truth.
//!
//! Writes `OUT/capture.toml`, the frames `f{f}_s{k}.png`, `OUT/rig.toml` and
//! `OUT/truth/{depth.npy, projector_x.npy, modulation.npy, points.ply, truth.toml}`
//! (see `fringe_sim::capture`). With `--gray`, also the Gray-code frames `gray_b{b}[_inv].png`
//! rendered through the same rig, and their `[gray]` table.

use std::path::PathBuf;

use fringe_recon::rig::Rig;
use fringe_sim::args::SimArgs;
use fringe_sim::{Sampling, SceneKind, SimOptions, Simulator};

use crate::term::simulate;

use fringe_sim::pattern_args::{PatternArgs, gray_summary, orientation_name};

/// Arguments of `fringe simulate`.
#[derive(Debug, clap::Args)]
pub struct Cmd {
    /// Scene: plane, sphere, steps (box with steps) or demo (smooth bust-like relief).
    #[arg(long)]
    pub scene: SceneKind,
    /// Output capture folder.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub sim: SimArgs,
    /// Projector gamma: emitted light = (value/255)^gamma.
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    pub gamma: f64,
    /// Pre-compensate the displayed patterns for this projector gamma (recorded in capture.toml).
    #[arg(long, allow_hyphen_values = true)]
    pub pattern_gamma: Option<f64>,
    /// Add shot noise (variance = signal · 255 / full well).
    #[arg(long)]
    pub shot_noise: bool,
    /// Electrons at grey level 255, for --shot-noise.
    #[arg(long, default_value_t = 10_000.0, allow_hyphen_values = true)]
    pub full_well: f64,
    /// Defocus blur σ, camera pixels (0: none).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub blur: f64,
    /// Ambient light as a fraction of full projector light.
    #[arg(long, default_value_t = 0.03, allow_hyphen_values = true)]
    pub ambient: f64,
    /// Camera gain: grey levels for full projector light on a white surface at normal incidence.
    #[arg(long, default_value_t = 200.0, allow_hyphen_values = true)]
    pub gain: f64,
    /// Uniform albedo 0–1 instead of the scene's own.
    #[arg(long, allow_hyphen_values = true)]
    pub albedo: Option<f64>,
    /// `analytic` (continuous sinusoid at the sub-pixel projector coordinate) or `pixels`
    /// (the actual pattern images at --bit-depth, DMD pixels piecewise constant, each camera
    /// pixel averaging the DMD pixels its footprint covers).
    #[arg(long, default_value = "analytic")]
    pub sampling: Sampling,
    /// Simulate this rig (rig.toml) instead of the default DLP4500 rig; --camera is then ignored.
    #[arg(long)]
    pub rig: Option<PathBuf>,
    #[command(flatten)]
    pub pattern: PatternArgs,
}

impl Cmd {
    /// The simulator these flags describe.
    pub fn simulator(&self) -> anyhow::Result<Simulator> {
        let rig = match &self.rig {
            Some(path) => Rig::load(path)?,
            None => fringe_sim::setup::default_rig(self.sim.camera.width, self.sim.camera.height),
        };
        let set = self.pattern.set(rig.projector.width, rig.projector.height, self.pattern_gamma);
        set.check()?;
        let gray = self.pattern.gray_spec(&set)?;
        let options = SimOptions {
            noise_sigma: self.sim.noise,
            shot_noise: self.shot_noise,
            full_well: self.full_well,
            gamma: self.gamma,
            gain: self.gain,
            ambient: self.ambient,
            albedo: self.albedo,
            blur_sigma: self.blur,
            seed: self.sim.seed,
            sampling: self.sampling,
        };
        options.check()?;
        let scene =
            fringe_sim::Scene::builtin(self.scene, fringe_sim::setup::REFERENCE_DISTANCE_MM);
        let sim = Simulator::new(scene, rig, set, options)?;
        Ok(match gray {
            Some(g) => sim.with_gray(g)?,
            None => sim,
        })
    }

    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        let (written, [trace, write]) = simulate(|| self.simulator(), &self.out)?;
        let i = &written.info;
        println!(
            "simulated scene '{}' on a {}x{} camera: {} frames ({} fringes, frequencies {:?}, {} steps){}, noise σ {} grey, seed {}",
            i.scene,
            i.camera[0],
            i.camera[1],
            written.spec.images.files.len(),
            orientation_name(written.spec.pattern.orientation),
            written.spec.pattern.frequencies,
            written.spec.pattern.steps,
            written.spec.gray.as_ref().map(gray_summary).unwrap_or_default(),
            i.noise_sigma,
            i.seed
        );
        println!(
            "lit {:.1}% of pixels, true modulation B median {:.0} (5–95%: {:.0}–{:.0}) grey levels; traced in {:.2} s, rendered and written in {:.2} s",
            100.0 * i.lit_fraction,
            i.modulation.median,
            i.modulation.p05,
            i.modulation.p95,
            trace.as_secs_f64(),
            write.as_secs_f64()
        );
        println!("capture folder: {} (ground truth in truth/)", self.out.display());
        Ok(())
    }
}

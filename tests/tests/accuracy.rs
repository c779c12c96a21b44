//! End-to-end accuracy on the virtual rig: simulate → `plan::reconstruct` → compare with the
//! ground truth.
//!
//! * zero noise: triangulated depth of a plane and a sphere within 0.05 mm RMS;
//! * σ = 2 grey levels, Gaussian noise only: RMS unwrapped phase error of the highest frequency
//!   within 10% of `sqrt(2/N)·σ/B` (per pixel from the true B), and no wrong fringe order on
//!   valid pixels where B ≥ 60.

use std::path::Path;

use fringe_recon::io::npy;
use fringe_recon::patterns::PatternSet;
use fringe_recon::pipeline::{NoProgress, ReconstructSummary};
use fringe_recon::plan::{Request, reconstruct};
use fringe_sim::eval::{Comparison, ErrorStats, TruthMaps, compare};
use fringe_sim::{SceneKind, SimOptions};

struct Run {
    truth: TruthMaps,
    phase: Vec<f32>,
    depth: Vec<f32>,
    noise: f64,
    summary: ReconstructSummary,
}

impl Run {
    fn stats(&self, min_modulation: f64) -> ErrorStats {
        let set = PatternSet::default();
        compare(
            &self.truth,
            &Comparison {
                phase: &self.phase,
                depth: Some(&self.depth),
                frequency: 73,
                extent: set.extent(),
                steps: set.steps,
                noise_sigma: self.noise,
                min_modulation,
            },
        )
    }
}

fn run(kind: SceneKind, camera: (u32, u32), noise: f64) -> Run {
    let dir = tempfile::tempdir().unwrap();
    let capture = dir.path().join("capture");
    let out = dir.path().join("out");
    let opts = SimOptions { noise_sigma: noise, seed: 11, ..SimOptions::default() };
    let sim = fringe_sim::builtin(kind, camera.0, camera.1, PatternSet::default(), opts).unwrap();
    sim.write_capture(&capture).unwrap();
    let summary = reconstruct(&capture, &out, Request::default(), &mut NoProgress).unwrap();
    let read = |p: &Path| npy::read::<f32>(p).unwrap().1;
    let run = Run {
        truth: TruthMaps::load(&capture).unwrap(),
        phase: read(&out.join("phase.npy")),
        depth: read(&out.join("depth.npy")),
        noise,
        summary,
    };
    // The decoder must keep (nearly) every lit pixel valid, else the figures mean little.
    let lit = run.truth.projector_x.iter().filter(|x| x.is_finite()).count();
    let st = run.stats(0.0);
    assert!(st.compared as f64 > 0.9 * lit as f64, "{st:?}");
    run
}

#[test]
fn noiseless_plane_triangulates_within_0_05_mm() {
    let s = run(SceneKind::Plane, (320, 256), 0.0).stats(0.0);
    assert_eq!(s.wrong_orders, 0);
    let rms = s.rms_depth_error_mm.unwrap();
    eprintln!("noiseless plane: depth RMS {rms:.5} mm over {} pixels", s.depth_compared);
    assert!(s.depth_compared > 70_000, "{s:?}");
    assert!(rms < 0.05, "plane depth RMS {rms} mm");
}

#[test]
fn noiseless_sphere_triangulates_within_0_05_mm() {
    let s = run(SceneKind::Sphere, (320, 256), 0.0).stats(0.0);
    assert_eq!(s.wrong_orders, 0, "{s:?}");
    let rms = s.rms_depth_error_mm.unwrap();
    eprintln!("noiseless sphere: depth RMS {rms:.5} mm over {} pixels", s.depth_compared);
    assert!(s.depth_compared > 70_000, "{s:?}");
    assert!(rms < 0.05, "sphere depth RMS {rms} mm");
}

#[test]
fn phase_error_matches_theory_and_orders_are_right_at_sigma_2() {
    // 640×512 of the demo relief: B spans ~45–110, ~3e5 pixels (RMS known to ~0.3%).
    let r = run(SceneKind::Demo, (640, 512), 2.0);
    let all = r.stats(0.0);
    let ratio = all.theory_ratio();
    eprintln!(
        "demo σ=2: rms {:.5} rad, theory {:.5} rad, ratio {ratio:.3}, wrong orders {} of {}; {} unwrapping",
        all.rms_phase_error_rad,
        all.theory_rms_phase_rad,
        all.wrong_orders,
        all.compared,
        r.summary.unwrap
    );
    assert!((0.9..=1.1).contains(&ratio), "measured/theory = {ratio}: {all:?}");

    let strong = r.stats(60.0);
    assert!(strong.compared > 100_000, "{strong:?}");
    assert_eq!(strong.wrong_orders, 0, "wrong fringe orders where B ≥ 60: {strong:?}");
    assert!((0.9..=1.1).contains(&strong.theory_ratio()), "{strong:?}");
}

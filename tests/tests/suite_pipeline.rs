//! The reconstruction methods through the plan on simulated capture folders: the output folder
//! (panels, `ftp` manifest entry) judged by the simulator's truth, and the bad-input errors.

use std::path::Path;

use fringe_recon::ReconError;
use fringe_recon::capture::PatternSpec;
use fringe_recon::patterns::PatternSet;
use fringe_recon::pipeline::{self, Capture, DecodeResult, NoProgress, ReconstructOptions};
use fringe_recon::plan::{Method, Plan, PlanError, Request, SuiteOptions, Unwrap};
use fringe_sim::{SceneKind, SimOptions};

/// Resolves and decodes `c` as `fringe reconstruct` does.
fn decode(
    c: &Capture,
    method: Method,
    unwrap: Unwrap,
    opts: &ReconstructOptions,
    suite: SuiteOptions,
) -> Result<DecodeResult, ReconError> {
    let mut r = Request::default();
    r.method = method;
    r.unwrap = unwrap;
    r.options = opts.clone();
    r.suite = suite;
    Plan::resolve(&c.spec, r)?.decode(c, &mut NoProgress)
}

fn ftp(
    c: &Capture,
    opts: &ReconstructOptions,
    suite: SuiteOptions,
) -> Result<DecodeResult, ReconError> {
    decode(c, Method::Ftp, Unwrap::Auto, opts, suite)
}

fn temporal(c: &Capture, opts: &ReconstructOptions, u: Unwrap) -> Result<DecodeResult, ReconError> {
    decode(c, Method::PhaseShift, u, opts, SuiteOptions::default())
}

fn capture(dir: &Path, freqs: &[u32], steps: u32, sigma: f64) {
    let spec = PatternSpec::dlp4500(freqs, steps);
    let opts = SimOptions { noise_sigma: sigma, seed: 2, ..SimOptions::default() };
    let sim =
        fringe_sim::builtin(SceneKind::Demo, 240, 192, PatternSet::from_spec(&spec), opts).unwrap();
    sim.write_capture(dir).unwrap();
}

fn manifest(out: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(out.join("reconstruction.json")).unwrap()).unwrap()
}

#[test]
fn fused_through_the_pipeline_writes_order_and_confidence_panels() {
    let tmp = tempfile::tempdir().unwrap();
    let (cap, out) = (tmp.path().join("cap"), tmp.path().join("out"));
    capture(&cap, &[73, 64, 56], 4, 2.0);
    // The order and confidence panels are intermediates: written only when asked for.
    let mut opts = ReconstructOptions::default();
    opts.intermediates = true;
    let c = pipeline::load_capture(&cap, None, &mut NoProgress).unwrap();
    let r = temporal(&c, &opts, Unwrap::Fused).unwrap();
    pipeline::finish(&c, r, &out, &opts, &mut NoProgress).unwrap();
    // Judged by the simulator's truth, with the single-frequency bound from the true B.
    let e = fringe_sim::eval::evaluate(&out, &cap, 60.0).unwrap();
    assert_eq!(e.all.wrong_orders, 0, "{e:?}");
    // Fusing 73/64/56 averages three phases: about sqrt(73²/(73²+64²+56²)) ≈ 0.66 of the
    // one-frequency theory.
    let ratio = e.all.theory_ratio();
    eprintln!(
        "fused: RMS {:.5} rad = {ratio:.3} × one-frequency theory",
        e.all.rms_phase_error_rad
    );
    assert!((0.58..0.76).contains(&ratio), "fused/theory {ratio}: {e:?}");
    let m = manifest(&out);
    assert_eq!(m["unwrap"], "fused");
    let kinds: Vec<&str> =
        m["panels"].as_array().unwrap().iter().map(|p| p["kind"].as_str().unwrap()).collect();
    for k in ["wrapped_phase", "fringe_order", "confidence", "background"] {
        assert!(kinds.contains(&k), "{k} missing from {kinds:?}");
    }
    assert!((m["fused"]["noise_sigma"].as_f64().unwrap() - 2.0).abs() < 0.3);
    // The confidence test's shares, at the default wrong-order rate.
    assert_eq!(m["fused"]["max_wrong_rate"], 1e-4);
    let kept = m["fused"]["expected_wrong_share_kept"].as_f64().unwrap();
    assert!((0.0..=1e-4).contains(&kept), "{kept}");
    assert!(m["fused"]["flagged_share"].as_f64().unwrap() < 0.01, "{}", m["fused"]);
    assert!(m["fused"]["expected_wrong_share"].as_f64().is_some());
}

#[test]
fn ftp_through_the_pipeline_writes_spectrum_and_window() {
    let tmp = tempfile::tempdir().unwrap();
    let (cap, out) = (tmp.path().join("cap"), tmp.path().join("out"));
    capture(&cap, &[64], 1, 2.0);
    let mut opts = ReconstructOptions::default();
    opts.intermediates = true;
    let c = pipeline::load_capture(&cap, None, &mut NoProgress).unwrap();
    let r = ftp(&c, &opts, SuiteOptions::default()).unwrap();
    let s = pipeline::finish(&c, r, &out, &opts, &mut NoProgress).unwrap();
    assert!(s.valid_fraction > 0.8);
    let m = manifest(&out);
    assert_eq!(m["method"], "ftp");
    assert_eq!(m["ftp"]["window"]["shape"], "tukey");
    assert_eq!(m["ftp"]["spectrum"], "intermediate/spectrum.npy");
    assert!(out.join("intermediate/spectrum.npy").is_file());
    let (shape, _) =
        fringe_recon::io::npy::read::<f32>(&out.join("intermediate/spectrum.npy")).unwrap();
    assert_eq!(shape, vec![192, 240]);
    // The carrier from the simulator's truth: 64 periods over 912 projector columns times the
    // projector columns per camera pixel along a row, over the 240-pixel-wide image. A spectrum
    // peaks where most pixels' local frequency lies: the mode of that frequency (1-bin histogram).
    let (_, x) = fringe_recon::io::npy::read::<f64>(&cap.join("truth/projector_x.npy")).unwrap();
    let mut counts = vec![0usize; 121];
    for i in (0..192 * 240).filter(|i| i % 240 != 239) {
        let bins = (x[i + 1] - x[i]) * 64.0 / 912.0 * 240.0;
        if bins.is_finite() && bins.abs() < 120.0 {
            counts[bins.abs().round() as usize] += 1;
        }
    }
    let mode = (0..counts.len()).max_by_key(|&b| counts[b]).unwrap();
    let want = mode as f64;
    let u = m["ftp"]["window"]["center"][0].as_f64().unwrap();
    eprintln!("FTP lobe at u = {u} bins, truth's carrier {want:.2} bins");
    assert!((u.abs() - want.abs()).abs() < 0.1 * want.abs() + 1.0, "lobe at {u}, carrier {want}");
}

#[test]
fn bad_inputs_are_clear_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let cap = tmp.path().join("cap");
    capture(&cap, &[64], 1, 2.0);
    let opts = ReconstructOptions::default();
    let mut c = pipeline::load_capture(&cap, None, &mut NoProgress).unwrap();
    // A blank frame.
    if let fringe_recon::frames::FrameData::U8(f) = &mut c.frames.data {
        f[0].fill(128);
    }
    let e = ftp(&c, &opts, SuiteOptions::default()).unwrap_err().to_string();
    assert!(e.contains("blank") && e.contains("f64_s0.png"), "{e}");
    // Noise without fringes: no first-order lobe.
    if let fringe_recon::frames::FrameData::U8(f) = &mut c.frames.data {
        let mut s = 5u32;
        for v in f[0].iter_mut() {
            s = s.wrapping_mul(1_103_515_245).wrapping_add(12345);
            *v = 100 + (s >> 27) as u8;
        }
    }
    let e = ftp(&c, &opts, SuiteOptions::default()).unwrap_err().to_string();
    assert!(e.contains("no first-order lobe"), "{e}");
    // A frame out of range.
    let mut so = SuiteOptions::default();
    so.frame = Some(3);
    let e = ftp(&c, &opts, so).unwrap_err();
    let ReconError::Plan(p) = &e else { panic!("{e}") };
    assert_eq!(p, &PlanError::FrameOutOfRange { option: "frame", index: 3, frames: 1 });
    assert!(e.to_string().contains("frame 3") && e.to_string().contains("has 1"), "{e}");

    // Phase shifting: an unsolvable set and a mask with no valid pixels.
    let cap2 = tmp.path().join("cap2");
    capture(&cap2, &[64, 56, 48], 4, 2.0);
    let c2 = pipeline::load_capture(&cap2, None, &mut NoProgress).unwrap();
    let e = temporal(&c2, &opts, Unwrap::Fused).unwrap_err().to_string();
    assert!(e.contains("factor 8"), "{e}");
    let e = temporal(&c2, &opts, Unwrap::NumberTheoretic).unwrap_err().to_string();
    assert!(e.contains("coprime"), "{e}");
    let mut high = ReconstructOptions::default();
    high.min_modulation = 1000.0;
    let e = temporal(&c2, &high, Unwrap::Fused).unwrap_err();
    assert!(matches!(e, ReconError::BelowModulation { min_modulation: 1000.0 }), "{e}");
    assert!(e.to_string().contains("no valid pixels"), "{e}");
}

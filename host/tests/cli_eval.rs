//! `fringe simulate` → `fringe reconstruct` → `fringe eval` (→ `fringe report`): the
//! reconstruction options and simulator variants, each judged by the simulator's truth with
//! the bound from the true modulation (320×256 cameras).

use std::path::{Path, PathBuf};
use std::process::Command;

fn fringe(args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_fringe")).args(args).output().expect("runs");
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// Simulates `scene` with `extra` flags into `dir/name`.
fn simulate(dir: &Path, name: &str, scene: &str, extra: &[&str]) -> PathBuf {
    let cap = dir.join(name);
    let mut args = vec!["simulate", "--scene", scene, "--out", cap.to_str().unwrap()];
    args.extend(["--camera", "320x256"]);
    args.extend(extra);
    fringe(&args);
    cap
}

/// Reconstructs `cap` with `extra` flags, evaluates it; returns (manifest, evaluation).
fn judge(cap: &Path, name: &str, extra: &[&str]) -> (serde_json::Value, serde_json::Value) {
    let rec = cap.with_file_name(format!("rec-{name}"));
    let (c, r) = (cap.to_str().unwrap(), rec.to_str().unwrap());
    let mut args = vec!["reconstruct", c, "--out", r];
    args.extend(extra);
    fringe(&args);
    fringe(&["eval", r, c]);
    (json(&rec.join("reconstruction.json")), json(&rec.join("evaluation.json")))
}

fn ratio(e: &serde_json::Value) -> f64 {
    e["theory_ratio"].as_f64().unwrap()
}

/// A real reconstruction folder (with its evaluation) makes a report that shows the error map.
#[test]
fn reconstruct_eval_report() {
    let dir = tempfile::tempdir().unwrap();
    let cap = simulate(dir.path(), "cap", "sphere", &[]);
    let (m, e) = judge(&cap, "plain", &[]);
    assert_eq!(m["unwrap"], "heterodyne");
    assert!((0.9..1.1).contains(&ratio(&e)), "{e}");
    assert_eq!(e["strong_modulation"]["wrong_orders"], 0, "{e}");
    let rec = dir.path().join("rec-plain");
    fringe(&["report", rec.to_str().unwrap()]);
    let html = std::fs::read_to_string(rec.join("report.html")).unwrap();
    assert!(html.contains("Phase error vs. ground truth (fringe eval)"), "no error panel");
}

/// Number-theoretic unwrapping of 73/64/56 masks low-confidence pixels and keeps the rest at
/// the phase-shifting bound, with no wrong order where B ≥ 60 (measured: ratio 0.80).
#[test]
fn number_theoretic_unwrapping() {
    let dir = tempfile::tempdir().unwrap();
    let cap = simulate(dir.path(), "cap", "sphere", &[]);
    let (m, e) = judge(&cap, "nt", &["--unwrap", "number-theoretic", "--intermediates"]);
    assert_eq!(m["unwrap"], "number-theoretic");
    // The confidence test keeps the lit pixels (measured: 61% of the image, the sphere and its
    // lit background), with high confidence: a confidence that is always or mostly low fails
    // here, not only a wrong order.
    let valid = m["valid_fraction"].as_f64().unwrap();
    assert!(valid > 0.55, "valid fraction {valid}: {m}");
    let rec = cap.with_file_name("rec-nt");
    let (_, conf) =
        fringe_recon::io::npy::read::<f32>(&rec.join("intermediate/confidence.npy")).unwrap();
    let (_, phase) = fringe_recon::io::npy::read::<f32>(&rec.join("phase.npy")).unwrap();
    let kept: Vec<f32> =
        conf.iter().zip(&phase).filter(|(_, p)| p.is_finite()).map(|(c, _)| *c).collect();
    let high = kept.iter().filter(|&&c| c > 0.5).count() as f64 / kept.len() as f64;
    // Measured: 66% of kept pixels above 0.5 (a constant just above the threshold gives 0).
    assert!(high > 0.5, "only {high} of kept pixels have confidence > 0.5");
    assert!(ratio(&e) < 1.0, "{e}");
    assert_eq!(e["strong_modulation"]["wrong_orders"], 0, "{e}");
    assert!(e["compared_pixels"].as_u64().unwrap() > 40_000, "{e}");
}

/// A projector gamma of 2.2 costs phase accuracy (measured ratio 1.09); estimating it from the
/// harmonics (`--gamma-correct`) or pre-compensating the patterns (`--pattern-gamma`) brings it
/// back to the noise bound (1.01).
#[test]
fn gamma_is_corrected_or_precompensated() {
    let dir = tempfile::tempdir().unwrap();
    let cap = simulate(dir.path(), "g", "plane", &["--gamma", "2.2"]);
    let (_, plain) = judge(&cap, "plain", &[]);
    let (m, corrected) = judge(&cap, "gc", &["--gamma-correct"]);
    let g = m["gamma"]["estimated"].as_f64().unwrap();
    assert!((1.9..2.5).contains(&g), "estimated gamma {g}");
    assert!(ratio(&plain) > 1.05, "{plain}");
    assert!(ratio(&corrected) < 1.04, "{corrected}");
    let pre = simulate(dir.path(), "pg", "plane", &["--gamma", "2.2", "--pattern-gamma", "2.2"]);
    let (_, e) = judge(&pre, "pg", &[]);
    assert!(ratio(&e) < 1.04, "{e}");
}

/// Shot noise adds to the read noise σ = 2 the bound assumes (measured ratio 1.24); pixel
/// sampling of the 8-bit DMD patterns adds their quantisation and pixel steps (measured 3.0).
#[test]
fn shot_noise_and_pixel_sampling_raise_the_error() {
    let dir = tempfile::tempdir().unwrap();
    let shot = simulate(dir.path(), "shot", "plane", &["--shot-noise"]);
    let (_, e) = judge(&shot, "shot", &[]);
    assert!((1.12..1.4).contains(&ratio(&e)), "{e}");
    let pix = simulate(dir.path(), "pix", "plane", &["--sampling", "pixels"]);
    let (_, e) = judge(&pix, "pix", &[]);
    assert!((2.2..4.0).contains(&ratio(&e)), "{e}");
    assert_eq!(e["wrong_orders"], 0, "{e}");
}

/// FTP on one frame of the plane: a relative phase the evaluator aligns, with (almost) every
/// order right; one frame instead of four costs accuracy (measured RMS 0.097 rad).
#[test]
fn ftp_gives_a_relative_phase() {
    let dir = tempfile::tempdir().unwrap();
    let cap = simulate(dir.path(), "cap", "plane", &[]);
    let (m, e) = judge(&cap, "ftp", &["--method", "ftp"]);
    assert_eq!(
        (m["method"].as_str(), m["phase_reference"].as_str()),
        (Some("ftp"), Some("relative"))
    );
    assert_eq!(e["phase_reference"], "relative");
    assert!(e["wrong_order_fraction"].as_f64().unwrap() < 1e-3, "{e}");
    assert!(e["rms_phase_error_rad"].as_f64().unwrap() < 0.15, "{e}");
    assert!(e["rms_depth_error_mm"].is_null(), "{e}");
}

/// Heights above the reference plane (`--reference-plane`, the paper's Fig. 4 model with the
/// rig's `[reference_plane]`) against the simulator's truth `h = L − z` of the sphere scene,
/// whose background is the reference plane; `--height-filter` smooths them (the step between
/// neighbouring pixels shrinks) without moving them.
#[test]
fn reference_plane_heights_match_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let cap = simulate(dir.path(), "cap", "sphere", &[]);
    let (_, z) = fringe_recon::io::npy::read::<f32>(&cap.join("truth/depth.npy")).unwrap();
    // Median and 95th percentile of |h − (L − z)|, the sphere's height, and the median step
    // |h(x+1) − h(x)| between valid neighbours along rows (the noise the filter takes out).
    let heights = |name: &str, extra: &[&str]| -> (f64, f64, f64, f64) {
        let mut args = vec!["--reference-plane"];
        args.extend(extra);
        let (m, _) = judge(&cap, name, &args);
        let l = m["reference_plane"]["distance_mm"].as_f64().unwrap();
        let rec = cap.with_file_name(format!("rec-{name}"));
        let (shape, h) =
            fringe_recon::io::npy::read::<f32>(&rec.join("intermediate/height.npy")).unwrap();
        let mut steps: Vec<f64> = h
            .chunks(shape[1])
            .flat_map(|row| row.windows(2).map(|p| f64::from((p[1] - p[0]).abs())))
            .filter(|d| d.is_finite())
            .collect();
        steps.sort_by(f64::total_cmp);
        let step = steps[steps.len() / 2];
        let mut e = Vec::new();
        let mut top = 0f64;
        for (&h, &z) in h.iter().zip(&z) {
            if h.is_finite() && z.is_finite() {
                let t = l - f64::from(z);
                e.push((f64::from(h) - t).abs());
                top = top.max(t);
            }
        }
        assert!(e.len() > 40_000 && top > 30.0, "{name}: {} pixels, highest {top} mm", e.len());
        e.sort_by(f64::total_cmp);
        (e[e.len() / 2], e[e.len() * 95 / 100], top, step)
    };
    // Measured: median 0.04 mm, 95th percentile 1.7 mm on a 70 mm sphere (the Fig. 4 model is
    // exact only for parallel optical axes; the default rig's projector is toed in).
    let (median, p95, top, step) = heights("rp", &[]);
    eprintln!(
        "reference-plane heights: |error| median {median:.3} mm, p95 {p95:.3} mm ({top:.1} mm \
         sphere), neighbour step {step:.4} mm"
    );
    assert!(median < 0.5 && p95 < 3.0, "median {median} mm, p95 {p95} mm");
    let (median, p95, _, filtered) = heights("rpf", &["--height-filter", "median:2"]);
    eprintln!(
        "with --height-filter median:2: median {median:.3} mm, p95 {p95:.3} mm, neighbour \
         step {filtered:.4} mm"
    );
    assert!(median < 0.5 && p95 < 3.0, "filtered: median {median} mm, p95 {p95} mm");
    // A 5x5 median over noise of this kind cuts the pixel-to-pixel step by half or more.
    assert!(filtered < 0.6 * step, "filter step {filtered} mm vs unfiltered {step} mm");
}

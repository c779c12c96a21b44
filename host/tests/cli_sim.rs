//! `fringe patterns`, `fringe simulate` and `fringe demo` from the command line: outputs,
//! determinism and error messages.

use std::path::Path;
use std::process::{Command, Output};

fn fringe(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fringe")).args(args).output().expect("runs fringe")
}

fn fails_with(args: &[&str], needles: &[&str]) {
    let out = fringe(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} succeeded");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: stderr lacks '{n}': {err}");
    }
}

/// The `reconstruction.json` of the output folder `rec`.
fn manifest(rec: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(rec.join("reconstruction.json")).unwrap()).unwrap()
}

/// `fringe eval REC CAP`: the simulator's evaluation (true B for the bound), as written.
fn evaluation(rec: &Path, cap: &Path) -> serde_json::Value {
    let out = fringe(&["eval", rec.to_str().unwrap(), cap.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(rec.join("phase_error.png").is_file());
    serde_json::from_slice(&std::fs::read(rec.join("evaluation.json")).unwrap()).unwrap()
}

fn grey(path: &Path) -> image::GrayImage {
    image::open(path).unwrap().to_luma8()
}

#[test]
fn patterns_writes_the_formula_and_capture_toml() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("pat");
    let o = out.to_str().unwrap();
    let r = fringe(&["patterns", "--out", o, "--frequencies", "16,15", "--steps", "3"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let toml = std::fs::read_to_string(out.join("capture.toml")).unwrap();
    assert!(toml.contains("frequencies = [16, 15]") && toml.contains("steps = 3"), "{toml}");
    let img = grey(&out.join("f15_s2.png"));
    assert_eq!(img.dimensions(), (912, 1140));
    for x in 0..912u32 {
        let phase =
            std::f64::consts::TAU * 15.0 * f64::from(x) / 912.0 + std::f64::consts::TAU * 2.0 / 3.0;
        let want = (255.0 * (0.5 + 0.5 * phase.cos())).round() as u8;
        assert_eq!(img.get_pixel(x, 700).0[0], want, "x = {x}");
    }
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 7);
}

#[test]
fn patterns_rejects_bad_flags_with_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().join("p");
    let o = o.to_str().unwrap();
    fails_with(&["patterns", "--out", o, "--frequencies", "73,500"], &["500", "Nyquist", "456"]);
    fails_with(
        &["patterns", "--out", o, "--orientation", "horizontal", "--frequencies", "600"],
        &["570", "height"],
    );
    fails_with(&["patterns", "--out", o, "--bit-depth", "9"], &["1..=8"]);
    fails_with(&["patterns", "--out", o, "--steps", "0"], &["steps"]);
    fails_with(&["patterns", "--out", o, "--orientation", "diagonal"], &["vertical", "horizontal"]);
    fails_with(&["patterns", "--out", o, "--shift", "2"], &["shift must be 1 or -1"]);
    assert!(!Path::new(o).exists(), "a rejected run wrote {o}");
}

#[test]
fn simulate_writes_capture_and_truth_deterministically() {
    let dir = tempfile::tempdir().unwrap();
    let sim = |name: &str, seed: &str| {
        let out = dir.path().join(name);
        let r = fringe(&[
            "simulate",
            "--scene",
            "sphere",
            "--out",
            out.to_str().unwrap(),
            "--camera",
            "160x128",
            "--seed",
            seed,
        ]);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        out
    };
    let a = sim("a", "5");
    let b = sim("b", "5");
    let c = sim("c", "6");
    for f in [
        "capture.toml",
        "rig.toml",
        "truth/depth.npy",
        "truth/projector_x.npy",
        "truth/points.ply",
        "truth/truth.toml",
        "f73_s0.png",
        "f56_s3.png",
    ] {
        assert!(a.join(f).is_file(), "missing {f}");
    }
    let bytes = |d: &Path, f: &str| std::fs::read(d.join(f)).unwrap();
    for f in ["f73_s0.png", "f64_s2.png", "truth/depth.npy", "truth/points.ply"] {
        assert_eq!(bytes(&a, f), bytes(&b, f), "{f} differs for the same seed");
    }
    assert_ne!(bytes(&a, "f73_s0.png"), bytes(&c, "f73_s0.png"));
    assert_eq!(grey(&a.join("f73_s1.png")).dimensions(), (160, 128));
    let truth = std::fs::read_to_string(a.join("truth/truth.toml")).unwrap();
    for key in ["scene = \"sphere\"", "noise_sigma = 2.0", "gamma = 1.0", "seed = 5"] {
        assert!(truth.contains(key), "truth.toml lacks {key}: {truth}");
    }
    // depth.npy is float32 128×160, projector_x.npy float64.
    let depth = bytes(&a, "truth/depth.npy");
    assert!(String::from_utf8_lossy(&depth[..128]).contains("'descr': '<f4'"));
    assert!(String::from_utf8_lossy(&depth[..128]).contains("(128, 160)"));
    let px = bytes(&a, "truth/projector_x.npy");
    assert!(String::from_utf8_lossy(&px[..128]).contains("'descr': '<f8'"));
    // No temporary folder or file is left behind.
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn simulate_rejects_bad_flags() {
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().join("s");
    let o = o.to_str().unwrap();
    fails_with(&["simulate", "--scene", "cube", "--out", o], &["plane, sphere, steps, demo"]);
    fails_with(&["simulate", "--scene", "plane", "--out", o, "--camera", "640"], &["WIDTHxHEIGHT"]);
    fails_with(&["simulate", "--scene", "plane", "--out", o, "--noise", "-1"], &["noise"]);
    fails_with(&["simulate", "--scene", "plane", "--out", o, "--gamma", "0"], &["gamma"]);
    fails_with(&["simulate", "--scene", "plane", "--out", o, "--frequencies", "460"], &["Nyquist"]);
    assert!(!Path::new(o).exists());
}

#[test]
fn demo_runs_end_to_end_and_reports_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let r = fringe(&["demo", "--out", out.to_str().unwrap(), "--camera", "320x256"]);
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    for needle in ["RMS phase error", "RMS depth error", "wrong fringe orders", "theory"] {
        assert!(stdout.contains(needle), "summary lacks '{needle}':\n{stdout}");
    }
    assert!(out.join("reconstruction/points.ply").is_file());
    assert!(out.join("capture/truth/depth.npy").is_file());
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("demo.json")).unwrap()).unwrap();
    let ratio = json["theory_ratio"].as_f64().unwrap();
    assert!((0.8..1.25).contains(&ratio), "{json}");
    assert!(json["rms_depth_error_mm"].as_f64().unwrap() < 0.3, "{json}");
    assert_eq!(json["strong_modulation"]["wrong_orders"], 0, "{json}");
}

/// Horizontal fringes on the side-by-side default rig: the phase is right but depth is
/// ill-conditioned, and the reconstruction says so (vertical fringes do not get the warning).
#[test]
fn fringes_along_the_baseline_are_warned_about() {
    let dir = tempfile::tempdir().unwrap();
    for (orientation, warned) in [("horizontal", true), ("vertical", false)] {
        let cap = dir.path().join(format!("cap-{orientation}"));
        let rec = dir.path().join(format!("rec-{orientation}"));
        let (c, r) = (cap.to_str().unwrap(), rec.to_str().unwrap());
        let s = fringe(&[
            "simulate",
            "--scene",
            "sphere",
            "--out",
            c,
            "--camera",
            "320x256",
            "--orientation",
            orientation,
        ]);
        assert!(s.status.success(), "{}", String::from_utf8_lossy(&s.stderr));
        let out = fringe(&["reconstruct", c, "--out", r, "--no-intermediates"]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{err}");
        let m = manifest(&rec);
        let t = &m["triangulation"];
        let (this, other) = (
            t["depth_mm_per_mrad"].as_f64().unwrap(),
            t["other_orientation_depth_mm_per_mrad"].as_f64().unwrap(),
        );
        let warning = m["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|w| w.as_str())
            .any(|w| w.contains("baseline runs nearly along the fringes"));
        assert_eq!(warning, warned, "{orientation}: {m}");
        let said = String::from_utf8_lossy(&out.stdout) + err.as_ref();
        assert_eq!(said.contains("project vertical fringes"), warned, "{said}");
        eprintln!("{orientation}: {this:.3} vs {other:.3} mm/mrad, ratio {:.1}", this / other);
        if warned {
            // The README's figure: about 33× less sensitive on the default rig.
            let ratio = this / other;
            assert!((28.0..38.0).contains(&ratio), "{orientation}: {this} vs {other}: {ratio}×");
        } else {
            // About z²/b: 555² / 175 mm per rad.
            assert!(this > 1.0 && this < 3.0 && other > 10.0 * this, "{this} vs {other}");
        }
    }
}

/// A single-frequency phase-shift capture (16 periods) can only be unwrapped spatially:
/// `auto` picks quality-guided, `least-squares` works too, and against the simulator's truth
/// (after the one constant 2πk a spatial unwrap cannot know, which the evaluator aligns) no
/// order is wrong.
#[test]
fn single_frequency_phase_shift_unwraps_spatially() {
    let dir = tempfile::tempdir().unwrap();
    let cap = dir.path().join("cap");
    let c = cap.to_str().unwrap();
    let s = fringe(&[
        "simulate",
        "--scene",
        "sphere",
        "--out",
        c,
        "--camera",
        "320x256",
        "--frequencies",
        "16",
    ]);
    assert!(s.status.success(), "{}", String::from_utf8_lossy(&s.stderr));
    for (arg, name) in
        [("auto", "quality"), ("quality", "quality"), ("least-squares", "least-squares")]
    {
        let rec = dir.path().join(format!("rec-{arg}"));
        let out = fringe(&["reconstruct", c, "--out", rec.to_str().unwrap(), "--unwrap", arg]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let m = manifest(&rec);
        assert_eq!((m["method"].as_str(), m["unwrap"].as_str()), (Some("phase-shift"), Some(name)));
        assert_eq!(m["spatial"]["frequency"].as_u64(), Some(16), "{m}");
        assert_eq!(m["phase_reference"], "relative", "{m}");
        let t = &evaluation(&rec, &cap);
        assert_eq!(t["phase_reference"], "relative", "{t}");
        let (rms, theory) = (
            t["rms_phase_error_rad"].as_f64().unwrap(),
            t["theory_rms_phase_rad"].as_f64().unwrap(),
        );
        assert_eq!(t["wrong_order_fraction"].as_f64(), Some(0.0), "{arg}: {t}");
        assert!(rms < 1.1 * theory, "{arg}: RMS {rms} vs theory {theory}");
    }
}

/// `--filter` on the simulated demo relief at σ = 2, 640x512 (fused decode, so no wrong orders
/// to blur the figure): each filter removes most of the noise without
/// biasing the phase where the object's edge or the image border cuts its window.
#[test]
fn phase_filters_cut_the_error_against_truth() {
    let dir = tempfile::tempdir().unwrap();
    let cap = dir.path().join("cap");
    let c = cap.to_str().unwrap();
    let s = fringe(&["simulate", "--scene", "demo", "--out", c, "--camera", "640x512"]);
    assert!(s.status.success(), "{}", String::from_utf8_lossy(&s.stderr));
    let rms = |filter: Option<&str>| -> f64 {
        let rec = dir.path().join(format!("rec-{}", filter.unwrap_or("none").replace(':', "_")));
        let mut args = vec![
            "reconstruct",
            c,
            "--out",
            rec.to_str().unwrap(),
            "--no-intermediates",
            "--unwrap",
            "fused",
        ];
        if let Some(f) = filter {
            args.extend(["--filter", f]);
        }
        let out = fringe(&args);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let t = evaluation(&rec, &cap);
        assert_eq!(t["wrong_order_fraction"].as_f64(), Some(0.0), "{filter:?}: {t}");
        t["rms_phase_error_rad"].as_f64().unwrap()
    };
    let plain = rms(None);
    for f in ["gaussian:1.5", "median:2", "bilateral:1.5:0.5"] {
        let filtered = rms(Some(f));
        eprintln!("{f}: RMS {filtered:.5} rad against {plain:.5} unfiltered");
        assert!(filtered < 0.4 * plain, "{f}: {filtered} vs {plain}");
    }
}

/// Bad fused-decoder options are errors naming the option and the limit, and a threshold that
/// masks everything is an error, not a folder of NaN.
#[test]
fn bad_confidence_options_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let cap = dir.path().join("cap");
    let c = cap.to_str().unwrap();
    let s = fringe(&["simulate", "--scene", "plane", "--out", c, "--camera", "160x128"]);
    assert!(s.status.success(), "{}", String::from_utf8_lossy(&s.stderr));
    let out = dir.path().join("rec");
    let o = out.to_str().unwrap();
    let base = ["reconstruct", c, "--out", o, "--unwrap", "fused"];
    for (extra, needles) in [
        (&["--noise-sigma", "-1"][..], &["--noise-sigma", "positive", "-1"][..]),
        (&["--noise-sigma", "0"], &["--noise-sigma", "positive"]),
        (&["--min-confidence", "NaN"], &["--min-confidence", "finite"]),
        (&["--min-confidence", "1e9"], &["masked every one", "--min-confidence"]),
        (&["--max-wrong-rate", "0"], &["--max-wrong-rate", "above 0 and below 1"]),
        (&["--max-wrong-rate", "1.5"], &["--max-wrong-rate", "above 0 and below 1", "1.5"]),
    ] {
        let args: Vec<&str> = base.iter().chain(extra).copied().collect();
        fails_with(&args, needles);
        assert!(!out.join("reconstruction.json").exists(), "{extra:?} wrote a result");
    }
}

/// The files of a reconstruction folder that must not depend on the capture's `truth/`
/// (`points.ply` without its header comment, which names the capture folder).
fn outputs(rec: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v = Vec::new();
    for name in
        ["phase.npy", "modulation.npy", "depth.npy", "mask.png", "intermediate/unwrapped.npy"]
    {
        v.push((name.to_owned(), std::fs::read(rec.join(name)).unwrap()));
    }
    let ply = std::fs::read(rec.join("points.ply")).unwrap();
    let body = ply.windows(11).position(|w| w == b"end_header\n").expect("PLY header") + 11;
    v.push(("points.ply body".into(), ply[body..].to_vec()));
    v
}

/// Reconstruction never reads `truth/`: a capture without it, and one whose `truth/` holds
/// files of another layout, give byte-identical outputs (here a spatially unwrapped capture,
/// whose relative phase used to be shifted by the truth's 2πk).
#[test]
fn reconstruction_ignores_truth_of_any_layout() {
    let dir = tempfile::tempdir().unwrap();
    let cap = dir.path().join("cap");
    let c = cap.to_str().unwrap();
    let s = fringe(&[
        "simulate",
        "--scene",
        "sphere",
        "--out",
        c,
        "--camera",
        "160x128",
        "--frequencies",
        "16",
    ]);
    assert!(s.status.success(), "{}", String::from_utf8_lossy(&s.stderr));
    let copy = |name: &str| {
        let to = dir.path().join(name);
        std::fs::create_dir(&to).unwrap();
        for e in std::fs::read_dir(&cap).unwrap() {
            let e = e.unwrap();
            if e.file_type().unwrap().is_file() {
                std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
            }
        }
        to
    };
    let bare = copy("bare");
    let other = copy("other");
    std::fs::create_dir(other.join("truth")).unwrap();
    std::fs::write(other.join("truth/phase.npy"), b"not a map of ours").unwrap();
    std::fs::write(other.join("truth/truth.toml"), "[[scan]]\nangle = 3\n").unwrap();
    let mut results = Vec::new();
    for (name, folder) in [("with", &cap), ("bare", &bare), ("other", &other)] {
        let rec = dir.path().join(format!("rec-{name}"));
        let (f, r) = (folder.to_str().unwrap(), rec.to_str().unwrap());
        let out = fringe(&["reconstruct", f, "--out", r, "--intermediates"]);
        assert!(out.status.success(), "{name}: {}", String::from_utf8_lossy(&out.stderr));
        assert_eq!(manifest(&rec)["phase_reference"], "relative");
        results.push((name, outputs(&rec)));
    }
    for (name, files) in &results[1..] {
        for ((f, a), (_, b)) in results[0].1.iter().zip(files) {
            assert!(a == b, "{f} differs between the capture with truth/ and '{name}'");
        }
    }
    // The evaluator, not the reconstruction, aligns the relative phase to the truth.
    let t = evaluation(&dir.path().join("rec-with"), &cap);
    assert_eq!(t["phase_reference"], "relative", "{t}");
    assert!(t["wrong_order_fraction"].as_f64().unwrap() < 0.01, "{t}");
    assert!(t["aligned_orders"].as_i64().unwrap() != 0, "{t}");
}

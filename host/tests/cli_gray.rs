//! Gray code + phase shift from the command line: `fringe patterns --gray`,
//! `fringe simulate --gray` and `fringe reconstruct --unwrap gray`, and their error messages.

use std::f64::consts::{PI, TAU};
use std::path::Path;
use std::process::{Command, Output};

use fringe_recon::graycode::GraySpec;
use fringe_recon::io::npy;

fn fringe(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fringe")).args(args).output().expect("runs fringe")
}

fn ok(args: &[&str]) -> String {
    let r = fringe(args);
    assert!(r.status.success(), "{args:?}: {}", String::from_utf8_lossy(&r.stderr));
    String::from_utf8_lossy(&r.stdout).into_owned()
}

/// A failing run: non-zero exit, a one-line `error: ` message containing every `needles`.
fn fails_with(args: &[&str], needles: &[&str]) {
    let r = fringe(args);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success(), "{args:?} succeeded");
    assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: one-line error, got: {err}");
    assert!(err.starts_with("error: ") && !err.contains("panicked"), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: stderr lacks '{n}': {err}");
    }
}

/// Bit `b` (MSB first) of the half-period Gray code at pixel `x` of extent `w`, restated:
/// half period `h = floor(2 f x / W)`, code `h ^ (h >> 1)` on the fewest bits holding `2f`.
fn code_bit(f: u32, b: u32, inverse: bool, x: u32, w: u32) -> u8 {
    let bits = (0..32).find(|&n| (1u64 << n) >= 2 * u64::from(f)).unwrap();
    let h = 2 * f * x / w;
    let lit = ((h ^ (h >> 1)) >> (bits - 1 - b)) & 1 == 1;
    if lit != inverse { 255 } else { 0 }
}

fn read_gray(dir: &Path) -> Option<GraySpec> {
    fringe_recon::CaptureSpec::load(dir).unwrap().gray
}

#[test]
fn patterns_gray_writes_the_code_and_its_table() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("pat");
    let o = out.to_str().unwrap();
    let stdout = ok(&[
        "patterns",
        "--out",
        o,
        "--width",
        "64",
        "--height",
        "200",
        "--orientation",
        "horizontal",
        "--frequencies",
        "16,15",
        "--steps",
        "3",
        "--gamma",
        "2.2",
        "--bit-depth",
        "1",
        "--gray",
        "--gray-frequency",
        "15",
    ]);
    assert!(stdout.contains("10 Gray-code patterns"), "{stdout}");
    let spec = read_gray(&out).expect("a [gray] table");
    assert_eq!((spec.frequency, spec.bits), (15, 5));
    let names: Vec<String> =
        (0..5).flat_map(|b| [format!("gray_b{b}.png"), format!("gray_b{b}_inv.png")]).collect();
    assert_eq!(spec.files, names);
    // 6 fringe frames, 10 code frames, capture.toml.
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 17);
    for (j, name) in names.iter().enumerate() {
        let img = image::open(out.join(name)).unwrap().to_luma8();
        assert_eq!(img.dimensions(), (64, 200));
        for (x, y, p) in img.enumerate_pixels() {
            let want = code_bit(15, j as u32 / 2, j % 2 == 1, y, 200);
            assert_eq!(p.0[0], want, "{name} at {x},{y}");
        }
    }

    // Default: the highest frequency, vertical, full DLP4500 size.
    let out = dir.path().join("default");
    ok(&["patterns", "--out", out.to_str().unwrap(), "--gray"]);
    let spec = read_gray(&out).unwrap();
    assert_eq!((spec.frequency, spec.bits, spec.files.len()), (73, 8, 16));
    let img = image::open(out.join("gray_b7_inv.png")).unwrap().to_luma8();
    for x in 0..912 {
        assert_eq!(img.get_pixel(x, 600).0[0], code_bit(73, 7, true, x, 912), "x = {x}");
    }
    // Without --gray nothing changes.
    let out = dir.path().join("plain");
    ok(&["patterns", "--out", out.to_str().unwrap()]);
    assert_eq!(read_gray(&out), None);
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 13);
}

#[test]
fn simulated_gray_capture_reconstructs_with_unwrap_gray() {
    let dir = tempfile::tempdir().unwrap();
    let cap = dir.path().join("cap");
    let rec = dir.path().join("rec");
    let stdout = ok(&[
        "simulate",
        "--scene",
        "sphere",
        "--out",
        cap.to_str().unwrap(),
        "--camera",
        "320x256",
        "--noise",
        "2",
        "--gray",
    ]);
    assert!(stdout.contains("16 Gray-code patterns"), "{stdout}");
    let spec = read_gray(&cap).expect("a [gray] table");
    assert_eq!(spec, GraySpec::new(73));
    for name in &spec.files {
        let img = image::open(cap.join(name)).unwrap().to_luma8();
        assert_eq!(img.dimensions(), (320, 256), "{name}");
    }
    let stdout = ok(&[
        "reconstruct",
        cap.to_str().unwrap(),
        "--out",
        rec.to_str().unwrap(),
        "--unwrap",
        "gray",
    ]);
    let (shape, phase) = npy::read::<f32>(&rec.join("phase.npy")).unwrap();
    let (shape_x, truth_x) = npy::read::<f64>(&cap.join("truth/projector_x.npy")).unwrap();
    assert_eq!(shape, vec![256, 320]);
    assert_eq!(shape, shape_x);
    // Phase convention: Phi = 2π f x / W for the code's frequency (73) over W = 912.
    let (mut compared, mut wrong, mut sq, mut lit) = (0usize, 0usize, 0f64, 0usize);
    for (&p, &x) in phase.iter().zip(&truth_x) {
        lit += usize::from(x.is_finite());
        if !(p.is_finite() && x.is_finite()) {
            continue;
        }
        compared += 1;
        let err = f64::from(p) - TAU * 73.0 * x / 912.0;
        if err.abs() > PI {
            wrong += 1;
        } else {
            sq += err * err;
        }
    }
    let rms = (sq / (compared - wrong).max(1) as f64).sqrt();
    let wrong_fraction = wrong as f64 / compared.max(1) as f64;
    eprintln!(
        "gray decode at σ 2: {compared} of {lit} lit pixels valid, {wrong} wrong orders \
         ({wrong_fraction:.2e}), RMS phase error {rms:.4} rad\n{stdout}"
    );
    assert!(compared as f64 > 0.9 * lit as f64, "{compared} of {lit} lit pixels decoded");
    // sqrt(2/N)·σ/B with B ≈ 70–115 on the sphere scene: about 0.02 rad.
    assert!(rms < 0.03, "RMS phase error {rms} rad");
    assert!(wrong_fraction < 1e-4, "{wrong} wrong orders of {compared}");
}

#[test]
fn gray_flags_reject_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().join("p");
    let o = o.to_str().unwrap();
    fails_with(
        &["patterns", "--out", o, "--gray", "--gray-frequency", "50"],
        &["--gray-frequency 50", "73,64,56"],
    );
    fails_with(
        &["simulate", "--scene", "plane", "--out", o, "--gray", "--gray-frequency", "50"],
        &["--gray-frequency 50", "73,64,56"],
    );
    assert!(!Path::new(o).exists(), "a rejected run wrote {o}");
    // --gray-frequency alone is a usage error naming --gray.
    let r = fringe(&["patterns", "--out", o, "--gray-frequency", "73"]);
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("--gray"));
    assert!(!Path::new(o).exists());
    // --unwrap gray on a capture without a code says where the code comes from.
    let cap = dir.path().join("plain");
    ok(&[
        "patterns",
        "--out",
        cap.to_str().unwrap(),
        "--width",
        "96",
        "--height",
        "8",
        "--frequencies",
        "16,15",
    ]);
    let rec = dir.path().join("rec");
    fails_with(
        &["reconstruct", cap.to_str().unwrap(), "--out", rec.to_str().unwrap(), "--unwrap", "gray"],
        &["[gray]", "--gray"],
    );
    assert!(!rec.exists());
    // A malformed [gray] table is reported by `auto` too, not silently ignored.
    let gcap = dir.path().join("gray");
    let g = gcap.to_str().unwrap();
    ok(&[
        "patterns",
        "--out",
        g,
        "--width",
        "96",
        "--height",
        "8",
        "--frequencies",
        "16,15",
        "--gray",
    ]);
    let toml = gcap.join("capture.toml");
    let text = std::fs::read_to_string(&toml).unwrap();
    let broken = text.replace("[gray]\n", "[gray]\nbogus = 1\n");
    assert_ne!(broken, text, "capture.toml has a [gray] table");
    std::fs::write(&toml, broken).unwrap();
    fails_with(&["reconstruct", g, "--out", rec.to_str().unwrap()], &["capture.toml", "bogus"]);
    assert!(!rec.exists());
}

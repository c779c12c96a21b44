//! Decoding the real captures in `../shared/data/real` (skipped when the folder is absent).
//!
//! The captures are never copied: each test writes a `capture.toml` into a temporary folder
//! whose `images.files` are the absolute paths of the real images (absolute paths are allowed
//! by the capture contract's loader).

use std::path::{Path, PathBuf};

use fringe_recon::capture::{CaptureSpec, ImagesSpec, Orientation, PatternSpec};
use fringe_recon::pipeline::{self, NoProgress, ReconstructOptions};
use fringe_recon::unwrap::UnwrapMethod;

/// Reads `layout.json` of a real scene.
fn layout(scene: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(scene.join("layout.json")).expect("layout.json");
    serde_json::from_str(&text).expect("layout.json is JSON")
}

/// A temporary capture folder pointing at the scene's images (absolute paths).
fn capture_dir(scene: &Path, width: u32, height: u32, offset: f64) -> tempfile::TempDir {
    let l = layout(scene);
    let files: Vec<String> = l["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| scene.join(f.as_str().unwrap()).display().to_string())
        .collect();
    let freqs: Vec<u32> =
        l["freqs"].as_array().unwrap().iter().map(|f| f.as_u64().unwrap() as u32).collect();
    let spec = CaptureSpec {
        pattern: PatternSpec {
            width,
            height,
            orientation: Orientation::Vertical,
            steps: l["steps"].as_u64().unwrap() as u32,
            frequencies: freqs,
            shift: l["shift_sign"].as_i64().unwrap() as i8,
            offset,
            gamma: None,
        },
        images: ImagesSpec { files },
    };
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("capture.toml"), spec.to_toml()).unwrap();
    dir
}

fn scene(rel: &str) -> Option<PathBuf> {
    let Some(real) = fringe_tests::real_data_dir() else {
        eprintln!("skipping: ../shared/data/real is absent");
        return None;
    };
    let s = real.join(rel);
    if !s.join("layout.json").is_file() {
        eprintln!("skipping: {} is absent", s.display());
        return None;
    }
    Some(s)
}

/// Column-major MATLAB `rows × cols` double array → row-major.
fn mat_array(path: &Path, name: &str) -> (usize, usize, Vec<f64>) {
    let file = std::fs::File::open(path).expect("reference .mat");
    let mat = matfile::MatFile::parse(file).expect("MAT v5");
    let a = mat.find_by_name(name).unwrap_or_else(|| panic!("{name} in {}", path.display()));
    let (rows, cols) = (a.size()[0], a.size()[1]);
    let matfile::NumericData::Double { real, .. } = a.data() else {
        panic!("{name} is not double");
    };
    let mut out = vec![0.0; rows * cols];
    for c in 0..cols {
        for r in 0..rows {
            out[r * cols + c] = real[c * rows + r];
        }
    }
    (rows, cols, out)
}

/// CPSD object capture, 1:4:16:64 × 12 steps: the hierarchical decode matches the shipped
/// reference phase (`phase_before_1.mat`) within 1e-3 rad RMS on the shipped mask, up to a
/// constant offset (the pattern phase origin: their `+π`, our `offset = −π` convention).
#[test]
fn cpsd_object_hierarchical_matches_reference_phase() {
    let Some(scene) = scene("cpsd_mf4x12/object") else { return };
    let l = layout(&scene);
    // Projector size is not stated (fringes_L = 1280 is the pattern extent); it does not
    // affect the phase.
    let dir = capture_dir(&scene, 1280, 800, -l["phase_offset"].as_f64().unwrap());
    let mut opts = ReconstructOptions::default();
    opts.unwrap = UnwrapMethod::Hierarchical;
    opts.min_modulation = l["b_min"].as_f64().unwrap() as f32;
    opts.intermediates = false;
    let capture = pipeline::load_capture(dir.path(), None, &mut NoProgress).unwrap();
    let result = pipeline::decode_phase_shift(&capture, &opts, &mut NoProgress).unwrap();
    assert_eq!(result.unwrap, "hierarchical");
    assert_eq!(result.frequency, 64);
    let d = &result.decoded;
    let (rows, cols, reference) =
        mat_array(&scene.join(l["reference_phase"].as_str().unwrap()), "phase_unwrapped");
    assert_eq!((cols, rows), (d.width, d.height));
    let mask = image::open(scene.join(l["mask"].as_str().unwrap())).unwrap().to_luma8();
    assert_eq!(mask.dimensions(), (cols as u32, rows as u32));

    let mut diffs = Vec::new();
    let mut in_mask = 0usize;
    for (i, m) in mask.as_raw().iter().enumerate() {
        if *m < 128 || !reference[i].is_finite() {
            continue;
        }
        in_mask += 1;
        if d.phase[i].is_finite() {
            diffs.push(f64::from(d.phase[i]) - reference[i]);
        }
    }
    let coverage = diffs.len() as f64 / in_mask as f64;
    let mut sorted = diffs.clone();
    sorted.sort_by(f64::total_cmp);
    let offset = sorted[sorted.len() / 2];
    let rms = (diffs.iter().map(|e| (e - offset).powi(2)).sum::<f64>() / diffs.len() as f64).sqrt();
    eprintln!(
        "cpsd object: {} mask pixels, {:.2}% decoded valid, offset {offset:.6} rad, RMS {rms:.3e} rad",
        in_mask,
        100.0 * coverage
    );
    assert!(in_mask > 100_000, "mask has {in_mask} pixels");
    assert!(coverage > 0.95, "only {:.1}% of the reference mask decoded", 100.0 * coverage);
    // The offset is a whole number of periods of the 64x set at most (here: zero).
    let periods = offset / std::f64::consts::TAU;
    assert!((periods - periods.round()).abs() < 1e-3, "offset {offset} is not k·2π");
    assert!(rms < 1e-3, "RMS {rms} rad vs reference");
}

/// SLStudio skull, 2 × 3-step (1 and 16 periods, shift −1): a smoke test of the 3-step,
/// negative-shift hierarchical decode on real 8-bit frames.
#[test]
fn slstudio_skull_decodes() {
    let Some(scene) = scene("slstudio_skull_2x3") else { return };
    let l = layout(&scene);
    let dir = capture_dir(&scene, 912, 1140, l["phase_offset"].as_f64().unwrap());
    let mut opts = ReconstructOptions::default();
    opts.min_modulation = l["b_min"].as_f64().unwrap() as f32;
    opts.intermediates = false;
    let capture = pipeline::load_capture(dir.path(), None, &mut NoProgress).unwrap();
    let result = pipeline::decode_phase_shift(&capture, &opts, &mut NoProgress).unwrap();
    let d = &result.decoded;
    assert_eq!((d.width, d.height), (1688, 1352));
    let valid: Vec<f32> = d.phase.iter().copied().filter(|p| p.is_finite()).collect();
    let frac = valid.len() as f64 / d.phase.len() as f64;
    eprintln!("skull: {:.1}% valid", 100.0 * frac);
    assert!(frac > 0.05 && frac < 0.95, "valid fraction {frac}");
    // Absolute phase of 16 periods lies in [0, 32π) (up to the noise of one order at the ends).
    let tau16 = 16.0 * std::f32::consts::TAU;
    let inside = valid.iter().filter(|&&p| (-0.5..tau16 + 0.5).contains(&p)).count();
    assert!(inside as f64 > 0.999 * valid.len() as f64);
    // Along a row through the skull the projector column increases monotonically with the
    // camera column almost everywhere (no order jumps): count steps of more than π.
    let y = d.height / 2;
    let row = &d.phase[y * d.width..(y + 1) * d.width];
    let pairs: Vec<(f32, f32)> = row
        .windows(2)
        .filter(|w| w[0].is_finite() && w[1].is_finite())
        .map(|w| (w[0], w[1]))
        .collect();
    let jumps = pairs.iter().filter(|(a, b)| (b - a).abs() > std::f32::consts::PI).count();
    assert!(pairs.len() > 200 && jumps * 100 < pairs.len(), "{jumps} jumps in {}", pairs.len());
}

//! Decoding the real captures in `../shared/data/real` (skipped when the folder is absent).
//!
//! The captures are never copied: each test writes a `capture.toml` into a temporary folder
//! whose `images.files` are the absolute paths of the real images (allowed by the loader when
//! asked for: `load_capture_with(.., allow_outside_files = true, ..)`).

use std::path::{Path, PathBuf};

use fringe_recon::capture::{CaptureSpec, ImagesSpec, Orientation, PatternSpec};
use fringe_recon::pipeline::{self, NoProgress, ReconstructOptions};
use fringe_recon::plan::{Method, Plan, Request, SuiteOptions, Unwrap};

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
        gray: None,
    };
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("capture.toml"), spec.to_toml()).unwrap();
    dir
}

/// The scene's capture (through [`capture_dir`], kept alive by the returned folder) and the
/// options its layout asks for: `b_min` as the modulation threshold, intermediates as given.
fn open_capture(
    scene: &Path,
    l: &serde_json::Value,
    width: u32,
    height: u32,
    offset: f64,
    intermediates: bool,
) -> (tempfile::TempDir, pipeline::Capture, ReconstructOptions) {
    let dir = capture_dir(scene, width, height, offset);
    let mut opts = ReconstructOptions::default();
    opts.min_modulation = l["b_min"].as_f64().unwrap() as f32;
    opts.intermediates = intermediates;
    let capture = pipeline::load_capture_with(dir.path(), None, true, &mut NoProgress).unwrap();
    (dir, capture, opts)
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
    let (_dir, capture, opts) =
        open_capture(&scene, &l, 1280, 800, -l["phase_offset"].as_f64().unwrap(), false);
    let suite = SuiteOptions::default();
    let result = decode(&capture, Method::PhaseShift, Unwrap::Hierarchical, &opts, suite);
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
    let (_dir, capture, opts) =
        open_capture(&scene, &l, 912, 1140, l["phase_offset"].as_f64().unwrap(), false);
    let suite = SuiteOptions::default();
    let result = decode(&capture, Method::PhaseShift, Unwrap::Hierarchical, &opts, suite);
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

/// The suite's options with `f` applied.
/// Resolves and decodes `capture` as `fringe reconstruct` does.
fn decode(
    capture: &pipeline::Capture,
    method: Method,
    unwrap: Unwrap,
    opts: &ReconstructOptions,
    suite: SuiteOptions,
) -> pipeline::DecodeResult {
    let mut r = Request::default();
    r.method = method;
    r.unwrap = unwrap;
    r.options = opts.clone();
    r.suite = suite;
    Plan::resolve(&capture.spec, r).unwrap().decode(capture, &mut NoProgress).unwrap()
}

fn suite_with(f: impl FnOnce(&mut SuiteOptions)) -> SuiteOptions {
    let mut s = SuiteOptions::default();
    f(&mut s);
    s
}

/// The largest 4-connected region of `valid` (a `w`-wide image), as a mask.
fn largest_region(valid: &[bool], w: usize) -> Vec<bool> {
    let n = valid.len();
    let mut label = vec![0u32; n];
    let (mut best, mut best_size, mut next) = (0u32, 0usize, 0u32);
    let mut stack = Vec::new();
    for start in 0..n {
        if !valid[start] || label[start] != 0 {
            continue;
        }
        next += 1;
        label[start] = next;
        stack.push(start);
        let mut size = 0;
        while let Some(p) = stack.pop() {
            size += 1;
            let (x, y) = (p % w, p / w);
            let mut visit = |q: usize| {
                if valid[q] && label[q] == 0 {
                    label[q] = next;
                    stack.push(q);
                }
            };
            if x > 0 {
                visit(p - 1);
            }
            if x + 1 < w {
                visit(p + 1);
            }
            if y > 0 {
                visit(p - w);
            }
            if p + w < n {
                visit(p + w);
            }
        }
        if size > best_size {
            (best, best_size) = (next, size);
        }
    }
    label.iter().map(|&l| l == best && best != 0).collect()
}

/// Fraction of `region` where `a − b` is the most common whole number of periods.
fn same_order_fraction(a: &[f32], b: &[f32], region: &[bool]) -> f64 {
    let mut counts = std::collections::HashMap::new();
    let mut total = 0usize;
    for i in (0..a.len()).filter(|&i| region[i]) {
        let k = ((a[i] - b[i]) / std::f32::consts::TAU).round() as i64;
        *counts.entry(k).or_insert(0usize) += 1;
        total += 1;
    }
    counts.values().copied().max().unwrap_or(0) as f64 / total.max(1) as f64
}

/// RMS residual of a least-squares cubic surface `Σ c_ij x^i y^j` (`i + j ≤ 3`) fitted to the
/// finite pixels of a `w × h` map (coordinates scaled to `[−½, ½]`).
fn cubic_fit_rms(p: &[f32], w: usize, h: usize) -> f64 {
    let terms: Vec<(i32, i32)> =
        (0..4).flat_map(|i| (0..4 - i).map(move |j| (i, j))).collect::<Vec<_>>();
    let basis = |i: usize| {
        let (x, y) = ((i % w) as f64 / w as f64 - 0.5, (i / w) as f64 / h as f64 - 0.5);
        terms.iter().map(move |&(a, b)| x.powi(a) * y.powi(b))
    };
    let m = terms.len();
    let mut ata = nalgebra::DMatrix::<f64>::zeros(m, m);
    let mut atb = nalgebra::DVector::<f64>::zeros(m);
    for i in (0..p.len()).filter(|&i| p[i].is_finite()) {
        let row: Vec<f64> = basis(i).collect();
        for r in 0..m {
            atb[r] += row[r] * f64::from(p[i]);
            for c in 0..m {
                ata[(r, c)] += row[r] * row[c];
            }
        }
    }
    let coef = ata.cholesky().expect("enough pixels for a cubic").solve(&atb);
    let (mut sq, mut n) = (0f64, 0usize);
    for i in (0..p.len()).filter(|&i| p[i].is_finite()) {
        let fit: f64 = basis(i).zip(coef.iter()).map(|(b, c)| b * c).sum();
        sq += (f64::from(p[i]) - fit).powi(2);
        n += 1;
    }
    (sq / n as f64).sqrt()
}

/// The classic three-step face scans (one frequency, so only spatial unwrapping can order the
/// fringes): phase shifting, then quality-guided and least-squares unwrapping. Both results
/// are congruent with the wrapped phase, and they agree on the fringe order of the main
/// region (kyle: everywhere; zhang: except the hair, joined to the face only across a shadow
/// edge, where the two paths legitimately differ by one order; scikit-image's reliability
/// sorting on the same wrapped phase and mask agrees with our quality-guided result on 100%
/// and 91% of those regions).
#[test]
fn three_step_faces_unwrap_spatially() {
    for (rel, min_agree) in
        [("structured_light_3phase/kyle", 0.99), ("structured_light_3phase/zhang", 0.8)]
    {
        let Some(scene) = scene(rel) else { continue };
        let l = layout(&scene);
        let (_dir, capture, opts) = open_capture(&scene, &l, 912, 1140, 0.0, true);
        let (w, h) = (capture.frames.width, capture.frames.height);
        let mut phases = Vec::new();
        for spatial in [Unwrap::Quality, Unwrap::LeastSquares] {
            let r = decode(&capture, Method::PhaseShift, spatial, &opts, SuiteOptions::default());
            assert_eq!((r.method.as_str(), r.unwrap.as_str()), ("phase-shift", spatial.name()));
            assert!(r.warnings.iter().any(|w| w.contains("up to a constant 2πk")), "{rel}");
            let wrapped = &r.panels.iter().find(|p| p.kind == "wrapped_phase").unwrap().data;
            let d = &r.decoded;
            let valid: Vec<bool> = d.phase.iter().map(|p| p.is_finite()).collect();
            let frac = valid.iter().filter(|&&v| v).count() as f64 / (w * h) as f64;
            assert!(frac > 0.2 && frac < 0.8, "{rel}: valid fraction {frac}");
            assert!(valid.iter().zip(&d.mask).all(|(&v, &m)| v == (m != 0)), "{rel}: mask");
            // Congruent: phase − wrapped is a whole number of periods.
            let off = (0..w * h)
                .filter(|&i| valid[i])
                .map(|i| {
                    let e = (d.phase[i] - wrapped[i]) / std::f32::consts::TAU;
                    (e - e.round()).abs()
                })
                .fold(0f32, f32::max);
            assert!(off < 1e-4, "{rel} {spatial:?}: {off} periods from congruent");
            phases.push((d.phase.clone(), valid));
        }
        let region = largest_region(&phases[0].1, w);
        let agree = same_order_fraction(&phases[0].0, &phases[1].0, &region);
        eprintln!(
            "{rel}: quality and least squares agree on {:.2}% of the main region",
            100.0 * agree
        );
        assert!(agree >= min_agree, "{rel}: {agree}");
    }
}

/// CPSD flat plane, 1:4:16:64 × 12 steps: a plane's phase is a smooth surface, so the RMS
/// residual of a cubic fit measures accuracy without ground truth. The fused decoder is at
/// least as good as the hierarchical one; FTP of one frame (f = 64, step 0) with spatial
/// unwrapping is several times worse (the paper's Fig. 16 conclusion, on a real capture).
#[test]
fn cpsd_plane_fit_residuals_rank_the_methods() {
    let Some(scene) = scene("cpsd_mf4x12/plane") else { return };
    let l = layout(&scene);
    let (_dir, capture, opts) =
        open_capture(&scene, &l, 1280, 800, -l["phase_offset"].as_f64().unwrap(), false);
    let (w, h) = (capture.frames.width, capture.frames.height);
    let suite = SuiteOptions::default();
    let hier = decode(&capture, Method::PhaseShift, Unwrap::Hierarchical, &opts, suite);
    let fused = decode(&capture, Method::PhaseShift, Unwrap::Fused, &opts, SuiteOptions::default());
    let s = suite_with(|s| s.frame = Some(36));
    let ftp = decode(&capture, Method::Ftp, Unwrap::Quality, &opts, s);
    let [rh, rf, rt] = [&hier, &fused, &ftp].map(|r| cubic_fit_rms(&r.decoded.phase, w, h));
    let valid = |r: &pipeline::DecodeResult| r.decoded.valid_fraction();
    eprintln!(
        "cpsd plane cubic-fit RMS: hierarchical {rh:.4} rad, fused {rf:.4}, FTP {rt:.4} \
         (valid {:.4} / {:.4} / {:.4})",
        valid(&hier),
        valid(&fused),
        valid(&ftp)
    );
    assert!([&hier, &fused, &ftp].iter().all(|r| valid(r) > 0.99));
    assert!(rh < 0.03, "hierarchical {rh}");
    assert!(rf <= 1.01 * rh, "fused {rf} vs hierarchical {rh}");
    assert!(rt < 0.15 && rt > 2.0 * rh, "FTP {rt} vs phase shifting {rh}");
}

/// CPSD object: the fused decode over all four frequencies agrees with the shipped
/// (64-period, hierarchical) reference phase to the noise of that reference, with almost no
/// order disagreements and the reference mask nearly all kept.
#[test]
fn cpsd_object_fused_matches_reference_phase() {
    let Some(scene) = scene("cpsd_mf4x12/object") else { return };
    let l = layout(&scene);
    let (_dir, capture, opts) =
        open_capture(&scene, &l, 1280, 800, -l["phase_offset"].as_f64().unwrap(), false);
    let r = decode(&capture, Method::PhaseShift, Unwrap::Fused, &opts, SuiteOptions::default());
    assert_eq!((r.unwrap.as_str(), r.frequency), ("fused", 64));
    let (_, _, reference) =
        mat_array(&scene.join(l["reference_phase"].as_str().unwrap()), "phase_unwrapped");
    let mask = image::open(scene.join(l["mask"].as_str().unwrap())).unwrap().to_luma8();
    let (mut in_mask, mut sq, mut ok, mut wrong) = (0usize, 0f64, 0usize, 0usize);
    for (i, m) in mask.as_raw().iter().enumerate() {
        if *m < 128 || !reference[i].is_finite() {
            continue;
        }
        in_mask += 1;
        let p = r.decoded.phase[i];
        if !p.is_finite() {
            continue;
        }
        let e = f64::from(p) - reference[i];
        if e.abs() > std::f64::consts::PI {
            wrong += 1;
        } else {
            ok += 1;
            sq += e * e;
        }
    }
    let rms = (sq / ok as f64).sqrt();
    let coverage = (ok + wrong) as f64 / in_mask as f64;
    let wrong = wrong as f64 / (ok + wrong) as f64;
    eprintln!(
        "cpsd object, fused: coverage {:.2}%, RMS {rms:.4} rad vs reference, {:.4}% orders differ",
        100.0 * coverage,
        100.0 * wrong
    );
    assert!(coverage > 0.99, "coverage {coverage}");
    assert!(rms < 0.04, "RMS {rms}");
    assert!(wrong < 1e-4, "orders differ on {wrong}");
}

/// The numbers of matrix `name` in an OpenCV FileStorage XML file (`<name …><data>…</data>`).
fn opencv_matrix(xml: &str, name: &str) -> Vec<f64> {
    let start = xml.find(&format!("<{name} ")).unwrap_or_else(|| panic!("{name} in the XML"));
    let rest = &xml[start..];
    let (a, b) = (rest.find("<data>").unwrap() + 6, rest.find("</data>").unwrap());
    rest[a..b].split_whitespace().map(|t| t.parse::<f64>().unwrap()).collect()
}

/// SLStudio skull, 2 × 3-step, triangulated with SLStudio's own calibration (`calibration.xml`,
/// projector addressed as 1824 columns; its small projector distortion left out, as SLStudio's
/// cloud does), read through a `rig.toml`, against SLStudio's Gray-code point cloud of the same skull in the same pose.
/// Each reference point is projected into the camera and compared with our surface
/// interpolated at that exact position (so the distance is along its ray, not to the nearest
/// pixel's point): a real, ground-truth-free check of decode + triangulation together.
#[test]
fn slstudio_skull_triangulates_onto_the_gray_code_cloud() {
    let Some(scene) = scene("slstudio_skull_2x3") else { return };
    let l = layout(&scene);
    let xml = std::fs::read_to_string(scene.join("reference/calibration.xml")).unwrap();
    let (kc, dc, kp) =
        (opencv_matrix(&xml, "Kc"), opencv_matrix(&xml, "kc"), opencv_matrix(&xml, "Kp"));
    let (rp, tp) = (opencv_matrix(&xml, "Rp"), opencv_matrix(&xml, "Tp"));
    let rig = fringe_recon::rig::Rig {
        camera: fringe_recon::rig::Intrinsics {
            width: 1688,
            height: 1352,
            fx: kc[0],
            fy: kc[4],
            cx: kc[2],
            cy: kc[5],
            distortion: [dc[0], dc[1], dc[2], dc[3], dc[4]],
        },
        projector: fringe_recon::rig::Intrinsics {
            width: 1824,
            height: 1140,
            fx: kp[0],
            fy: kp[4],
            cx: kp[2],
            cy: kp[5],
            distortion: [0.0; 5],
        },
        pose: fringe_recon::rig::Pose {
            rotation: [[rp[0], rp[1], rp[2]], [rp[3], rp[4], rp[5]], [rp[6], rp[7], rp[8]]],
            translation: [tp[0], tp[1], tp[2]],
        },
        reference_plane: None,
    };
    let (dir, _, opts) =
        open_capture(&scene, &l, 912, 1140, l["phase_offset"].as_f64().unwrap(), false);
    // SLStudio's calibration written as a rig.toml (1824-column addressing stated) and read
    // back the way `fringe reconstruct --rig` reads it.
    let file = fringe_recon::rig::RigFile {
        rig,
        addressing: Some(fringe_recon::rig::Addressing::Doubled),
        response: None,
        warnings: Vec::new(),
    };
    let rig_path = dir.path().join("slstudio-rig.toml");
    std::fs::write(&rig_path, file.to_toml()).unwrap();
    let read = fringe_recon::rig::RigFile::load(&rig_path).unwrap();
    assert_eq!(read.addressing(), fringe_recon::rig::Addressing::Doubled);
    read.check_pattern(912, 1140).unwrap();
    let capture =
        pipeline::load_capture_with(dir.path(), Some(&rig_path), true, &mut NoProgress).unwrap();
    let rig = capture.rig.clone().expect("the rig.toml was read");
    assert_eq!(rig, file.rig);
    let r =
        decode(&capture, Method::PhaseShift, Unwrap::Hierarchical, &opts, SuiteOptions::default());
    let d = &r.decoded;
    let (w, h) = (d.width, d.height);
    let cloud = fringe_recon::triangulate::triangulate(
        &rig,
        &capture.spec.pattern,
        r.frequency,
        w,
        h,
        &d.phase,
        &d.modulation,
    );
    // Our surface per pixel: depth along each pixel's (undistorted) ray.
    let xyz: Vec<[f64; 3]> = (0..w * h)
        .map(|i| {
            let ray = rig.camera.ray((i % w) as f64, (i / w) as f64);
            let z = f64::from(cloud.depth[i]);
            [ray[0] * z, ray[1] * z, z]
        })
        .collect();
    let file = std::fs::File::open(scene.join("reference/pointCloud_skull_gray.mat")).unwrap();
    let mat = matfile::MatFile::parse(file).expect("MAT v5");
    let a = mat.find_by_name("xyz").expect("xyz");
    let (rows, cols) = (a.size()[0], a.size()[1]);
    let matfile::NumericData::Double { real, .. } = a.data() else { panic!("xyz is not double") };
    let mut dists = Vec::new();
    let mut reference = 0usize;
    for c in 0..cols {
        for rr in 0..rows {
            // Column-major rows × cols × 3.
            let p = [0, 1, 2].map(|k| real[k * rows * cols + c * rows + rr]);
            if !p.iter().all(|v| v.is_finite()) || p.iter().all(|&v| v == 0.0) {
                continue;
            }
            reference += 1;
            let Some((u, v)) = rig.camera.project(p) else { continue };
            let (u0, v0) = (u.floor(), v.floor());
            if u0 < 0.0 || v0 < 0.0 || u0 + 1.0 >= w as f64 || v0 + 1.0 >= h as f64 {
                continue;
            }
            let (fu, fv) = (u - u0, v - v0);
            let i = v0 as usize * w + u0 as usize;
            let corners = [
                (i, (1.0 - fu) * (1.0 - fv)),
                (i + 1, fu * (1.0 - fv)),
                (i + w, (1.0 - fu) * fv),
                (i + w + 1, fu * fv),
            ];
            if corners.iter().any(|&(j, _)| !xyz[j][2].is_finite()) {
                continue;
            }
            let q = [0, 1, 2].map(|k| corners.iter().map(|&(j, wt)| wt * xyz[j][k]).sum::<f64>());
            let e = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2)).sqrt();
            dists.push(e);
        }
    }
    dists.sort_by(f64::total_cmp);
    let covered = dists.len() as f64 / reference as f64;
    let (median, p90) = (dists[dists.len() / 2], dists[dists.len() * 9 / 10]);
    eprintln!(
        "skull vs SLStudio Gray-code cloud: {} of {reference} points covered ({:.1}%), median {median:.3} mm, p90 {p90:.3} mm",
        dists.len(),
        100.0 * covered
    );
    assert!(reference > 50_000, "{reference} reference points");
    assert!(covered > 0.8, "covered {covered}");
    assert!(median < 0.16 && p90 < 0.5, "median {median} mm, p90 {p90} mm");
}

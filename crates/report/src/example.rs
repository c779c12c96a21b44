//! A small synthetic capture and OUT folder built from the documented formulas (a
//! Gaussian bump on a plane, three-frequency four-step phase shifting, heterodyne unwrapping),
//! for tests and for previewing the report without the simulator and the reconstruction.
//!
//! The capture folder gets `capture.toml`, 8-bit frames `f{f}_s{k}.png`, `rig.toml` and
//! `truth/depth.npy`; the OUT folder gets every file of a `fringe reconstruct` folder,
//! intermediates listed as `panels`, and `reconstruction.json` last.

use std::f64::consts::{PI, TAU};
use std::path::{Path, PathBuf};

use crate::manifest::{FtpInfo, FtpWindow, Manifest, PanelEntry};
use fringe_recon::capture::{CaptureSpec, ImagesSpec, Orientation, PatternSpec};
use fringe_recon::io::{self, npy, ply};

/// What to generate.
#[derive(Debug, Clone, PartialEq)]
pub struct ExampleOptions {
    /// Camera image width.
    pub width: usize,
    /// Camera image height.
    pub height: usize,
    /// Write an FTP-style manifest (`method = "ftp"`, a spectrum panel and an `ftp` window).
    pub ftp: bool,
    /// Write the point cloud, depth and rig.
    pub with_rig: bool,
}

impl Default for ExampleOptions {
    fn default() -> Self {
        Self { width: 320, height: 256, ftp: false, with_rig: true }
    }
}

fn wrap(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w <= -PI { w + TAU } else { w }
}

/// Deterministic noise in `[-1, 1]` (an integer hash; no RNG dependency needed).
fn noise(i: usize, k: usize) -> f64 {
    let mut h = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (k as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    h ^= h >> 31;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 29;
    (h % 2001) as f64 / 1000.0 - 1.0
}

/// The example's frequencies, steps, pattern width and camera focal length.
const FREQS: [u32; 3] = [73, 64, 56];
const STEPS: usize = 4;
const PW: f64 = 912.0;
const FX: f64 = 400.0;

/// The scene: a plane at 500 mm with a Gaussian bump, and a shadow patch the projector cannot
/// reach; returns the true projector column (NaN in the shadow) and depth per pixel.
fn scene(w: usize, h: usize) -> (Vec<f64>, Vec<f32>) {
    let pw = PW;
    let (cx, cy) = (w as f64 / 2.0, h as f64 / 2.0);
    let bump = |x: f64, y: f64| {
        let r2 = (x - cx).powi(2) + (y - cy).powi(2);
        30.0 * (-r2 / (2.0 * (w as f64 / 6.0).powi(2))).exp()
    };
    let shadow =
        |x: usize, y: usize| x * 10 > w * 8 && x * 10 < w * 9 && y * 10 > h && y * 10 < h * 3;
    let n = w * h;
    let mut xp = vec![f64::NAN; n]; // true projector column
    let mut z_true = vec![0f32; n];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let hgt = bump(x as f64, y as f64);
            z_true[i] = (500.0 - hgt) as f32;
            if !shadow(x, y) {
                xp[i] = 20.0 + x as f64 * 0.85 * pw / w as f64 + 2.0 * hgt;
            }
        }
    }

    (xp, z_true)
}

/// Writes the capture folder (frames, `capture.toml`, truth depth, optional rig); returns the
/// frames.
fn write_capture(
    cap: &Path,
    opts: &ExampleOptions,
    xp: &[f64],
    z_true: &[f32],
) -> std::io::Result<Vec<Vec<u8>>> {
    let (w, h) = (opts.width, opts.height);
    let (freqs, steps, pw) = (FREQS, STEPS, PW);
    let (fx, cx, cy) = (FX, w as f64 / 2.0, h as f64 / 2.0);
    let n = w * h;
    let mut files = Vec::new();
    let mut frames: Vec<Vec<u8>> = Vec::new();
    for &f in &freqs {
        for k in 0..steps {
            let delta = TAU * k as f64 / steps as f64;
            let img: Vec<u8> = (0..n)
                .map(|i| {
                    let v = if xp[i].is_nan() {
                        20.0
                    } else {
                        110.0 + 80.0 * (TAU * f64::from(f) * xp[i] / pw + delta).cos()
                    };
                    (v + 2.0 * noise(i, frames.len())).round().clamp(0.0, 255.0) as u8
                })
                .collect();
            let name = CaptureSpec::default_file_name(f, k as u32);
            let png = image::GrayImage::from_raw(w as u32, h as u32, img.clone()).expect("size");
            let mut bytes = std::io::Cursor::new(Vec::new());
            png.write_to(&mut bytes, image::ImageFormat::Png).map_err(std::io::Error::other)?;
            io::atomic_write(&cap.join(&name), bytes.get_ref())?;
            files.push(name);
            frames.push(img);
        }
    }
    let spec = CaptureSpec {
        pattern: PatternSpec {
            width: 912,
            height: 1140,
            orientation: Orientation::Vertical,
            steps: steps as u32,
            frequencies: freqs.to_vec(),
            shift: 1,
            offset: 0.0,
            gamma: None,
        },
        images: ImagesSpec { files },
        gray: None,
    };
    io::atomic_write(&cap.join("capture.toml"), spec.to_toml().as_bytes())?;
    npy::write(&cap.join("truth/depth.npy"), &[h, w], z_true)?;
    if opts.with_rig {
        let rig = format!(
            "[camera]\nwidth = {w}\nheight = {h}\nfx = {fx}\nfy = {fx}\ncx = {cx}\ncy = {cy}\n\
             distortion = [0.0, 0.0, 0.0, 0.0, 0.0]\n\n[projector]\nwidth = 912\nheight = 1140\n\
             fx = 1100.0\nfy = 2200.0\ncx = 456.0\ncy = 1109.0\ndistortion = [0.0, 0.0, 0.0, 0.0, 0.0]\n\n\
             [pose]\nrotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\n\
             translation = [-120.0, 0.0, 0.0]\n"
        );
        io::atomic_write(&cap.join("rig.toml"), rig.as_bytes())?;
    }

    Ok(frames)
}

/// The example's own decode and its truth comparison.
struct Decoded {
    wrapped: Vec<Vec<f32>>,
    modulation: Vec<f32>,
    background: Vec<f32>,
    valid: Vec<bool>,
    beats: Vec<Vec<f32>>,
    order: Vec<f32>,
    confidence: Vec<f32>,
    phase: Vec<f32>,
    error: Vec<f32>,
    depth: Vec<f32>,
    points: Vec<ply::PlyPoint>,
}

/// Decodes the frames (eq. 10 with shift = +1, offset = 0) with heterodyne unwrapping
/// (eqs. 16–25), and compares with the true projector columns `xp`.
fn decode(frames: &[Vec<u8>], w: usize, h: usize, xp: &[f64]) -> Decoded {
    let (steps, pw) = (STEPS, PW);
    let (fx, cx, cy) = (FX, w as f64 / 2.0, h as f64 / 2.0);
    let n = w * h;
    let mut wrapped = vec![vec![0f32; n]; 3];
    let mut modulation = vec![0f32; n];
    let mut background = vec![0f32; n];
    for (fi, wr) in wrapped.iter_mut().enumerate() {
        for i in 0..n {
            let (mut s, mut c, mut a) = (0.0, 0.0, 0.0);
            for k in 0..steps {
                let v = f64::from(frames[fi * steps + k][i]);
                let d = TAU * k as f64 / steps as f64;
                s += v * d.sin();
                c += v * d.cos();
                a += v;
            }
            wr[i] = (-s).atan2(c) as f32;
            if fi == 0 {
                modulation[i] = (2.0 / steps as f64 * (s * s + c * c).sqrt()) as f32;
                background[i] = (a / steps as f64) as f32;
            }
        }
    }
    let valid: Vec<bool> = modulation.iter().map(|&b| b >= 10.0).collect();
    let nan_unless = |v: f64, ok: bool| if ok { v as f32 } else { f32::NAN };
    let (f1, f2, f3) = (73.0, 64.0, 56.0);
    let (f12, f23) = (f1 - f2, f2 - f3);
    let f123 = f12 - f23;
    let mut beats = vec![vec![0f32; n]; 3];
    let mut order = vec![f32::NAN; n];
    let mut confidence = vec![f32::NAN; n];
    let mut phase = vec![f32::NAN; n];
    let mut error = vec![f32::NAN; n];
    let mut depth = vec![f32::NAN; n];
    let mut points = Vec::new();
    for i in 0..n {
        let p: Vec<f64> = wrapped.iter().map(|w| f64::from(w[i])).collect();
        let b12 = wrap(p[0] - p[1]);
        let b23 = wrap(p[1] - p[2]);
        let b123 = wrap(b12 - b23);
        beats[0][i] = b12 as f32;
        beats[1][i] = b23 as f32;
        beats[2][i] = b123 as f32;
        let abs123 = b123.rem_euclid(TAU);
        let k12 = ((f12 / f123 * abs123 - b12) / TAU).round();
        let phi12 = b12 + TAU * k12;
        let r = (f1 / f12 * phi12 - p[0]) / TAU;
        let k1 = r.round();
        let ok = valid[i];
        order[i] = nan_unless(k1, ok);
        confidence[i] = nan_unless(1.0 - 2.0 * (r - k1).abs(), ok);
        let phi1 = p[0] + TAU * k1;
        phase[i] = nan_unless(phi1, ok);
        if ok && xp[i].is_finite() {
            error[i] = (phi1 - TAU * f1 * xp[i] / pw) as f32;
            let (x, y) = ((i % w) as f64, (i / w) as f64);
            // Height back from the phase: xp = 20 + 0.85·x·pw/w + 2 h.
            let hgt = (phi1 / (TAU * f1) * pw - 20.0 - 0.85 * x * pw / w as f64) / 2.0;
            let z = 500.0 - hgt;
            depth[i] = z as f32;
            points.push(ply::PlyPoint {
                xyz: [((x - cx) * z / fx) as f32, ((y - cy) * z / fx) as f32, z as f32],
                quality: modulation[i],
            });
        }
    }
    Decoded {
        wrapped,
        modulation,
        background,
        valid,
        beats,
        order,
        confidence,
        phase,
        error,
        depth,
        points,
    }
}

/// Writes `root/capture` and `root/out`; returns the OUT folder.
pub fn write_example(root: &Path, opts: &ExampleOptions) -> std::io::Result<PathBuf> {
    let (w, h) = (opts.width, opts.height);
    let cap = root.join("capture");
    let out = root.join("out");
    std::fs::create_dir_all(cap.join("truth"))?;
    std::fs::create_dir_all(out.join("intermediate"))?;
    let freqs = FREQS;
    let steps = STEPS;
    let (xp, z_true) = scene(w, h);
    let frames = write_capture(&cap, opts, &xp, &z_true)?;
    let Decoded {
        wrapped,
        modulation,
        background,
        valid,
        beats,
        order,
        confidence,
        phase,
        error,
        depth,
        points,
    } = decode(&frames, w, h, &xp);
    let n = w * h;
    let mask: Vec<u8> = valid.iter().map(|&v| if v { 255 } else { 0 }).collect();

    let mut panels = Vec::new();
    let mut put =
        |file: String, kind: &str, title: String, eq: &str, data: &[f32]| -> std::io::Result<()> {
            npy::write(&out.join(&file), &[h, w], data)?;
            panels.push(PanelEntry::new(&file, kind, &title, eq));
            Ok(())
        };
    for (fi, f) in freqs.iter().enumerate() {
        put(
            format!("intermediate/wrapped_f{f}.npy"),
            "wrapped_phase",
            format!("Wrapped phase, f = {f}"),
            "eq. 10",
            &wrapped[fi],
        )?;
    }
    for (b, name) in beats.iter().zip(["f12", "f23", "f123"]) {
        put(format!("intermediate/beat_{name}.npy"), "beat_phase", String::new(), "", b)?;
    }
    put(
        "intermediate/order.npy".into(),
        "fringe_order",
        "Fringe order k, f = 73".into(),
        "eq. 24",
        &order,
    )?;
    put("intermediate/confidence.npy".into(), "confidence", String::new(), "", &confidence)?;
    put("intermediate/background.npy".into(), "background", String::new(), "", &background)?;
    put(
        "intermediate/error.npy".into(),
        "error",
        "Phase error vs truth, f = 73".into(),
        "",
        &error,
    )?;
    let mut ftp = None;
    if opts.ftp {
        let frame = crate::maps::Map {
            width: w,
            height: h,
            data: frames[0].iter().map(|&v| f32::from(v)).collect(),
        };
        let spec = crate::maps::log_spectrum(&frame);
        let [u, v] = crate::maps::first_order_peak(&spec).unwrap_or([10.0, 0.0]);
        let r = (u * u + v * v).sqrt() / 2.0;
        npy::write(&out.join("intermediate/spectrum.npy"), &[h, w], &spec.data)?;
        let mut info = FtpInfo::default();
        info.window = Some(FtpWindow::new("hann", [u as f32, v as f32], [r as f32, r as f32]));
        info.spectrum = Some("intermediate/spectrum.npy".into());
        ftp = Some(info);
    }
    npy::write(&out.join("phase.npy"), &[h, w], &phase)?;
    npy::write(&out.join("modulation.npy"), &[h, w], &modulation)?;
    let mask_png = image::GrayImage::from_raw(w as u32, h as u32, mask).expect("size");
    let mut bytes = std::io::Cursor::new(Vec::new());
    mask_png.write_to(&mut bytes, image::ImageFormat::Png).map_err(std::io::Error::other)?;
    io::atomic_write(&out.join("mask.png"), bytes.get_ref())?;
    let mut names = vec!["phase.npy", "modulation.npy", "mask.png"];
    if opts.with_rig {
        npy::write(&out.join("depth.npy"), &[h, w], &depth)?;
        ply::write(&out.join("points.ply"), &points, "synthetic example")?;
        names.extend(["depth.npy", "points.ply"]);
    }
    let valid_fraction = valid.iter().filter(|&&v| v).count() as f64 / n as f64;
    let rms = (error.iter().filter(|e| e.is_finite()).map(|&e| f64::from(e).powi(2)).sum::<f64>()
        / points.len().max(1) as f64)
        .sqrt();
    let mut m = Manifest::default();
    m.tool = Some("fringe".into());
    m.version = Some(env!("CARGO_PKG_VERSION").into());
    m.capture = Some(cap.display().to_string());
    m.method = Some(if opts.ftp { "ftp" } else { "phase-shift" }.into());
    m.unwrap = Some(if opts.ftp { "least-squares" } else { "heterodyne" }.into());
    (m.width, m.height, m.steps) = (Some(w), Some(h), Some(steps as u32));
    m.frequencies = freqs.to_vec();
    m.orientation = Some("vertical".into());
    m.phase_frequency = Some(73);
    m.valid_fraction = Some(valid_fraction);
    m.files = names.iter().map(|s| s.to_string()).collect();
    m.panels = panels;
    m.warnings = vec![format!(
        "{:.1}% of pixels below modulation threshold 10",
        100.0 * (1.0 - valid_fraction)
    )];
    m.extra.insert(
        "truth".into(),
        serde_json::json!({"rms_phase_error_rad": rms, "wrong_order_fraction": 0.0}),
    );
    m.entries.ftp = ftp;
    io::atomic_write(&out.join(crate::manifest::MANIFEST_FILE), &m.to_json())?;
    Ok(out)
}

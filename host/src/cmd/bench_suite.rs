//! Benchmark cases of the reconstruction suite (registered into `fringe bench`), and
//! `fringe bench --compare`: FTP against four-step three-frequency decoding across noise levels
//! on the same simulated object (the paper's Fig. 16 comparison, as numbers).

use std::time::Instant;

use anyhow::Context;
use fringe_recon::capture::PatternSpec;
use fringe_recon::decode::{DecodePlan, Decoded, SimdPath, Thresholds, synthetic_frames_u8};
use fringe_recon::ftp::{Ftp, FtpParams};
use fringe_recon::fused::{ConfidenceTest, FusedOut, FusedPlan};
use fringe_recon::spatial::{PoissonDct, least_squares, weighted_least_squares, wrapped_diff};
use fringe_recon::unwrap::UnwrapMethod;

use super::bench::{Case, Runner};

const TH: Thresholds = Thresholds { min_modulation: 5.0, saturation: 255.0, min_background: 0.0 };

/// The fused decode as `fringe reconstruct --unwrap fused` runs it: the noise pre-pass on
/// sampled rows, then the foundation decoder's streaming pass with the fused kernel and its
/// confidence test inside it (phase, modulation, mask and confidence, as the heterodyne
/// decode gives phase, modulation and mask).
pub struct FusedBench {
    plan: DecodePlan,
    /// The kernel build both decodes run on.
    path: SimdPath,
    fused: FusedPlan,
    /// The fused decode (phase, modulation, mask).
    out: Decoded,
    /// The heterodyne decode of [`Self::run_heterodyne`].
    het: Decoded,
    inter: fringe_recon::decode::Intermediates,
    /// Confidence `Λ` of [`Self::run`].
    confidence: Vec<f32>,
}

impl FusedBench {
    /// Plans for a `w × h` camera and the paper's 73/64/56, 4 steps, on the best SIMD path.
    pub fn new(w: usize, h: usize) -> anyhow::Result<Self> {
        Self::with_path(w, h, SimdPath::detect())
    }

    /// [`Self::new`] on a chosen (supported) SIMD path.
    pub fn with_path(w: usize, h: usize, path: SimdPath) -> anyhow::Result<Self> {
        let p = PatternSpec::dlp4500(&[73, 64, 56], 4);
        let n = w * h;
        let plan = DecodePlan::new(&p, w, h, UnwrapMethod::Heterodyne, TH)?;
        let inter = plan.new_intermediates();
        Ok(Self {
            plan,
            path,
            fused: FusedPlan::new(&p.frequencies)?,
            out: Decoded::new(w, h),
            het: Decoded::new(w, h),
            inter,
            confidence: vec![0.0; n],
        })
    }

    /// One decode of `frames`.
    pub fn run(&mut self, frames: &[&[u8]]) {
        let test = ConfidenceTest { sigma: None, min_llr: 12.0 };
        let (fused, out, conf) = (&self.fused, &mut self.out, &mut self.confidence);
        self.plan.decode_fused_with(self.path, fused, frames, out, conf, test, None);
    }

    /// The heterodyne decode of `frames` into `het`, with the wrapped phases kept.
    pub fn run_heterodyne(&mut self, frames: &[&[u8]]) {
        self.plan.decode_with(self.path, frames, &mut self.het, Some(&mut self.inter));
    }
}

/// One synthetic fringe frame (f = 73 of the 73/64/56 set, step 0) as `f32`.
pub(crate) fn ftp_frame(w: usize, h: usize) -> Vec<f32> {
    let p = PatternSpec::dlp4500(&[73], 1);
    synthetic_frames_u8(&p, w, h).remove(0).into_iter().map(f32::from).collect()
}

/// Appends the suite's cases.
pub fn extra_cases(size: (usize, usize), v: &mut Vec<Case>) {
    v.push(Case {
        name: "ftp-one-frame".into(),
        frames: 1,
        input_bytes: 4 * size.0 * size.1,
        output_bytes: 8 * size.0 * size.1,
        setup: Box::new(|w, h| {
            let frame = ftp_frame(w, h);
            let ftp = Ftp::new(w, h);
            let params = FtpParams::default();
            Ok(Box::new(move || {
                let r = ftp.run(&frame, None, None, 255.0, &params).expect("fringes");
                std::hint::black_box(&r);
            }) as Runner)
        }),
    });
    v.push(Case {
        name: "least-squares-dct-unwrap".into(),
        frames: 1,
        input_bytes: 4 * size.0 * size.1,
        output_bytes: 4 * size.0 * size.1,
        setup: Box::new(|w, h| {
            let psi: Vec<f32> = (0..w * h)
                .map(|i| {
                    let (x, y) = ((i % w) as f32, (i / w) as f32);
                    wrapped_diff(0.45 * x + 0.05 * y + 3.0 * (x / w as f32 * 6.0).sin())
                })
                .collect();
            let solver = PoissonDct::new(w, h);
            Ok(Box::new(move || {
                let r = least_squares(&psi, w, h, &solver, true).expect("valid");
                std::hint::black_box(&r);
            }) as Runner)
        }),
    });
    v.push(fused_case("phase-shift-fused", size, SimdPath::detect()));
    // Beside `phase-shift-heterodyne-avx2` (see `bench::cases`): the ratio on AVX2 machines.
    if SimdPath::detect() != SimdPath::Avx2 && SimdPath::Avx2.is_supported() {
        v.push(fused_case("phase-shift-fused-avx2", size, SimdPath::Avx2));
    }
    v.push(fused_kernel_case(size));
}

/// The fused decode of [`FusedBench`] on `path`.
fn fused_case(name: &str, size: (usize, usize), path: SimdPath) -> Case {
    Case {
        name: name.into(),
        frames: 12,
        input_bytes: 12 * size.0 * size.1,
        // Phase, modulation, mask and confidence.
        output_bytes: 13 * size.0 * size.1,
        setup: Box::new(move |w, h| {
            let data = synthetic_frames_u8(&PatternSpec::dlp4500(&[73, 64, 56], 4), w, h);
            let mut b = FusedBench::with_path(w, h, path)?;
            Ok(Box::new(move || {
                let refs: Vec<&[u8]> = data.iter().map(Vec::as_slice).collect();
                b.run(&refs);
                std::hint::black_box(&b.out.phase);
            }) as Runner)
        }),
    }
}

/// The fused kernel alone on precomputed wrapped phases (to separate it from the wrapped stage).
fn fused_kernel_case(size: (usize, usize)) -> Case {
    Case {
        name: "fused-kernel-only".into(),
        frames: 3,
        input_bytes: 16 * size.0 * size.1,
        output_bytes: 16 * size.0 * size.1,
        setup: Box::new(|w, h| {
            let data = synthetic_frames_u8(&PatternSpec::dlp4500(&[73, 64, 56], 4), w, h);
            let mut b = FusedBench::new(w, h)?;
            let refs: Vec<&[u8]> = data.iter().map(Vec::as_slice).collect();
            b.run_heterodyne(&refs);
            drop(refs);
            drop(data);
            let (mut order, mut resid) = (vec![0f32; w * h], vec![0f32; w * h]);
            Ok(Box::new(move || {
                let wr: Vec<&[f32]> = b.inter.wrapped.iter().map(Vec::as_slice).collect();
                let m = b.het.modulation.as_slice();
                b.fused.decode(
                    &wr,
                    &[m, m, m],
                    FusedOut {
                        phase: &mut b.out.phase,
                        order: &mut order,
                        margin: &mut b.confidence,
                        resid: &mut resid,
                    },
                );
                std::hint::black_box(&b.out.phase);
            }) as Runner)
        }),
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

/// `fringe bench --compare`: the fused/heterodyne speed ratio at `size`, then for noise
/// σ = 0..=8 the RMS phase error of FTP (one frame) and of four-step three-frequency decoding
/// (heterodyne, and fused) on the simulated demo object.
pub fn compare(json: bool, size: (usize, usize), repeat: usize) -> anyhow::Result<()> {
    // Speed ratio, interleaved in one run.
    let (w, h) = size;
    let data = synthetic_frames_u8(&PatternSpec::dlp4500(&[73, 64, 56], 4), w, h);
    let refs: Vec<&[u8]> = data.iter().map(Vec::as_slice).collect();
    let het = DecodePlan::new(
        &PatternSpec::dlp4500(&[73, 64, 56], 4),
        w,
        h,
        UnwrapMethod::Heterodyne,
        TH,
    )?;
    let mut out = Decoded::new(w, h);
    let mut fb = FusedBench::new(w, h)?;
    het.decode(&refs, &mut out, None);
    fb.run(&refs);
    let (mut th, mut tf) = (Vec::new(), Vec::new());
    for _ in 0..repeat.max(3) {
        let t = Instant::now();
        het.decode(&refs, &mut out, None);
        th.push(t.elapsed().as_secs_f64() * 1e3);
        let t = Instant::now();
        fb.run(&refs);
        tf.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let (mh, mf) = (median(th), median(tf));
    drop((data, fb, out));
    if json {
        println!(
            "{}",
            serde_json::json!({"name": "fused-vs-heterodyne", "width": w, "height": h, "frames": 12,
                "heterodyne_median_ms": mh, "fused_median_ms": mf, "ratio": mf / mh})
        );
    } else {
        println!(
            "fused vs heterodyne ({w}x{h}, 12 frames): heterodyne {mh:.2} ms, fused {mf:.2} ms, ratio {:.2}",
            mf / mh
        );
        println!("\nFTP vs four-step three-frequency (73/64/56), demo object, 640x512 camera");
        println!(
            "{:>6}  {:>12} {:>9}  {:>14} {:>9}  {:>12}",
            "sigma", "FTP rms rad", "FTP wrong", "4-step het rms", "het wrong", "fused rms"
        );
    }
    let (cw, ch) = (640usize, 512usize);
    let spec = PatternSpec::dlp4500(&[73, 64, 56], 4);
    for sigma in 0..=8 {
        let set = fringe_recon::patterns::PatternSet::from_spec(&spec);
        let opts = fringe_sim::SimOptions {
            noise_sigma: f64::from(sigma),
            seed: 3,
            ..fringe_sim::SimOptions::default()
        };
        let sim = fringe_sim::builtin(fringe_sim::SceneKind::Demo, cw as u32, ch as u32, set, opts)
            .context("simulator")?;
        let frames: Vec<Vec<u8>> = sim.render_all().into_iter().map(|g| g.data).collect();
        let truth = sim.truth();
        let tphase: Vec<f64> =
            truth.projector_x.iter().map(|x| std::f64::consts::TAU * 73.0 * x / 912.0).collect();
        // Four-step heterodyne and fused.
        let refs: Vec<&[u8]> = frames.iter().map(Vec::as_slice).collect();
        let mut fb = FusedBench::new(cw, ch)?;
        fb.run(&refs);
        fb.run_heterodyne(&refs);
        let het = &fb.het;
        let stats = |phase: &[f32], valid: &dyn Fn(usize) -> bool, align: bool| -> (f64, f64) {
            let mut e: Vec<f64> = (0..cw * ch)
                .filter(|&p| valid(p) && phase[p].is_finite() && tphase[p].is_finite())
                .map(|p| f64::from(phase[p]) - tphase[p])
                .collect();
            if align && !e.is_empty() {
                let mut ks: Vec<i64> =
                    e.iter().map(|x| (x / std::f64::consts::TAU).round() as i64).collect();
                ks.sort_unstable();
                let k0 = ks[ks.len() / 2] as f64 * std::f64::consts::TAU;
                e.iter_mut().for_each(|x| *x -= k0);
            }
            let ok: Vec<f64> =
                e.iter().copied().filter(|x| x.abs() <= std::f64::consts::PI).collect();
            let rms = (ok.iter().map(|x| x * x).sum::<f64>() / ok.len().max(1) as f64).sqrt();
            (rms, 1.0 - ok.len() as f64 / e.len().max(1) as f64)
        };
        let (het_rms, het_wrong) = stats(&het.phase, &|p| het.mask[p] != 0, false);
        let (fused_rms, _) = stats(&fb.out.phase, &|p| fb.out.mask[p] != 0, false);
        // FTP on frame 0 (f = 73, step 0), weighted least-squares unwrapping.
        let frame: Vec<f32> = frames[0].iter().map(|&v| f32::from(v)).collect();
        let r = Ftp::new(cw, ch).run(&frame, None, None, 255.0, &FtpParams::default())?;
        let valid: Vec<bool> = r.modulation.data.iter().map(|&b| b > 5.0).collect();
        let wts: Vec<f32> = r.modulation.data.iter().map(|b| (b / 100.0).min(1.0)).collect();
        let solver = PoissonDct::new(cw, ch);
        let un = weighted_least_squares(
            &r.wrapped.data,
            cw,
            ch,
            Some(&valid),
            Some(&wts),
            &solver,
            1e-4,
            60,
        )?;
        let (ftp_rms, ftp_wrong) = stats(&un.phase, &|p| valid[p], true);
        if json {
            println!(
                "{}",
                serde_json::json!({"name": "compare-ftp-vs-phase-shift", "sigma": sigma,
                    "width": cw, "height": ch, "ftp_rms_rad": ftp_rms, "ftp_wrong_fraction": ftp_wrong,
                    "phase_shift_rms_rad": het_rms, "phase_shift_wrong_fraction": het_wrong,
                    "fused_rms_rad": fused_rms})
            );
        } else {
            println!(
                "{sigma:>6}  {ftp_rms:>12.4} {:>8.3}%  {het_rms:>14.4} {:>8.3}%  {fused_rms:>12.4}",
                100.0 * ftp_wrong,
                100.0 * het_wrong
            );
        }
    }
    if !json {
        println!(
            "\nFTP uses 1 frame, phase shifting 12: FTP is faster but its error is several times \
             larger and grows with noise (paper Fig. 16)."
        );
    }
    Ok(())
}

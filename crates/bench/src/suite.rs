//! Benchmark cases of the reconstruction suite (registered into [`crate::cases`]): FTP, least
//! squares and the fused decode.

use fringe_recon::capture::PatternSpec;
use fringe_recon::decode::{DecodePlan, Decoded, SimdPath, Thresholds, synthetic_frames_u8};
use fringe_recon::ftp::{Ftp, FtpParams};
use fringe_recon::fused::{ConfidenceTest, FusedOut, FusedPlan};
use fringe_recon::spatial::{PoissonDct, least_squares, wrapped_diff};
use fringe_recon::unwrap::UnwrapMethod;

use crate::{BenchError, Case, Runner};

const TH: Thresholds = Thresholds { min_modulation: 5.0, saturation: 255.0, min_background: 0.0 };

/// The fused decode as `fringe reconstruct --unwrap fused` runs it: the noise pre-pass on
/// sampled rows, then the phase-shift decoder's streaming pass with the fused kernel and its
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
    pub fn new(w: usize, h: usize) -> Result<Self, BenchError> {
        Self::with_path(w, h, SimdPath::detect())
    }

    /// [`Self::new`] on a chosen (supported) SIMD path.
    pub fn with_path(w: usize, h: usize, path: SimdPath) -> Result<Self, BenchError> {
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
        let test = ConfidenceTest::default();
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
    // Beside `phase-shift-heterodyne-avx2` (see `crate::cases`): the ratio on AVX2 machines.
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

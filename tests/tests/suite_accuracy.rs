//! Accuracy figures of the reconstruction suite on the simulated demo scene:
//! fused decoding at σ = 2, 4, 8 against the inverse-variance bound and wrong-order targets,
//! and FTP at σ = 2.

use fringe_recon::capture::PatternSpec;
use fringe_recon::decode::{DecodePlan, Decoded, Thresholds};
use fringe_recon::ftp::{Ftp, FtpParams};
use fringe_recon::fused::{ConfidenceTest, FusedPlan};
use fringe_recon::patterns::PatternSet;
use fringe_recon::spatial::{PoissonDct, weighted_least_squares, wrapped_diff};
use fringe_recon::unwrap::UnwrapMethod;
use fringe_sim::{SceneKind, SimOptions, Truth};

const TAU: f64 = std::f64::consts::TAU;

fn simulate(spec: &PatternSpec, w: u32, h: u32, sigma: f64, seed: u64) -> (Vec<Vec<u8>>, Truth) {
    let set = PatternSet::from_spec(spec);
    let opts = SimOptions { noise_sigma: sigma, seed, ..SimOptions::default() };
    let sim = fringe_sim::builtin(SceneKind::Demo, w, h, set, opts).expect("simulator");
    let frames = sim.render_all().into_iter().map(|g| g.data).collect();
    (frames, sim.truth())
}

struct FusedStats {
    rms: f64,
    bound: f64,
    wrong: f64,
    wrong_unflagged: usize,
    flagged: f64,
}

fn fused_stats(sigma: f64) -> FusedStats {
    let (w, h) = (400usize, 320usize);
    let spec = PatternSpec::dlp4500(&[73, 64, 56], 4);
    let (frames, truth) = simulate(&spec, w as u32, h as u32, sigma, 11);
    let th = Thresholds { min_modulation: 5.0, saturation: 255.0, min_background: 0.0 };
    let plan = DecodePlan::new(&spec, w, h, UnwrapMethod::Heterodyne, th).unwrap();
    let mut dec = Decoded::new(w, h);
    let refs: Vec<&[u8]> = frames.iter().map(Vec::as_slice).collect();
    let n = w * h;
    let fused = FusedPlan::new(&spec.frequencies).unwrap();
    // The streaming decode `fringe reconstruct --unwrap fused` runs, with its confidence test...
    let mut conf = vec![0f32; n];
    let test = ConfidenceTest { sigma: None, min_llr: 12.0 };
    let s = plan.decode_fused(&fused, &refs, &mut dec, &mut conf, test, None);
    let valid: Vec<bool> = dec.mask.iter().map(|&m| m != 0).collect();
    // ...and without it (every decoded pixel's phase, to count wrong orders among them).
    let mut all = Decoded::new(w, h);
    let mut conf_all = vec![0f32; n];
    let keep = ConfidenceTest { sigma: None, min_llr: f32::NEG_INFINITY };
    let s_all = plan.decode_fused(&fused, &refs, &mut all, &mut conf_all, keep, None);
    assert_eq!((s_all.flagged, s_all.valid, s_all.kappa), (0, s.valid, s.kappa));
    assert_eq!(conf_all, conf, "the confidence map does not depend on the threshold");
    let before: Vec<bool> = all.mask.iter().map(|&m| m != 0).collect();
    for p in 0..n {
        // The test masks exactly the pixels whose confidence is below the threshold.
        assert_eq!(valid[p], before[p] && conf[p] >= 12.0, "pixel {p}");
        if valid[p] {
            assert_eq!(dec.phase[p].to_bits(), all.phase[p].to_bits(), "pixel {p}");
        } else {
            assert!(dec.phase[p].is_nan(), "pixel {p}: masked but not NaN");
        }
    }
    assert_eq!(before.iter().zip(&valid).filter(|(b, v)| **b && !**v).count(), s.flagged);
    let ph = &all.phase;
    let f2: f64 = [73f64, 64.0, 56.0].iter().map(|f| f * f).sum();
    let (mut se, mut sb, mut ok, mut lit, mut wrong, mut wrong_unflagged) =
        (0f64, 0f64, 0usize, 0usize, 0usize, 0usize);
    for p in 0..n {
        let tx = truth.projector_x[p];
        if !before[p] || !tx.is_finite() {
            continue;
        }
        lit += 1;
        let e = f64::from(ph[p]) - TAU * 73.0 * tx / 912.0;
        if e.abs() > std::f64::consts::PI {
            wrong += 1;
            if valid[p] {
                wrong_unflagged += 1;
            }
            continue;
        }
        ok += 1;
        se += e * e;
        // The bound from the simulator's true modulation B, not the decoded one.
        let b = f64::from(truth.modulation[p]);
        sb += 2.0 / 4.0 * sigma * sigma / (b * b) * 73.0 * 73.0 / f2;
    }
    FusedStats {
        rms: (se / ok as f64).sqrt(),
        bound: (sb / ok as f64).sqrt(),
        wrong: wrong as f64 / lit as f64,
        wrong_unflagged,
        flagged: s.flagged as f64 / s.valid.max(1) as f64,
    }
}

#[test]
fn fused_sigma_2_is_at_the_bound_with_no_wrong_orders() {
    let s = fused_stats(2.0);
    eprintln!(
        "fused σ=2: RMS {:.5} rad, bound {:.5} ({:+.2}%), wrong {:.5}%, flagged {:.3}%",
        s.rms,
        s.bound,
        100.0 * (s.rms / s.bound - 1.0),
        100.0 * s.wrong,
        100.0 * s.flagged
    );
    // At the bound: not above it, and not below it either (a bound that low would mean the
    // errors or the bound are computed wrongly).
    assert!(
        s.rms <= 1.05 * s.bound && s.rms >= 0.85 * s.bound,
        "RMS {} vs bound {}",
        s.rms,
        s.bound
    );
    assert_eq!(s.wrong, 0.0);
}

#[test]
fn fused_sigma_4_and_8_wrong_orders_are_few_and_all_flagged() {
    for (sigma, limit) in [(4.0, 0.0012), (8.0, 0.027)] {
        let s = fused_stats(sigma);
        eprintln!(
            "fused σ={sigma}: RMS {:.5} rad, bound {:.5}, wrong {:.4}%, unflagged wrong {}, flagged {:.3}%",
            s.rms,
            s.bound,
            100.0 * s.wrong,
            s.wrong_unflagged,
            100.0 * s.flagged
        );
        assert!(s.wrong <= limit, "σ={sigma}: wrong {} > {limit}", s.wrong);
        assert_eq!(s.wrong_unflagged, 0, "σ={sigma}: wrong pixels not flagged");
        assert!(s.rms <= 1.10 * s.bound, "σ={sigma}: RMS {} vs bound {}", s.rms, s.bound);
    }
}

#[test]
fn ftp_on_the_smooth_demo_object_at_sigma_2() {
    let (w, h) = (480usize, 384usize);
    let spec = PatternSpec::dlp4500(&[64], 1);
    let (frames, truth) = simulate(&spec, w as u32, h as u32, 2.0, 5);
    let frame: Vec<f32> = frames[0].iter().map(|&v| f32::from(v)).collect();
    let r = Ftp::new(w, h).run(&frame, None, None, 255.0, &FtpParams::default()).unwrap();
    let valid: Vec<bool> = r.modulation.data.iter().map(|&b| b > 5.0).collect();
    let weights: Vec<f32> = r.modulation.data.iter().map(|b| (b / 100.0).min(1.0)).collect();
    let solver = PoissonDct::new(w, h);
    let un = weighted_least_squares(
        &r.wrapped.data,
        w,
        h,
        Some(&valid),
        Some(&weights),
        &solver,
        1e-4,
        60,
    )
    .unwrap();
    // Away from edges: 24 pixels from the border and from any truth-phase jump (object edge).
    let tphase: Vec<f64> = truth.projector_x.iter().map(|x| TAU * 64.0 * x / 912.0).collect();
    let m = 24usize;
    let near_edge = |x: usize, y: usize| -> bool {
        for dy in [-(m as isize), 0, m as isize] {
            for dx in [-(m as isize), 0, m as isize] {
                let (xx, yy) = (x as isize + dx, y as isize + dy);
                let (a, b) = (tphase[y * w + x], tphase[yy as usize * w + xx as usize]);
                // A smooth surface changes the phase by about the carrier only.
                let expect = TAU * 64.0 / 912.0 * 1.6 * dx.unsigned_abs() as f64;
                if !b.is_finite() || (b - a).abs() > expect + 3.0 {
                    return true;
                }
            }
        }
        false
    };
    let mut errs = Vec::new();
    for y in m..h - m {
        for x in m..w - m {
            let p = y * w + x;
            if !un.phase[p].is_finite() || !tphase[p].is_finite() || near_edge(x, y) {
                continue;
            }
            errs.push(f64::from(un.phase[p]) - tphase[p]);
        }
    }
    // Spatial unwrapping leaves one 2πk constant: remove it (median order).
    let mut ks: Vec<i64> = errs.iter().map(|e| (e / TAU).round() as i64).collect();
    ks.sort_unstable();
    let k0 = ks[ks.len() / 2] as f64 * TAU;
    let wrapped_rms =
        (errs.iter().map(|e| f64::from(wrapped_diff((e - k0) as f32)).powi(2)).sum::<f64>()
            / errs.len() as f64)
            .sqrt();
    let wrong = errs.iter().filter(|e| (*e - k0).abs() > std::f64::consts::PI).count();
    eprintln!(
        "FTP σ=2: RMS {wrapped_rms:.4} rad over {} pixels away from edges ({:.1}% of the image), {wrong} wrong orders",
        errs.len(),
        100.0 * errs.len() as f64 / (w * h) as f64
    );
    assert!(errs.len() > w * h / 3, "too few pixels compared");
    assert!(wrapped_rms <= 0.08, "FTP RMS {wrapped_rms}");
    assert!(wrong as f64 <= 0.001 * errs.len() as f64, "{wrong} order errors");
}

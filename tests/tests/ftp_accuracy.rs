//! FTP accuracy against the simulator's truth: one frame of 73 periods at read noise σ = 2 on
//! the smooth built-in scenes, RMS wrapped-phase error over the inner 90% of the image, and over
//! the outer 5% on each side, where the mirrored margins carry the transform.

use fringe_recon::capture::PatternSpec;
use fringe_recon::ftp::{Ftp, FtpParams};
use fringe_recon::patterns::PatternSet;
use fringe_sim::{SceneKind, SimOptions};
use std::f64::consts::TAU;

/// The wrapped differences between FTP's phase and the true projector phase of 73 periods at
/// the lit pixels of a `w × h` simulated frame, with whether each pixel lies in the inner 90%
/// (5% margin on each side), and how many pixels FTP left without a phase.
fn ftp_errors(
    kind: SceneKind,
    w: usize,
    h: usize,
    sigma: f64,
    params: &FtpParams,
) -> (Vec<(f64, bool)>, usize) {
    let spec = PatternSpec::dlp4500(&[73], 1);
    let opts = SimOptions { noise_sigma: sigma, seed: 11, ..SimOptions::default() };
    let sim = fringe_sim::builtin(kind, w as u32, h as u32, PatternSet::from_spec(&spec), opts)
        .expect("simulator");
    let frame: Vec<f32> = sim.render(0).data.iter().map(|&v| f32::from(v)).collect();
    let truth = sim.truth();
    let r = Ftp::new(w, h).run(&frame, None, None, 255.0, params).expect("ftp");
    let (mx, my) = (w / 20, h / 20);
    let mut errors = Vec::new();
    let mut blank = 0;
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let px = truth.projector_x[i];
            if !px.is_finite() {
                continue;
            }
            let p = f64::from(r.wrapped.data[i]);
            if !p.is_finite() {
                blank += 1;
                continue;
            }
            let t = TAU * 73.0 * px / 912.0;
            let d = p - t;
            let inner = (mx..w - mx).contains(&x) && (my..h - my).contains(&y);
            errors.push((d - TAU * (d / TAU).round(), inner));
        }
    }
    assert!(errors.len() > (w * h) / 2, "only {} lit pixels", errors.len());
    (errors, blank)
}

/// RMS of the errors of the inner 90% (`inner`) or of the outer 5% on each side.
fn rms(errors: &[(f64, bool)], inner: bool) -> f64 {
    let part: Vec<f64> = errors.iter().filter(|e| e.1 == inner).map(|e| e.0).collect();
    (part.iter().map(|d| d * d).sum::<f64>() / part.len() as f64).sqrt()
}

/// The limit of the default FTP (measured-extent Tukey window, 5% apodisation) on one smooth
/// simulated frame at σ = 2: 0.03 rad RMS over the inner 90%.
const LIMIT_RAD: f64 = 0.03;

/// The limit on the outer 5% of each side, where the window's impulse response reaches past the
/// border into the mirrored margin (whose `+1` lobe carries the conjugate object phase across
/// the left and right borders).
const BORDER_LIMIT_RAD: f64 = 0.15;

/// An error beyond this would put a fringe order in doubt: no pixel may reach it.
const WRONG_ORDER_RAD: f64 = std::f64::consts::FRAC_PI_2;

#[test]
fn ftp_reaches_0_03_rad_on_the_smooth_demo_relief_at_sigma_2() {
    let (errors, blank) = ftp_errors(SceneKind::Demo, 2448, 2048, 2.0, &FtpParams::default());
    let (inner, outer) = (rms(&errors, true), rms(&errors, false));
    let worst = errors.iter().filter(|e| !e.1).map(|e| e.0.abs()).fold(0.0, f64::max);
    eprintln!(
        "FTP on the demo relief, 2448x2048, sigma 2: {inner:.4} rad RMS (inner 90%), \
         {outer:.4} rad RMS and {worst:.3} rad at worst (outer 5% of each side), {blank} blank"
    );
    assert!(inner <= LIMIT_RAD, "FTP RMS {inner:.4} rad > {LIMIT_RAD}");
    assert_eq!(blank, 0, "FTP left lit pixels without a phase");
    assert!(outer <= BORDER_LIMIT_RAD, "border RMS {outer:.4} rad > {BORDER_LIMIT_RAD}");
    assert!(worst < WRONG_ORDER_RAD, "border error {worst:.3} rad: a wrong order");
}

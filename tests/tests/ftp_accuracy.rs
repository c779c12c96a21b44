//! FTP accuracy against the simulator's truth: one frame of 73 periods at read noise σ = 2 on
//! the smooth built-in scenes, RMS wrapped-phase error over the inner 90% of the image.

use fringe_recon::capture::PatternSpec;
use fringe_recon::ftp::{Ftp, FtpParams};
use fringe_recon::patterns::PatternSet;
use fringe_sim::{SceneKind, SimOptions};

/// RMS of the wrapped difference between FTP's phase and the true projector phase of 73
/// periods, over the lit pixels of the inner 90% (5% margin on each side).
fn ftp_rms(kind: SceneKind, w: usize, h: usize, sigma: f64, params: &FtpParams) -> f64 {
    let spec = PatternSpec::dlp4500(&[73], 1);
    let opts = SimOptions { noise_sigma: sigma, seed: 11, ..SimOptions::default() };
    let sim = fringe_sim::builtin(kind, w as u32, h as u32, PatternSet::from_spec(&spec), opts)
        .expect("simulator");
    let frame: Vec<f32> = sim.render(0).data.iter().map(|&v| f32::from(v)).collect();
    let truth = sim.truth();
    let r = Ftp::new(w, h).run(&frame, None, None, 255.0, params).expect("ftp");
    let (mx, my) = (w / 20, h / 20);
    let (mut s, mut n) = (0f64, 0usize);
    for y in my..h - my {
        for x in mx..w - mx {
            let i = y * w + x;
            let px = truth.projector_x[i];
            if !px.is_finite() {
                continue;
            }
            let t = std::f64::consts::TAU * 73.0 * px / 912.0;
            let d = f64::from(r.wrapped.data[i]) - t;
            let d = d - std::f64::consts::TAU * (d / std::f64::consts::TAU).round();
            s += d * d;
            n += 1;
        }
    }
    assert!(n > (w * h) / 2, "only {n} lit pixels");
    (s / n as f64).sqrt()
}

/// The limit of the default FTP (measured-extent Tukey window, 5% apodisation) on one smooth
/// simulated frame at σ = 2: 0.03 rad RMS over the inner 90%.
const LIMIT_RAD: f64 = 0.03;

#[test]
fn ftp_reaches_0_03_rad_on_the_smooth_demo_relief_at_sigma_2() {
    let rms = ftp_rms(SceneKind::Demo, 2448, 2048, 2.0, &FtpParams::default());
    eprintln!("FTP on the demo relief, 2448x2048, sigma 2: {rms:.4} rad RMS (inner 90%)");
    assert!(rms <= LIMIT_RAD, "FTP RMS {rms:.4} rad > {LIMIT_RAD}");
}

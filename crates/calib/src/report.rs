//! The calibration report: a text summary and a self-contained HTML page.
//!
//! Both list the reprojection error per view for camera and projector, the estimated
//! parameters with their standard deviations (`σ² (JᵀJ)⁻¹` at the optimum), the flatness of
//! the board triangulated from its own fringes, and advice drawn from the numbers. The HTML
//! page adds per-corner residual vector maps (scaled) and the corner coverage of both images.

use std::fmt::Write as _;

use crate::folder::{Calibration, PoseResult};

/// RMS of the finite residual vectors.
pub fn rms(res: &[[f64; 2]]) -> f64 {
    let v: Vec<f64> =
        res.iter().filter(|r| r[0].is_finite()).map(|r| r[0] * r[0] + r[1] * r[1]).collect();
    if v.is_empty() { f64::NAN } else { (v.iter().sum::<f64>() / v.len() as f64).sqrt() }
}

/// RMS over all poses of the camera (`true`) or projector residuals.
pub fn total_rms(cal: &Calibration, camera: bool) -> f64 {
    let all: Vec<[f64; 2]> = cal
        .poses
        .iter()
        .flat_map(|p| {
            if camera {
                p.camera_residuals.clone()
            } else {
                p.projector_residuals.clone().unwrap_or_default()
            }
        })
        .collect();
    rms(&all)
}

/// Specific advice from the numbers of a calibration.
pub fn advice(cal: &Calibration) -> Vec<String> {
    let mut out = Vec::new();
    let (cam, proj) = (total_rms(cal, true), total_rms(cal, false));
    for (device, camera) in [("camera", true), ("projector", false)] {
        let total = if camera { cam } else { proj };
        for p in &cal.poses {
            let r = if camera {
                rms(&p.camera_residuals)
            } else {
                p.projector_residuals.as_deref().map_or(f64::NAN, rms)
            };
            if r > 3.0 * total && r > 0.1 {
                out.push(format!(
                    "pose {} is an outlier in the {device} ({r:.3} px RMS against {total:.3} px overall): its corners may be detected in the wrong order, the board may have moved between the flat image and the fringes, or it is blurred; retake or remove it",
                    p.name
                ));
            }
        }
        if let Some(ratio) = edge_growth(cal, camera)
            && ratio > 2.0
        {
            out.push(format!(
                "{device} residuals grow towards the image edges ({ratio:.1}× the centre's): the distortion model is too small (try --distortion k1k2p1p2k3)"
            ));
        }
    }
    let flat: Vec<f64> = cal.poses.iter().filter_map(|p| p.flatness_rms_mm).collect();
    if let Some(worst) = flat.iter().copied().reduce(f64::max)
        && worst > 0.05
        && cal.rig.response.is_none()
    {
        out.push(format!(
            "the board triangulated from its own fringes deviates from a plane by up to {:.0} µm RMS: if it shows a ripple, the projector gamma is uncorrected (measure the response with a grey ramp and pre-compensate the patterns)",
            worst * 1000.0
        ));
    }
    let coverage = coverage(cal);
    if coverage < 0.5 {
        out.push(format!(
            "the corners cover only {:.0}% of the camera image: add poses with the board near the corners of the view, or distortion stays poorly determined",
            coverage * 100.0
        ));
    }
    if !cal.converged {
        out.push(
            "the optimiser stopped before converging: check the poses for gross errors".into(),
        );
    }
    if out.is_empty() {
        out.push("no problem found".into());
    }
    out
}

/// Ratio of the RMS residual of corners in the outer third of the image radius to the inner
/// third (`None` without enough corners in both).
fn edge_growth(cal: &Calibration, camera: bool) -> Option<f64> {
    let (w, h) = if camera {
        (cal.camera_size.0 as f64, cal.camera_size.1 as f64)
    } else {
        (f64::from(cal.rig.rig.projector.width), f64::from(cal.rig.rig.projector.height))
    };
    let r_max = 0.5 * w.hypot(h);
    let (mut inner, mut outer) = (Vec::new(), Vec::new());
    for p in &cal.poses {
        let (pts, res) = if camera {
            (&p.camera, Some(&p.camera_residuals))
        } else {
            match (&p.projector, &p.projector_residuals) {
                (Some(a), Some(b)) => (a, Some(b)),
                _ => continue,
            }
        };
        for (q, r) in pts.iter().zip(res?.iter()) {
            if !r[0].is_finite() {
                continue;
            }
            let d = (q[0] - w / 2.0).hypot(q[1] - h / 2.0) / r_max;
            if d < 0.33 {
                inner.push(*r);
            } else if d > 0.66 {
                outer.push(*r);
            }
        }
    }
    (inner.len() >= 20 && outer.len() >= 20).then(|| rms(&outer) / rms(&inner))
}

/// Share of a 10 × 8 grid of camera-image cells holding at least one corner.
pub fn coverage(cal: &Calibration) -> f64 {
    let (w, h) = (cal.camera_size.0 as f64, cal.camera_size.1 as f64);
    let mut cells = [[false; 10]; 8];
    for p in &cal.poses {
        for c in &p.camera {
            let (i, j) = ((c[0] / w * 10.0) as usize, (c[1] / h * 8.0) as usize);
            if i < 10 && j < 8 {
                cells[j][i] = true;
            }
        }
    }
    cells.iter().flatten().filter(|&&c| c).count() as f64 / 80.0
}

/// Corner positions and their residuals, one pose.
type Series<'a> = (&'a [[f64; 2]], &'a [[f64; 2]]);

const NAMES: [&str; 9] = ["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"];

fn params(k: &fringe_recon::rig::Intrinsics, std: &[f64; 9]) -> Vec<(String, f64, f64)> {
    let v = [
        k.fx,
        k.fy,
        k.cx,
        k.cy,
        k.distortion[0],
        k.distortion[1],
        k.distortion[2],
        k.distortion[3],
        k.distortion[4],
    ];
    NAMES.iter().zip(v).zip(std).map(|((n, v), s)| ((*n).to_owned(), v, *s)).collect()
}

/// The text summary.
pub fn summary(cal: &Calibration) -> String {
    let mut s = String::new();
    let rig = &cal.rig.rig;
    let _ = writeln!(
        s,
        "fringe calibration: {} poses, board {}x{} @ {} mm",
        cal.poses.len(),
        cal.board.cols,
        cal.board.rows,
        cal.board.pitch()
    );
    let _ = writeln!(
        s,
        "reprojection RMS: camera {:.4} px, projector {:.4} px{}",
        total_rms(cal, true),
        total_rms(cal, false),
        if cal.converged { "" } else { " (not converged)" }
    );
    let _ = writeln!(s, "projector addressing: {}", cal.rig.addressing().name());
    for (name, k, std) in [
        ("camera", &rig.camera, &cal.camera_std),
        ("projector", &rig.projector, &cal.projector_std),
    ] {
        let _ = writeln!(s, "{name} {}x{}:", k.width, k.height);
        for (n, v, sd) in params(k, std) {
            let _ = writeln!(s, "  {n:>3} = {v:>12.5} ± {sd:.5}");
        }
    }
    let t = rig.pose.translation;
    let _ = writeln!(
        s,
        "projector pose: T = [{:.3}, {:.3}, {:.3}] mm ± [{:.3}, {:.3}, {:.3}], rotation σ = [{:.4}, {:.4}, {:.4}]°",
        t[0],
        t[1],
        t[2],
        cal.stereo_std[3],
        cal.stereo_std[4],
        cal.stereo_std[5],
        cal.stereo_std[0].to_degrees(),
        cal.stereo_std[1].to_degrees(),
        cal.stereo_std[2].to_degrees()
    );
    let _ = writeln!(
        s,
        "{:<12} {:>10} {:>10} {:>12} {:>10}",
        "pose", "camera px", "proj px", "flatness µm", "scale ppm"
    );
    for p in &cal.poses {
        let _ = writeln!(s, "{}", pose_line(p));
    }
    let _ = writeln!(s, "corner coverage of the camera image: {:.0}%", coverage(cal) * 100.0);
    for w in &cal.warnings {
        let _ = writeln!(s, "warning: {w}");
    }
    for a in advice(cal) {
        let _ = writeln!(s, "advice: {a}");
    }
    s
}

fn pose_line(p: &PoseResult) -> String {
    let opt = |v: Option<f64>, k: f64| v.map_or("-".to_owned(), |v| format!("{:.1}", v * k));
    format!(
        "{:<12} {:>10.4} {:>10} {:>12} {:>10}",
        p.name,
        rms(&p.camera_residuals),
        p.projector_residuals.as_deref().map_or("-".to_owned(), |r| format!("{:.4}", rms(r))),
        opt(p.flatness_rms_mm, 1000.0),
        opt(p.scale_error, 1e6)
    )
}

/// An SVG of the corners of all poses in a `w × h` image with their residual vectors scaled
/// by `gain`.
fn residual_svg(points: &[Series<'_>], w: f64, h: f64, gain: f64) -> String {
    let scale = 480.0 / w;
    let mut s = format!(
        "<svg xmlns='http://www.w3.org/2000/svg' width='{:.0}' height='{:.0}' style='background:#111'>",
        w * scale,
        h * scale
    );
    for (pts, res) in points {
        for (p, r) in pts.iter().zip(res.iter()) {
            if !(p[0].is_finite() && r[0].is_finite()) {
                continue;
            }
            let (x, y) = (p[0] * scale, p[1] * scale);
            let _ = write!(
                s,
                "<circle cx='{x:.1}' cy='{y:.1}' r='1.5' fill='#6cf'/><line x1='{x:.1}' y1='{y:.1}' x2='{:.1}' y2='{:.1}' stroke='#fc6' stroke-width='1'/>",
                x + r[0] * gain * scale,
                y + r[1] * gain * scale
            );
        }
    }
    s.push_str("</svg>");
    s
}

/// The HTML report.
pub fn html(cal: &Calibration) -> String {
    let rig = &cal.rig.rig;
    let cam: Vec<Series<'_>> =
        cal.poses.iter().map(|p| (p.camera.as_slice(), p.camera_residuals.as_slice())).collect();
    let proj: Vec<Series<'_>> = cal
        .poses
        .iter()
        .filter_map(|p| Some((p.projector.as_deref()?, p.projector_residuals.as_deref()?)))
        .collect();
    let gain_for =
        |rms: f64| if rms > 0.0 { 20.0 / (rms * 100.0).max(1e-3) * 100.0 / 100.0 } else { 1.0 };
    let (cg, pg) = (gain_for(total_rms(cal, true)), gain_for(total_rms(cal, false)));
    let mut s = String::from(
        "<!doctype html><html><head><meta charset='utf-8'><title>fringe calibration report</title><style>body{font-family:sans-serif;max-width:1100px;margin:auto;background:#fafafa}table{border-collapse:collapse}td,th{padding:2px 8px;border-bottom:1px solid #ddd;text-align:right}pre{background:#eee;padding:8px}</style></head><body><h1>Calibration report</h1>",
    );
    let _ = write!(s, "<h2>Summary</h2><pre>{}</pre>", escape(&summary(cal)));
    let _ = write!(
        s,
        "<h2>Residual vector maps</h2><p>Every detected corner of every pose (blue) with its reprojection residual (orange), magnified {cg:.0}× (camera) and {pg:.0}× (projector). Systematic patterns (swirls, growth to the edges) mean the model is wrong; random directions mean it is right.</p><div style='display:flex;gap:12px'><div><h3>Camera {}x{}</h3>{}</div><div><h3>Projector {}x{}</h3>{}</div></div>",
        rig.camera.width,
        rig.camera.height,
        residual_svg(&cam, f64::from(rig.camera.width), f64::from(rig.camera.height), cg),
        rig.projector.width,
        rig.projector.height,
        residual_svg(&proj, f64::from(rig.projector.width), f64::from(rig.projector.height), pg),
    );
    s.push_str("<h2>Per corner</h2><p>Residual of each corner (camera then projector, pixels).</p><table><tr><th>pose</th><th>corner</th><th>camera dx</th><th>camera dy</th><th>projector dx</th><th>projector dy</th></tr>");
    for p in &cal.poses {
        for (k, r) in p.camera_residuals.iter().enumerate() {
            let q = p.projector_residuals.as_ref().map_or([f64::NAN; 2], |v| v[k]);
            let _ = write!(
                s,
                "<tr><td>{}</td><td>{k}</td><td>{:.4}</td><td>{:.4}</td><td>{:.4}</td><td>{:.4}</td></tr>",
                escape(&p.name),
                r[0],
                r[1],
                q[0],
                q[1]
            );
        }
    }
    s.push_str("</table></body></html>\n");
    s
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

//! The virtual rig's geometry against the pinhole model, restated here independently:
//! camera pixel → projector coordinate, projector pixel → camera pixel (with distortion), and
//! projector shadows where the geometry says they are.

use fringe_recon::patterns::PatternSet;
use fringe_recon::rig::{Intrinsics, Rig};
use fringe_sim::render::PatternSource;
use fringe_sim::scene::{Scene, SceneKind};
use fringe_sim::setup::default_rig;
use fringe_sim::{SimOptions, Simulator};

const PLANE_Z: f64 = 555.0;

/// `R·p + T`, restated.
fn to_projector(rig: &Rig, p: [f64; 3]) -> [f64; 3] {
    let (r, t) = (&rig.pose.rotation, &rig.pose.translation);
    std::array::from_fn(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2] + t[i])
}

/// Pinhole projection with radial distortion (k1, k2, k3 only), restated.
fn project(k: &Intrinsics, p: [f64; 3]) -> (f64, f64) {
    let (x, y) = (p[0] / p[2], p[1] / p[2]);
    let r2 = x * x + y * y;
    let [k1, k2, _, _, k3] = k.distortion;
    let s = 1.0 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2;
    (k.fx * x * s + k.cx, k.fy * y * s + k.cy)
}

/// Camera ray through pixel (u, v) by Newton on the radial model (independent of the crate).
fn camera_ray(k: &Intrinsics, u: f64, v: f64) -> [f64; 3] {
    let (xd, yd) = ((u - k.cx) / k.fx, (v - k.cy) / k.fy);
    let rd = xd.hypot(yd);
    let [k1, k2, _, _, k3] = k.distortion;
    let mut r = rd;
    for _ in 0..50 {
        let f = r * (1.0 + k1 * r * r + k2 * r.powi(4) + k3 * r.powi(6)) - rd;
        let df = 1.0 + 3.0 * k1 * r * r + 5.0 * k2 * r.powi(4) + 7.0 * k3 * r.powi(6);
        r -= f / df;
    }
    let s = if rd > 0.0 { r / rd } else { 1.0 };
    [xd * s, yd * s, 1.0]
}

fn sim(kind: SceneKind, rig: Rig) -> Simulator {
    let opts = SimOptions { noise_sigma: 0.0, ambient: 0.0, ..SimOptions::default() };
    Simulator::new(Scene::builtin(kind, PLANE_Z), rig, PatternSet::default(), opts).unwrap()
}

fn strong_distortion_rig() -> Rig {
    let mut rig = default_rig(320, 256);
    rig.camera.distortion = [-0.25, 0.08, 0.0, 0.0, 0.0];
    rig
}

#[test]
fn camera_pixel_maps_to_the_projector_column_the_pinhole_model_gives() {
    let rig = strong_distortion_rig();
    let s = sim(SceneKind::Plane, rig.clone());
    let truth = s.truth();
    let w = truth.width;
    let mut checked = 0;
    for v in (0..truth.height).step_by(17) {
        for u in (0..w).step_by(13) {
            let d = camera_ray(&rig.camera, u as f64, v as f64);
            let p = [d[0] * PLANE_Z, d[1] * PLANE_Z, PLANE_Z];
            let (up, vp) = project(&rig.projector, to_projector(&rig, p));
            let i = v * w + u;
            assert!((f64::from(truth.depth[i]) - PLANE_Z).abs() < 1e-3);
            let inside = (-0.5..=911.5).contains(&up) && (-0.5..=1139.5).contains(&vp);
            assert_eq!(truth.projector_x[i].is_finite(), inside, "pixel ({u}, {v})");
            if inside {
                assert!((truth.projector_x[i] - up).abs() < 1e-6, "({u},{v}): {up}");
                checked += 1;
            }
        }
    }
    assert!(checked > 300, "{checked}");
}

/// A Gaussian spot of σ = 2.5 projector pixels at `(u0, v0)`.
struct Spot {
    u0: f64,
    v0: f64,
}

impl PatternSource for Spot {
    fn frames(&self) -> usize {
        1
    }
    fn drive(&self, _frame: usize, u: f64, v: f64) -> f64 {
        // The DLP4500's columns are twice as wide as its rows are tall: σ in rows is doubled.
        let (du, dv) = ((u - self.u0) / 2.5, (v - self.v0) / 5.0);
        (-0.5 * (du * du + dv * dv)).exp()
    }
}

#[test]
fn projector_pixel_lands_where_the_pinhole_model_says_with_distortion() {
    let rig = strong_distortion_rig();
    let s = sim(SceneKind::Plane, rig.clone());
    let (pc, pr) = (&rig.projector, &rig.pose);
    for &(u0, v0) in
        &[(455.5, 569.5), (300.0, 420.0), (620.0, 760.0), (330.0, 770.0), (600.0, 380.0)]
    {
        // Projector ray → plane z = 555 → camera pixel.
        let dir_p = [(u0 - pc.cx) / pc.fx, (v0 - pc.cy) / pc.fy, 1.0];
        let r = &pr.rotation;
        let dir: [f64; 3] = std::array::from_fn(|i| (0..3).map(|k| r[k][i] * dir_p[k]).sum());
        let c = pr.projector_centre();
        let t = (PLANE_Z - c[2]) / dir[2];
        let p = [c[0] + t * dir[0], c[1] + t * dir[1], PLANE_Z];
        let (want_u, want_v) = project(&rig.camera, p);
        let img = s.render_with(&Spot { u0, v0 }, 0);
        let (mut sw, mut su, mut sv) = (0.0, 0.0, 0.0);
        for (i, &g) in img.data.iter().enumerate() {
            let g = f64::from(g);
            sw += g;
            su += g * (i % img.width) as f64;
            sv += g * (i / img.width) as f64;
        }
        assert!(sw > 500.0, "spot ({u0}, {v0}) not seen");
        let (cu, cv) = (su / sw, sv / sw);
        assert!(
            (cu - want_u).abs() < 0.15 && (cv - want_v).abs() < 0.15,
            "spot ({u0}, {v0}): centroid ({cu:.3}, {cv:.3}), pinhole model ({want_u:.3}, {want_v:.3})"
        );
    }
}

#[test]
fn sphere_casts_a_shadow_where_the_geometry_says() {
    let rig = default_rig(320, 256);
    let s = sim(SceneKind::Sphere, rig.clone());
    let truth = s.truth();
    let (centre, radius) = ([0.0, 0.0, PLANE_Z - 20.0], 50.0);
    let c = rig.pose.projector_centre();
    let (mut mismatches, mut shadowed, mut shadow_x) = (0, 0, 0.0);
    for v in 0..truth.height {
        for u in 0..truth.width {
            let i = v * truth.width + u;
            let z = f64::from(truth.depth[i]);
            let d = camera_ray(&rig.camera, u as f64, v as f64);
            let p = [d[0] * z, d[1] * z, z];
            let q = [c[0] - p[0], c[1] - p[1], c[2] - p[2]];
            let on_sphere = ((p[0] - centre[0]).powi(2)
                + (p[1] - centre[1]).powi(2)
                + (p[2] - centre[2]).powi(2))
            .sqrt()
                < radius + 1e-3;
            let facing = if on_sphere {
                let n = [p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]];
                n[0] * q[0] + n[1] * q[1] + n[2] * q[2] > 0.0
            } else {
                q[2] < 0.0 // the plane's normal faces the camera (−z)
            };
            // Does the segment p + s·q, s ∈ (ε, 1), meet the sphere?
            let oc = [p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]];
            let a = q.iter().map(|x| x * x).sum::<f64>();
            let b = oc.iter().zip(&q).map(|(x, y)| x * y).sum::<f64>();
            let cc = oc.iter().map(|x| x * x).sum::<f64>() - radius * radius;
            let disc = b * b - a * cc;
            let blocked = disc > 0.0 && {
                let s1 = (-b - disc.sqrt()) / a;
                let s2 = (-b + disc.sqrt()) / a;
                (s1 > 1e-6 && s1 < 1.0) || (s2 > 1e-6 && s2 < 1.0 && s1 > 1e-6)
            };
            let (up, vp) = project(&rig.projector, to_projector(&rig, p));
            let inside = (-0.5..=911.5).contains(&up) && (-0.5..=1139.5).contains(&vp);
            let lit = facing && !blocked && inside;
            if lit != truth.projector_x[i].is_finite() {
                mismatches += 1;
            }
            if !on_sphere && blocked {
                shadowed += 1;
                shadow_x += p[0];
            }
        }
    }
    let n = truth.width * truth.height;
    assert!(shadowed > n / 100, "cast shadow has only {shadowed} pixels");
    // The projector is at +x, so the cast shadow falls on the −x side.
    assert!(shadow_x / (shadowed as f64) < -30.0);
    // Only pixels on the shadow boundary may differ (f32 depth rounding).
    assert!(mismatches < n / 500, "{mismatches} pixels disagree on being lit");
}

#[test]
fn steps_shadow_the_foot_of_each_riser() {
    let rig = default_rig(320, 256);
    let s = sim(SceneKind::Steps, rig.clone());
    let truth = s.truth();
    // The risers at x = −50, −25, 0 face −x, away from the projector at +x, which cannot light
    // a strip of the lower tread (12 mm rise / slope of the light ≈ 4–5 mm) at their foot.
    for riser_x in [-50.0f64, -25.0, 0.0] {
        let tread_z = PLANE_Z - 12.0 * ((riser_x + 75.0) / 25.0);
        // 2.5 mm before the riser: inside the shadow strip and still seen by the camera (which
        // looks over the higher step and loses ~1 mm at the foot).
        let p = [riser_x - 2.5, 0.0, tread_z];
        let (u, v) = project(&rig.camera, p);
        let i = v.round() as usize * truth.width + u.round() as usize;
        assert!(truth.depth[i].is_finite());
        assert!(truth.projector_x[i].is_nan(), "foot of riser at x = {riser_x} is lit");
        let p = [riser_x - 9.0, 0.0, tread_z];
        let (u, v) = project(&rig.camera, p);
        let i = v.round() as usize * truth.width + u.round() as usize;
        assert!(truth.projector_x[i].is_finite(), "tread 9 mm before x = {riser_x} is dark");
    }
}

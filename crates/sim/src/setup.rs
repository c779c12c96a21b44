//! The default virtual rig: a DLP4500 beside an industrial camera.
//!
//! * Projector: the DLP4500's 912 × 1140 native pattern pixels, `fx ≈ fy/2` (a diamond column is
//!   twice as wide as a row is tall), principal point near the bottom edge (`cy = 1109`) so the
//!   picture is thrown upwards; values from a real calibration re-expressed on 912 columns
//!   (`../shared/reference/dlp4500-optics.md`). No projector distortion by default (a real unit
//!   has `k1 ≈ −0.03`; load a custom `rig.toml` to simulate it).
//! * Camera: 1280 × 1024 reference size with a 2700 px focal length (≈ 12 mm lens on 4.5 µm
//!   pixels), mild barrel distortion and a principal point off the image centre. Other sizes keep
//!   the horizontal field of view (the focal length scales with the width).
//! * Pose: projector 175 mm to the camera's right (+x), toed in so that the centre of its picture
//!   meets the camera axis on the reference plane at 555 mm (≈ 17.5° + the picture's own offset).

use fringe_recon::rig::{Intrinsics, Pose, ReferencePlane, Rig};

use crate::scene::Vec3;

/// Depth of the reference plane in the built-in scenes, mm.
pub const REFERENCE_DISTANCE_MM: f64 = 555.0;
/// Camera–projector baseline of the default rig, mm.
pub const BASELINE_MM: f64 = 175.0;

/// The DLP4500 projector as an inverse pinhole camera in native pattern pixels.
pub fn dlp4500_projector() -> Intrinsics {
    Intrinsics {
        width: 912,
        height: 1140,
        fx: 1300.8,
        fy: 2601.5,
        cx: 433.0,
        cy: 1109.0,
        distortion: [0.0; 5],
    }
}

/// The default camera at `width × height` pixels.
pub fn default_camera(width: u32, height: u32) -> Intrinsics {
    let s = f64::from(width) / 1280.0;
    Intrinsics {
        width,
        height,
        fx: 2700.0 * s,
        fy: 2700.0 * s,
        cx: (f64::from(width) - 1.0) / 2.0 + 3.7 * s,
        cy: (f64::from(height) - 1.0) / 2.0 - 2.1 * s,
        distortion: [-0.06, 0.03, 0.0, 0.0, 0.0],
    }
}

/// A projector pose with the optical centre at `centre` (camera frame) whose picture centre
/// points at `target`, the projector's rows kept level (no roll).
pub fn aim_projector(projector: &Intrinsics, centre: [f64; 3], target: [f64; 3]) -> Pose {
    // Direction of the picture centre in the projector frame.
    let u0 = (f64::from(projector.width) - 1.0) / 2.0;
    let v0 = (f64::from(projector.height) - 1.0) / 2.0;
    let r = projector.ray(u0, v0);
    // Pitch about the projector x axis to bring that direction to y = 0, then yaw about y.
    // y' = cos(α)·y − sin(α)·z = 0 for tan α = y/z.
    let alpha = r[1].atan2(r[2]);
    let (sa, ca) = alpha.sin_cos();
    let pitched = [r[0], ca * r[1] - sa * r[2], sa * r[1] + ca * r[2]];
    let w = Vec3::from(target) - Vec3::from(centre);
    let theta = w.x.atan2(w.z) - pitched[0].atan2(pitched[2]);
    let rx = [[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]];
    let ry = Pose::rotation_y(theta);
    // Rᵀ = Ry · Rx maps projector axes to camera axes; R is its transpose.
    let mut rt = [[0.0; 3]; 3];
    for (i, row) in rt.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|k| ry[i][k] * rx[k][j]).sum();
        }
    }
    let rotation = [
        [rt[0][0], rt[1][0], rt[2][0]],
        [rt[0][1], rt[1][1], rt[2][1]],
        [rt[0][2], rt[1][2], rt[2][2]],
    ];
    let c = centre;
    let translation = [
        -(rotation[0][0] * c[0] + rotation[0][1] * c[1] + rotation[0][2] * c[2]),
        -(rotation[1][0] * c[0] + rotation[1][1] * c[1] + rotation[1][2] * c[2]),
        -(rotation[2][0] * c[0] + rotation[2][1] * c[1] + rotation[2][2] * c[2]),
    ];
    Pose { rotation, translation }
}

/// The default rig for a `width × height` camera.
pub fn default_rig(width: u32, height: u32) -> Rig {
    let projector = dlp4500_projector();
    let pose =
        aim_projector(&projector, [BASELINE_MM, 0.0, 0.0], [0.0, 0.0, REFERENCE_DISTANCE_MM]);
    // Fringe pitch of the highest paper frequency (73) on the plane, at the camera axis.
    let pitch = reference_pitch(&projector, &pose, REFERENCE_DISTANCE_MM, 73);
    // The baseline is signed (`fringe_recon::refplane`): positive when the camera sits from the
    // projector towards increasing phase. The camera is at x = 0, the projector at
    // x = BASELINE_MM, and the phase grows with x when the projector's columns do.
    let du_dx = column_slope(&projector, &pose, REFERENCE_DISTANCE_MM);
    let baseline_mm = -BASELINE_MM * du_dx.signum();
    Rig {
        camera: default_camera(width, height),
        projector,
        pose,
        reference_plane: Some(ReferencePlane {
            distance_mm: REFERENCE_DISTANCE_MM,
            baseline_mm,
            pitch_mm: pitch,
        }),
    }
}

/// Millimetres along x on the plane `z = distance` per fringe period of frequency `f`
/// (vertical fringes), measured at the camera axis.
fn reference_pitch(projector: &Intrinsics, pose: &Pose, distance: f64, f: u32) -> f64 {
    let period_px = f64::from(projector.width) / f64::from(f);
    period_px / column_slope(projector, pose, distance).abs()
}

/// Projector columns per millimetre along x on the plane `z = distance`, at the camera axis.
fn column_slope(projector: &Intrinsics, pose: &Pose, distance: f64) -> f64 {
    let col = |x: f64| projector.project(pose.apply([x, 0.0, distance])).map_or(f64::NAN, |p| p.0);
    (col(1.0) - col(-1.0)) / 2.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_rig_is_valid_and_aimed() {
        let rig = default_rig(1280, 1024);
        rig.pose.check().unwrap();
        let c = rig.pose.projector_centre();
        assert!((c[0] - 175.0).abs() < 1e-9 && c[1].abs() < 1e-9 && c[2].abs() < 1e-9);
        // The camera axis meets the plane at the projector's picture centre.
        let (u, v) = rig.projector.project(rig.pose.apply([0.0, 0.0, 555.0])).unwrap();
        assert!((u - 455.5).abs() < 1e-6 && (v - 569.5).abs() < 1e-6, "({u}, {v})");
        // Toe-in: optical axis ≈ 17.5° + the picture's horizontal offset from the axis.
        let axis = rig.pose.rotation[2];
        let yaw = axis[0].atan2(axis[2]).to_degrees();
        assert!((-19.0..-17.0).contains(&yaw), "yaw {yaw}");
        let plane = rig.reference_plane.unwrap();
        assert!((4.0..7.0).contains(&plane.pitch_mm), "pitch {}", plane.pitch_mm);
    }
}

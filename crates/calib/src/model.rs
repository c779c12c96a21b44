//! The pinhole model with OpenCV distortion as a flat parameter vector, and rigid poses as
//! rotation vectors (for the optimiser).
//!
//! Intrinsics vector: `[fx, fy, cx, cy, k1, k2, p1, p2, k3]`. Pose vector: `[rx, ry, rz, tx,
//! ty, tz]`, the rotation vector (axis · angle, radians) and the translation (mm) of
//! `X' = R · X + t`.

use fringe_recon::rig::{Intrinsics, Pose};
use nalgebra::{Matrix3, Rotation3, Vector3};

/// Intrinsics parameters per device.
pub const INTRINSICS: usize = 9;
/// Pose parameters.
pub const POSE: usize = 6;

/// Which distortion coefficients are estimated (the others stay 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DistortionModel {
    /// None: a pure pinhole.
    None,
    /// Radial `k1, k2`.
    Radial2,
    /// Radial `k1, k2` and tangential `p1, p2` (the default).
    RadialTangential,
    /// All five, `k1, k2, p1, p2, k3`.
    Full,
}

impl DistortionModel {
    /// Which of `[k1, k2, p1, p2, k3]` are free.
    pub fn free(self) -> [bool; 5] {
        match self {
            DistortionModel::None => [false; 5],
            DistortionModel::Radial2 => [true, true, false, false, false],
            DistortionModel::RadialTangential => [true, true, true, true, false],
            DistortionModel::Full => [true; 5],
        }
    }

    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            DistortionModel::None => "none",
            DistortionModel::Radial2 => "k1k2",
            DistortionModel::RadialTangential => "k1k2p1p2",
            DistortionModel::Full => "k1k2p1p2k3",
        }
    }
}

impl std::str::FromStr for DistortionModel {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        [
            DistortionModel::None,
            DistortionModel::Radial2,
            DistortionModel::RadialTangential,
            DistortionModel::Full,
        ]
        .into_iter()
        .find(|m| m.name() == s)
        .ok_or_else(|| {
            format!("distortion model must be none, k1k2, k1k2p1p2 or k1k2p1p2k3, not '{s}'")
        })
    }
}

/// Projects the point `x` (device frame, mm) with intrinsics vector `k`; `None` behind.
pub fn project(k: &[f64], x: &Vector3<f64>) -> Option<[f64; 2]> {
    if x.z <= 1e-9 {
        return None;
    }
    let (a, b) = (x.x / x.z, x.y / x.z);
    let (k1, k2, p1, p2, k3) = (k[4], k[5], k[6], k[7], k[8]);
    let r2 = a * a + b * b;
    let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    let xd = a * radial + 2.0 * p1 * a * b + p2 * (r2 + 2.0 * a * a);
    let yd = b * radial + p1 * (r2 + 2.0 * b * b) + 2.0 * p2 * a * b;
    Some([k[0] * xd + k[2], k[1] * yd + k[3]])
}

/// `R · x + t` for pose vector `p`.
pub fn transform(p: &[f64], x: &Vector3<f64>) -> Vector3<f64> {
    rotation(p) * x + Vector3::new(p[3], p[4], p[5])
}

/// The rotation of pose vector `p`.
pub fn rotation(p: &[f64]) -> Rotation3<f64> {
    Rotation3::from_scaled_axis(Vector3::new(p[0], p[1], p[2]))
}

/// The pose vector of rotation `r` and translation `t`.
pub fn pose_vector(r: &Rotation3<f64>, t: &Vector3<f64>) -> [f64; POSE] {
    let a = r.scaled_axis();
    [a.x, a.y, a.z, t.x, t.y, t.z]
}

/// The intrinsics vector of `k`.
pub fn intrinsics_vector(k: &Intrinsics) -> [f64; INTRINSICS] {
    let d = k.distortion;
    [k.fx, k.fy, k.cx, k.cy, d[0], d[1], d[2], d[3], d[4]]
}

/// The [`Intrinsics`] of vector `k` for a `width × height` image.
pub fn intrinsics(k: &[f64], width: u32, height: u32) -> Intrinsics {
    Intrinsics {
        width,
        height,
        fx: k[0],
        fy: k[1],
        cx: k[2],
        cy: k[3],
        distortion: [k[4], k[5], k[6], k[7], k[8]],
    }
}

/// The rig pose of pose vector `p`.
pub fn rig_pose(p: &[f64]) -> Pose {
    let m: Matrix3<f64> = rotation(p).into_inner();
    Pose {
        rotation: std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)])),
        translation: [p[3], p[4], p[5]],
    }
}

/// The pose vector of a rig pose (its rotation re-orthonormalised).
pub fn from_rig_pose(p: &Pose) -> [f64; POSE] {
    let m = Matrix3::from_fn(|i, j| p.rotation[i][j]);
    let r = Rotation3::from_matrix(&m);
    pose_vector(&r, &Vector3::from(p.translation))
}

/// The pixel an ideal pinhole with the same `fx, fy, cx, cy` as intrinsics vector `k` would
/// see for the distorted pixel `p` (the distortion inverted by fixed-point iteration).
pub fn undistort_pixel(k: &[f64], p: [f64; 2]) -> [f64; 2] {
    let (xd, yd) = ((p[0] - k[2]) / k[0], (p[1] - k[3]) / k[1]);
    let (k1, k2, p1, p2, k3) = (k[4], k[5], k[6], k[7], k[8]);
    let (mut a, mut b) = (xd, yd);
    for _ in 0..30 {
        let r2 = a * a + b * b;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let dx = 2.0 * p1 * a * b + p2 * (r2 + 2.0 * a * a);
        let dy = p1 * (r2 + 2.0 * b * b) + 2.0 * p2 * a * b;
        let (na, nb) = ((xd - dx) / radial, (yd - dy) / radial);
        let done = (na - a).abs() + (nb - b).abs() < 1e-14;
        (a, b) = (na, nb);
        if done {
            break;
        }
    }
    [k[0] * a + k[2], k[1] * b + k[3]]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Undistorting a projected pixel gives the pinhole projection of the same point.
    #[test]
    fn undistort_inverts_the_distortion() {
        let k = [2700.0, 2690.0, 643.0, 509.0, -0.2, 0.1, 0.001, -0.002, 0.05];
        let mut pinhole = k;
        pinhole[4..].fill(0.0);
        for x in [Vector3::new(-120.0, 90.0, 500.0), Vector3::new(30.0, -140.0, 450.0)] {
            let d = project(&k, &x).unwrap();
            let u = undistort_pixel(&k, d);
            let want = project(&pinhole, &x).unwrap();
            assert!((u[0] - want[0]).hypot(u[1] - want[1]) < 1e-8, "{u:?} {want:?}");
        }
    }
}

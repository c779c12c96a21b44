//! Calibration of a projector–camera rig: `rig.toml`.
//!
//! Conventions (stated here and in every `rig.toml` written):
//! * Integer pixel coordinates are pixel **centres**; pixel `(u, v)` is column `u`, row `v`.
//! * Pinhole model with OpenCV distortion `(k1, k2, p1, p2, k3)` on normalised coordinates.
//! * The camera frame is the world frame, in millimetres. The projector pose is
//!   `X_proj = R · X_cam + T` (mm).
//! * The projector is modelled as an inverse camera whose image is the pattern, in the pattern's
//!   native pixel units (`columns` × `rows`, 912 × 1140 for the DLP4500, where one diamond column
//!   is twice as wide as a row is tall, so `fx ≈ fy / 2`).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// Pinhole intrinsics with OpenCV distortion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Intrinsics {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels (pixel centres are integers).
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// Distortion `[k1, k2, p1, p2, k3]` (OpenCV order).
    #[serde(default)]
    pub distortion: [f64; 5],
}

/// The camera of a rig.
pub type CameraModel = Intrinsics;
/// The projector of a rig (an inverse camera in pattern pixels).
pub type ProjectorModel = Intrinsics;

/// A rigid transform `X_proj = R · X_cam + T`, millimetres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pose {
    /// Rotation, row-major 3×3.
    pub rotation: [[f64; 3]; 3],
    /// Translation, mm.
    pub translation: [f64; 3],
}

/// Parameters of the reference-plane phase-to-height model (paper Fig. 4 geometry).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferencePlane {
    /// Distance `L` from the camera–projector baseline to the reference plane, mm.
    pub distance_mm: f64,
    /// Baseline `d` between camera and projector pupils, mm.
    pub baseline_mm: f64,
    /// Fringe pitch on the reference plane, mm per period (of the highest frequency).
    pub pitch_mm: f64,
}

/// A whole `rig.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rig {
    /// The camera; its frame is the world frame.
    pub camera: CameraModel,
    /// The projector, in pattern pixel units.
    pub projector: ProjectorModel,
    /// Projector pose relative to the camera.
    pub pose: Pose,
    /// Optional reference-plane model for phase-to-height without full calibration.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference_plane: Option<ReferencePlane>,
}

/// What can be wrong with a `rig.toml`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RigError {
    /// The file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is not a regular file, too large, or not UTF-8 (the message names the limit).
    #[error(transparent)]
    Input(#[from] crate::io::safe_read::InputError),
    /// A model or the pose is invalid.
    #[error("{}: malformed rig description: {source}", path.display())]
    Model {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        source: ModelError,
    },
    /// The TOML is malformed or a value is invalid.
    #[error("{path}: malformed rig description: {message}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// A camera or projector model, or a pose, that no real rig has.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// A zero width or height.
    #[error("{model}.width/height must be positive (got {width}x{height})")]
    Size {
        /// `camera` or `projector`.
        model: &'static str,
        /// The width given.
        width: u32,
        /// The height given.
        height: u32,
    },
    /// A focal length that is not a positive number.
    #[error("{model}.{field} must be a positive number of pixels (got {value})")]
    FocalLength {
        /// `camera` or `projector`.
        model: &'static str,
        /// `fx` or `fy`.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// A principal point or distortion coefficient that is not finite.
    #[error("{model}: principal point and distortion must be finite")]
    NotFinite {
        /// `camera` or `projector`.
        model: &'static str,
    },
    /// Rows of the rotation that are not orthonormal.
    #[error(
        "pose.rotation is not orthonormal: rows {} and {} have dot product {dot} (R·Rᵀ must be I to 1e-6)",
        rows[0], rows[1]
    )]
    NotOrthonormal {
        /// The two rows.
        rows: [usize; 2],
        /// Their dot product.
        dot: f64,
    },
    /// A rotation with determinant other than +1 (a reflection).
    #[error("pose.rotation has determinant {det}, not +1")]
    Determinant {
        /// The determinant.
        det: f64,
    },
    /// A translation that is not finite.
    #[error("pose.translation must be finite (got {translation:?})")]
    Translation {
        /// The translation given.
        translation: [f64; 3],
    },
}

impl Intrinsics {
    /// Checks positivity and finiteness; `model` (`camera`, `projector`) names it in errors.
    pub fn check(&self, model: &'static str) -> Result<(), ModelError> {
        if self.width == 0 || self.height == 0 {
            return Err(ModelError::Size { model, width: self.width, height: self.height });
        }
        for (field, value) in [("fx", self.fx), ("fy", self.fy)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(ModelError::FocalLength { model, field, value });
            }
        }
        if !(self.cx.is_finite() && self.cy.is_finite())
            || self.distortion.iter().any(|d| !d.is_finite())
        {
            return Err(ModelError::NotFinite { model });
        }
        Ok(())
    }

    /// Applies distortion to normalised coordinates `(x, y)`.
    #[inline(always)]
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let [k1, k2, p1, p2, k3] = self.distortion;
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        (xd, yd)
    }

    /// Inverts [`Self::distort`] by fixed-point iteration (converges for the mild distortion of
    /// real lenses; 20 iterations reach well below 1e-9 for |k1| < 0.5 inside the image).
    pub fn undistort(&self, xd: f64, yd: f64) -> (f64, f64) {
        if self.distortion.iter().all(|&d| d == 0.0) {
            return (xd, yd);
        }
        let (mut x, mut y) = (xd, yd);
        for _ in 0..20 {
            let (dx, dy) = self.distort(x, y);
            x -= dx - xd;
            y -= dy - yd;
        }
        (x, y)
    }

    /// Projects a point in this device's frame (mm, z > 0) to pixel coordinates.
    pub fn project(&self, p: [f64; 3]) -> Option<(f64, f64)> {
        if p[2] <= 0.0 {
            return None;
        }
        let (xd, yd) = self.distort(p[0] / p[2], p[1] / p[2]);
        Some((self.fx * xd + self.cx, self.fy * yd + self.cy))
    }

    /// Direction (z = 1) of the ray through pixel `(u, v)`, distortion removed.
    pub fn ray(&self, u: f64, v: f64) -> [f64; 3] {
        let (x, y) = self.undistort((u - self.cx) / self.fx, (v - self.cy) / self.fy);
        [x, y, 1.0]
    }

    /// [`Self::ray`] of every pixel `(u, v)`, `u = 0..xs.len()`, of row `v`: `xs[u]`, `ys[u]`
    /// are the ray's `x` and `y` (z = 1).
    ///
    /// The same arithmetic in the same order as [`Self::ray`], so the same bits, but a block of
    /// pixels at a time: the 20 fixed-point steps of [`Self::undistort`] are a long chain of
    /// dependent operations for one pixel, and run side by side (vectorised) for a block.
    pub fn rays_row(&self, v: f64, xs: &mut [f64], ys: &mut [f64]) {
        let path = crate::simd::SimdPath::detect();
        crate::simd::run(path, crate::simd::Plain(|| self.rays_row_generic(v, xs, ys)));
    }

    #[inline(always)]
    fn rays_row_generic(&self, v: f64, xs: &mut [f64], ys: &mut [f64]) {
        const BLOCK: usize = 64;
        let yd = (v - self.cy) / self.fy;
        for (u, x) in xs.iter_mut().enumerate() {
            *x = (u as f64 - self.cx) / self.fx;
        }
        ys.fill(yd);
        if self.distortion.iter().all(|&d| d == 0.0) {
            return;
        }
        for (xs, ys) in xs.chunks_mut(BLOCK).zip(ys.chunks_mut(BLOCK)) {
            let mut xd = [0f64; BLOCK];
            xd[..xs.len()].copy_from_slice(xs);
            for _ in 0..20 {
                for ((x, y), &xd) in xs.iter_mut().zip(ys.iter_mut()).zip(&xd) {
                    let (dx, dy) = self.distort(*x, *y);
                    *x -= dx - xd;
                    *y -= dy - yd;
                }
            }
        }
    }
}

impl Pose {
    /// The identity pose.
    pub fn identity() -> Self {
        Self {
            rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            translation: [0.0; 3],
        }
    }

    /// `R · p + T`: a camera-frame point in the projector frame.
    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        let t = &self.translation;
        [
            r[0][0] * p[0] + r[0][1] * p[1] + r[0][2] * p[2] + t[0],
            r[1][0] * p[0] + r[1][1] * p[1] + r[1][2] * p[2] + t[1],
            r[2][0] * p[0] + r[2][1] * p[1] + r[2][2] * p[2] + t[2],
        ]
    }

    /// `Rᵀ · (q − T)`: a projector-frame point in the camera frame.
    pub fn apply_inverse(&self, q: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        let d =
            [q[0] - self.translation[0], q[1] - self.translation[1], q[2] - self.translation[2]];
        [
            r[0][0] * d[0] + r[1][0] * d[1] + r[2][0] * d[2],
            r[0][1] * d[0] + r[1][1] * d[1] + r[2][1] * d[2],
            r[0][2] * d[0] + r[1][2] * d[1] + r[2][2] * d[2],
        ]
    }

    /// The projector's optical centre in camera coordinates (`−Rᵀ T`).
    pub fn projector_centre(&self) -> [f64; 3] {
        self.apply_inverse([0.0; 3])
    }

    /// Checks that the rotation is orthonormal with determinant +1 (to 1e-6).
    pub fn check(&self) -> Result<(), ModelError> {
        let r = &self.rotation;
        for i in 0..3 {
            for j in 0..3 {
                let dot: f64 = (0..3).map(|k| r[i][k] * r[j][k]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                if (dot - want).abs() > 1e-6 {
                    return Err(ModelError::NotOrthonormal { rows: [i, j], dot });
                }
            }
        }
        let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
            - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
            + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
        if (det - 1.0).abs() > 1e-6 {
            return Err(ModelError::Determinant { det });
        }
        if self.translation.iter().any(|t| !t.is_finite()) {
            return Err(ModelError::Translation { translation: self.translation });
        }
        Ok(())
    }

    /// Rotation about the y axis by `angle` radians (a helper for building rigs).
    pub fn rotation_y(angle: f64) -> [[f64; 3]; 3] {
        let (s, c) = angle.sin_cos();
        [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
    }
}

impl Rig {
    /// Parses and checks a `rig.toml` text; `path` only names the file in errors. The
    /// optional `projector.addressing` and `[response]` entries are read and checked by
    /// [`RigFile::parse`] and dropped here.
    pub fn parse(text: &str, path: &Path) -> Result<Self, RigError> {
        RigFile::parse(text, path).map(|f| f.rig)
    }

    /// Checks the models and the pose on their own (no plausibility checks across them).
    pub fn check(&self) -> Result<(), ModelError> {
        self.camera.check("camera")?;
        self.projector.check("projector")?;
        self.pose.check()
    }

    /// Reads a `rig.toml`.
    pub fn load(path: &Path) -> Result<Self, RigError> {
        RigFile::load(path).map(|f| f.rig)
    }

    /// The TOML text, with a header comment stating the conventions.
    pub fn to_toml(&self) -> String {
        let body = toml::to_string(self).expect("rig always serialises");
        format!(
            "# fringe rig calibration.\n# Pixel centres are integer coordinates; distortion = [k1, k2, p1, p2, k3] (OpenCV).\n# Camera frame = world frame, mm. Projector pose: X_proj = R * X_cam + T (mm).\n# Projector intrinsics are in native pattern pixels (DLP4500: 912 columns x 1140 rows).\n{body}"
        )
    }
}

mod file;
pub use file::{Addressing, ProjectorSizeError, Response, RigFile};

#[cfg(test)]
mod tests {
    use super::*;

    fn intr() -> Intrinsics {
        Intrinsics {
            width: 100,
            height: 80,
            fx: 120.0,
            fy: 110.0,
            cx: 49.5,
            cy: 39.5,
            distortion: [-0.1, 0.02, 0.001, -0.002, 0.0],
        }
    }

    #[test]
    fn rays_of_a_row_are_the_rays_of_its_pixels_bit_for_bit() {
        for c in [intr(), Intrinsics { distortion: [0.0; 5], ..intr() }] {
            let (mut xs, mut ys) = (vec![0f64; 100], vec![0f64; 100]);
            for v in [0usize, 17, 79] {
                c.rays_row(v as f64, &mut xs, &mut ys);
                for u in 0..100 {
                    let r = c.ray(u as f64, v as f64);
                    assert_eq!(
                        (xs[u].to_bits(), ys[u].to_bits()),
                        (r[0].to_bits(), r[1].to_bits())
                    );
                }
            }
        }
    }

    #[test]
    fn undistort_inverts_distort() {
        let k = intr();
        for &(x, y) in &[(0.0, 0.0), (0.3, -0.2), (-0.4, 0.35)] {
            let (xd, yd) = k.distort(x, y);
            let (xu, yu) = k.undistort(xd, yd);
            assert!((xu - x).abs() < 1e-9 && (yu - y).abs() < 1e-9);
        }
    }

    #[test]
    fn ray_and_project_agree() {
        let k = intr();
        let r = k.ray(10.0, 70.0);
        let (u, v) = k.project([r[0] * 500.0, r[1] * 500.0, 500.0]).unwrap();
        assert!((u - 10.0).abs() < 1e-6 && (v - 70.0).abs() < 1e-6);
    }

    #[test]
    fn pose_inverse_round_trip_and_toml() {
        let pose = Pose { rotation: Pose::rotation_y(0.3), translation: [-170.0, 5.0, 20.0] };
        let p = [12.0, -40.0, 600.0];
        let back = pose.apply_inverse(pose.apply(p));
        assert!((0..3).all(|i| (back[i] - p[i]).abs() < 1e-9));
        let rig = Rig { camera: intr(), projector: intr(), pose, reference_plane: None };
        let again = Rig::parse(&rig.to_toml(), Path::new("rig.toml")).unwrap();
        assert_eq!(rig, again);
    }
}

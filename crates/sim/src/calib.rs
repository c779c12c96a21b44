//! Simulated calibration folders: a checkerboard in `N` poses in front of the rig.
//!
//! For every pose the folder holds `board.png` (the board under flat white light, each camera
//! pixel the mean of the board's reflectance over its footprint, with lens vignetting and
//! Gaussian read noise), and unless disabled `vertical/` and `horizontal/` capture folders of
//! phase-shifted fringes on the board, rendered by the [`Simulator`] on a scene made of the board
//! plane. The truth (the rig and every board pose) goes to `truth/truth.toml`, which a
//! calibration never reads.
//!
//! ```text
//! CALIB/calib.toml                 [board] kind, cols, rows, square_mm
//! CALIB/pose_00/board.png          flat light
//! CALIB/pose_00/vertical/          capture.toml + frames (73/64/56 across the width)
//! CALIB/pose_00/horizontal/        capture.toml + frames (80/70/61 across the height)
//! CALIB/truth/truth.toml           the rig and the board poses
//! ```

use std::path::Path;

use fringe_recon::Orientation;
use fringe_recon::capture::CAPTURE_FILE as CAPTURE_FILE_NAME;
use fringe_recon::grid::Grid;
use fringe_recon::io::atomic_write;
use fringe_recon::patterns::{PatternSet, encode_png};
use fringe_recon::rig::{Pose, Rig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;
use serde::Serialize;

use crate::render::{SimOptions, Simulator, gaussian_blur};
use crate::scene::{Albedo, BoardAlbedo, Scene, Shape, Vec3};
use crate::{SimError, capture::write_folder};

/// What to simulate.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibSim {
    /// Number of board poses.
    pub poses: usize,
    /// Gaussian read noise, grey levels.
    pub noise_sigma: f64,
    /// Defocus blur, camera pixels (0 = none).
    pub blur_sigma: f64,
    /// Inner corners along the board's x axis.
    pub cols: u32,
    /// Inner corners along its y axis.
    pub rows: u32,
    /// Square side, mm.
    pub square_mm: f64,
    /// Phase steps of the fringe folders; 0 writes no fringe folders (camera-only poses).
    pub steps: u32,
    /// Frequencies of the vertical fringes (periods across the width).
    pub vertical: Vec<u32>,
    /// Frequencies of the horizontal fringes (periods across the height).
    pub horizontal: Vec<u32>,
    /// Depth of the board centre, mm (the poses spread ±15% around it).
    pub distance_mm: f64,
    /// Noise seed.
    pub seed: u64,
}

impl Default for CalibSim {
    fn default() -> Self {
        Self {
            poses: 15,
            noise_sigma: 1.0,
            blur_sigma: 0.0,
            cols: 9,
            rows: 7,
            square_mm: 20.0,
            steps: 4,
            vertical: vec![73, 64, 56],
            horizontal: vec![80, 70, 61],
            distance_mm: 500.0,
            seed: 1,
        }
    }
}

/// Ground truth of a simulated calibration folder.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibTruth {
    /// The rig the folder was rendered with.
    pub rig: Rig,
    /// Board-to-camera pose of every board pose (`X_cam = R · X_board + T`), in folder order.
    pub boards: Vec<Pose>,
}

/// A calibration compared with the truth of its simulated folder.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibErrors {
    /// Median distance of the detected camera corners from their true projections, px.
    pub corner_median_px: f64,
    /// |fx − true fx| of the camera, px.
    pub camera_fx_px: f64,
    /// |fy − true fy| of the camera, px.
    pub camera_fy_px: f64,
    /// |fx − true fx| of the projector, px (in the truth's native columns).
    pub projector_fx_px: f64,
    /// |fy − true fy| of the projector, px.
    pub projector_fy_px: f64,
    /// Rotation angle between the estimated and true camera→projector rotations, degrees.
    pub pose_rotation_deg: f64,
    /// Distance between the estimated and true projector centres, mm.
    pub pose_translation_mm: f64,
}

impl std::fmt::Display for CalibErrors {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "against the simulator's truth: corner error median {:.4} px, camera |fx| {:.4} px |fy| {:.4} px, projector |fx| {:.4} px |fy| {:.4} px, pose {:.5}° / {:.4} mm",
            self.corner_median_px,
            self.camera_fx_px,
            self.camera_fy_px,
            self.projector_fx_px,
            self.projector_fy_px,
            self.pose_rotation_deg,
            self.pose_translation_mm
        )
    }
}

impl CalibTruth {
    /// Compares an estimated `rig` (projector columns scaled by `column_scale` relative to the
    /// truth's) and the detected camera corners of every pose (`corners[pose][j·cols + i]`,
    /// board points `board` in mm) with the truth.
    pub fn compare(
        &self,
        rig: &Rig,
        column_scale: f64,
        corners: &[Vec<[f64; 2]>],
        board: &[[f64; 2]],
    ) -> CalibErrors {
        let t = &self.rig;
        let mut err: Vec<f64> = self
            .boards
            .iter()
            .zip(corners)
            .flat_map(|(pose, cs)| {
                board.iter().zip(cs).filter_map(|(b, c)| {
                    let (u, v) = t.camera.project(pose.apply([b[0], b[1], 0.0]))?;
                    Some((c[0] - u).hypot(c[1] - v))
                })
            })
            .collect();
        err.sort_by(f64::total_cmp);
        let m = |p: &Pose| nalgebra::Matrix3::from_fn(|i, j| p.rotation[i][j]);
        let rel = nalgebra::Rotation3::from_matrix(&(m(&rig.pose) * m(&t.pose).transpose()));
        let (a, b) =
            (Vec3::from(rig.pose.projector_centre()), Vec3::from(t.pose.projector_centre()));
        CalibErrors {
            corner_median_px: err.get(err.len() / 2).copied().unwrap_or(f64::NAN),
            camera_fx_px: (rig.camera.fx - t.camera.fx).abs(),
            camera_fy_px: (rig.camera.fy - t.camera.fy).abs(),
            projector_fx_px: (rig.projector.fx / column_scale - t.projector.fx).abs(),
            projector_fy_px: (rig.projector.fy - t.projector.fy).abs(),
            pose_rotation_deg: rel.angle().to_degrees(),
            pose_translation_mm: (a - b).norm(),
        }
    }
}

/// Albedo of the black squares.
const BLACK: f64 = 0.12;
/// Albedo of the white squares and the margin.
const WHITE: f64 = 0.85;
/// Albedo around the board.
const BACKGROUND: f64 = 0.3;
/// Grey level of albedo 1 at the image centre under flat light.
const FLAT_GAIN: f64 = 235.0;
/// Relative light loss in the image corners (cos⁴-like vignetting).
const VIGNETTING: f64 = 0.3;

impl CalibSim {
    /// Checks the values; the message names the parameter and its limit.
    pub fn check(&self) -> Result<(), SimError> {
        let bad = |option, value, limit| Err(SimError::OutOfRange { option, value, limit });
        if !(1..=200).contains(&self.poses) {
            return bad("poses", self.poses as f64, "1..=200");
        }
        let (min, max) = (2, 100);
        if !(min..=max).contains(&self.cols) || !(min..=max).contains(&self.rows) {
            return Err(SimError::BoardCorners { cols: self.cols, rows: self.rows, min, max });
        }
        if !(self.square_mm.is_finite() && self.square_mm > 0.5 && self.square_mm < 500.0) {
            return bad("square", self.square_mm, "0.5..500 mm");
        }
        if !(self.distance_mm.is_finite() && self.distance_mm >= 50.0) {
            return bad("board distance", self.distance_mm, "at least 50 mm");
        }
        Ok(())
    }

    /// The board poses: tilts of up to ±30° about both axes, a little roll, the board centre
    /// near the camera axis at `distance_mm` ± 15%.
    pub fn board_poses(&self) -> Vec<Pose> {
        let n = self.poses;
        let (w, h) =
            (f64::from(self.cols - 1) * self.square_mm, f64::from(self.rows - 1) * self.square_mm);
        (0..n)
            .map(|k| {
                let t = k as f64 / n as f64 * std::f64::consts::TAU;
                let ax = 0.45 * (t * 2.0 + 0.3).sin(); // about x (rad)
                let ay = 0.5 * (t + 0.9).cos(); // about y
                let az = 0.12 * (t * 3.0).sin(); // roll
                let z = self.distance_mm * (1.0 + 0.15 * (t * 1.5 + 1.0).sin());
                let r = rot_z(az) * rot_y(ay) * rot_x(ax);
                let centre = Vec3::new(8.0 * (t * 2.5).cos(), -6.0 * (t * 1.7).sin(), z);
                let origin = centre - r * Vec3::new(w / 2.0, h / 2.0, 0.0);
                let rotation = std::array::from_fn(|i| std::array::from_fn(|j| r[(i, j)]));
                Pose { rotation, translation: origin.into() }
            })
            .collect()
    }

    /// The board albedo in `pose`.
    fn albedo(&self, pose: &Pose) -> BoardAlbedo {
        BoardAlbedo {
            rotation: pose.rotation,
            origin: pose.translation,
            cols: self.cols,
            rows: self.rows,
            square: self.square_mm,
            black: BLACK,
            white: WHITE,
            background: BACKGROUND,
        }
    }

    /// Renders the board in `pose` under flat white light as seen by `rig`'s camera.
    pub fn render_board(&self, rig: &Rig, pose: &Pose, seed: u64) -> Grid<u8> {
        let cam = &rig.camera;
        let (w, h) = (cam.width as usize, cam.height as usize);
        let board = self.albedo(pose);
        let normal = Vec3::from(pose.rotation.map(|r| r[2]));
        let origin = Vec3::from(pose.translation);
        // Board coordinates of every pixel corner (w+1 × h+1 grid, corner (x, y) at pixel
        // coordinates (x − ½, y − ½)).
        let corners: Vec<[f64; 2]> = (0..=h)
            .into_par_iter()
            .flat_map_iter(|y| {
                let board = &board;
                (0..=w).map(move |x| {
                    let d = Vec3::from(cam.ray(x as f64 - 0.5, y as f64 - 0.5));
                    let s = normal.dot(&origin) / normal.dot(&d);
                    if !(s > 0.0) {
                        return [f64::NAN; 2];
                    }
                    let (bx, by) = board.board_xy(&(d * s));
                    [bx, by]
                })
            })
            .collect();
        let (cx, cy) = (cam.cx, cam.cy);
        let r_max2 = (cx.max(w as f64 - cx)).powi(2) + (cy.max(h as f64 - cy)).powi(2);
        let mut linear = vec![0f32; w * h];
        linear.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
            for (x, out) in row.iter_mut().enumerate() {
                let c = [
                    corners[y * (w + 1) + x],
                    corners[y * (w + 1) + x + 1],
                    corners[(y + 1) * (w + 1) + x],
                    corners[(y + 1) * (w + 1) + x + 1],
                ];
                let rho = pixel_albedo(&board, &c);
                let r2 = ((x as f64 - cx).powi(2) + (y as f64 - cy).powi(2)) / r_max2;
                *out = (FLAT_GAIN * rho * (1.0 - VIGNETTING * r2)) as f32;
            }
        });
        if self.blur_sigma > 0.0 {
            linear = gaussian_blur(&linear, w, h, self.blur_sigma);
        }
        quantise(&linear, w, h, self.noise_sigma, seed)
    }

    /// The simulator of `orientation` fringes on the board in `pose`.
    fn fringe_simulator(
        &self,
        rig: &Rig,
        pose: &Pose,
        orientation: Orientation,
        seed: u64,
    ) -> Result<Simulator, SimError> {
        let normal = Vec3::from(pose.rotation.map(|r| r[2]));
        let scene = Scene {
            name: "calibration board".into(),
            shapes: vec![Shape::Plane { point: Vec3::from(pose.translation), normal }],
            albedo: Albedo::Board(self.albedo(pose)),
        };
        let frequencies = match orientation {
            Orientation::Vertical => self.vertical.clone(),
            Orientation::Horizontal => self.horizontal.clone(),
        };
        let patterns = PatternSet {
            width: rig.projector.width,
            height: rig.projector.height,
            orientation,
            steps: self.steps,
            frequencies,
            ..PatternSet::default()
        };
        let options = SimOptions {
            noise_sigma: self.noise_sigma,
            blur_sigma: self.blur_sigma,
            seed,
            ..SimOptions::default()
        };
        Simulator::new(scene, rig.clone(), patterns, options)
    }

    /// The noise seed of board pose `k`'s flat image (its fringe folders use the next two).
    pub fn pose_seed(&self, k: usize) -> u64 {
        self.seed.wrapping_mul(1000).wrapping_add(3 * k as u64)
    }

    /// Writes one pose folder `pose_dir`: `board.png` of the board in `pose` and, unless
    /// [`CalibSim::steps`] is 0, its `vertical/` and `horizontal/` capture folders; `k` is the
    /// pose's index, which seeds its noise.
    pub fn write_pose(
        &self,
        rig: &Rig,
        pose: &Pose,
        k: usize,
        pose_dir: &Path,
    ) -> Result<(), SimError> {
        let io = |path: &Path| {
            let path = path.to_owned();
            move |source| SimError::Io { path, source }
        };
        std::fs::create_dir_all(pose_dir).map_err(io(pose_dir))?;
        let seed = self.pose_seed(k);
        let img = self.render_board(rig, pose, seed);
        write_png(&pose_dir.join("board.png"), &img)?;
        if self.steps == 0 {
            return Ok(());
        }
        for (o, name) in
            [(Orientation::Vertical, "vertical"), (Orientation::Horizontal, "horizontal")]
        {
            let sub = pose_dir.join(name);
            std::fs::create_dir_all(&sub).map_err(io(&sub))?;
            let s = seed + 1 + u64::from(o == Orientation::Horizontal);
            let sim = self.fringe_simulator(rig, pose, o, s)?;
            let spec = sim.capture_spec();
            spec.images
                .files
                .par_iter()
                .enumerate()
                .try_for_each(|(i, f)| write_png(&sub.join(f), &sim.render(i)))?;
            let p = sub.join(CAPTURE_FILE_NAME);
            atomic_write(&p, spec.to_toml().as_bytes()).map_err(io(&p))?;
        }
        Ok(())
    }

    /// Writes the calibration folder `dir` for `rig` (atomically: built under a temporary
    /// name, `calib.toml` written last) and returns its truth.
    pub fn write(&self, rig: &Rig, dir: &Path) -> Result<CalibTruth, SimError> {
        self.check()?;
        let boards = self.board_poses();
        let io = |path: &Path| {
            let path = path.to_owned();
            move |source| SimError::Io { path, source }
        };
        write_folder(dir, fringe_calib::board::CALIB_FILE, |staging| {
            for (k, pose) in boards.iter().enumerate() {
                self.write_pose(rig, pose, k, &staging.join(format!("pose_{k:02}")))?;
            }
            let truth = CalibTruth { rig: rig.clone(), boards: boards.clone() };
            let truth_dir = staging.join(crate::capture::TRUTH_DIR);
            std::fs::create_dir_all(&truth_dir).map_err(io(&truth_dir))?;
            let p = truth_dir.join("truth.toml");
            let text = format!(
                "# fringe-sim calibration truth: board poses X_cam = R * X_board + T (mm)\n{}",
                toml::to_string(&truth).expect("truth serialises")
            );
            atomic_write(&p, text.as_bytes()).map_err(io(&p))?;
            let p = staging.join("calib.toml");
            let text = format!(
                "[board]\nkind = \"checkerboard\"\ncols = {}\nrows = {}\nsquare_mm = {:?}\n",
                self.cols, self.rows, self.square_mm
            );
            atomic_write(&p, text.as_bytes()).map_err(io(&p))
        })?;
        Ok(CalibTruth { rig: rig.clone(), boards })
    }
}

/// Mean albedo over a pixel whose corners have board coordinates `c` (top-left, top-right,
/// bottom-left, bottom-right), integrated exactly: the board's albedo is constant on the cells
/// of its square grid (squares, margin and background all end on multiples of the square), so
/// the pixel's footprint (the quadrilateral of its corners) is clipped to every cell it
/// touches and the cells' albedos are weighted by the clipped areas. (A footprint is the image
/// of the pixel square under a homography, so its sides are straight; the area ratios on the
/// board equal those on the pixel to the first order of the perspective across one pixel.)
/// Point supersampling instead would put every edge on a grid of sub-sample positions and
/// move the corners by up to half a sub-sample.
fn pixel_albedo(board: &BoardAlbedo, c: &[[f64; 2]; 4]) -> f64 {
    if c.iter().any(|p| p[0].is_nan()) {
        return 0.0;
    }
    let sq = board.square;
    let cell = |p: &[f64; 2]| ((p[0] / sq).floor(), (p[1] / sq).floor());
    let first = cell(&c[0]);
    if c.iter().all(|p| cell(p) == first) {
        return board.at_board((first.0 + 0.5) * sq, (first.1 + 0.5) * sq);
    }
    let quad = vec![c[0], c[1], c[3], c[2]];
    let total = polygon_area(&quad);
    if total <= 0.0 {
        return board.at_board(c[0][0], c[0][1]);
    }
    let (lo, hi) = c.iter().fold(((f64::MAX, f64::MAX), (f64::MIN, f64::MIN)), |(l, h), p| {
        ((l.0.min(p[0]), l.1.min(p[1])), (h.0.max(p[0]), h.1.max(p[1])))
    });
    let (i0, i1) = ((lo.0 / sq).floor() as i64, (hi.0 / sq).floor() as i64);
    let (j0, j1) = ((lo.1 / sq).floor() as i64, (hi.1 / sq).floor() as i64);
    let mut sum = 0.0;
    for j in j0..=j1 {
        for i in i0..=i1 {
            let (x0, y0) = (i as f64 * sq, j as f64 * sq);
            let part = clip_to_box(&quad, [x0, y0], [x0 + sq, y0 + sq]);
            let a = polygon_area(&part);
            if a > 0.0 {
                sum += a * board.at_board(x0 + 0.5 * sq, y0 + 0.5 * sq);
            }
        }
    }
    sum / total
}

/// Absolute area of a simple polygon (shoelace).
fn polygon_area(p: &[[f64; 2]]) -> f64 {
    let n = p.len();
    let twice: f64 = (0..n)
        .map(|k| {
            let (a, b) = (p[k], p[(k + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum();
    0.5 * twice.abs()
}

/// The part of convex polygon `p` inside the axis-aligned box `lo..hi` (Sutherland–Hodgman).
fn clip_to_box(p: &[[f64; 2]], lo: [f64; 2], hi: [f64; 2]) -> Vec<[f64; 2]> {
    let mut poly = p.to_vec();
    // Each half-plane as (axis, bound, keep below).
    for (axis, bound, below) in
        [(0, lo[0], false), (0, hi[0], true), (1, lo[1], false), (1, hi[1], true)]
    {
        if poly.is_empty() {
            break;
        }
        let inside = |q: &[f64; 2]| if below { q[axis] <= bound } else { q[axis] >= bound };
        let mut out = Vec::with_capacity(poly.len() + 2);
        for k in 0..poly.len() {
            let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
            let (ia, ib) = (inside(&a), inside(&b));
            if ia {
                out.push(a);
            }
            if ia != ib {
                let t = (bound - a[axis]) / (b[axis] - a[axis]);
                out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
            }
        }
        poly = out;
    }
    poly
}

/// Adds Gaussian noise `sigma` (seeded per row) and rounds to 8 bits.
fn quantise(linear: &[f32], w: usize, h: usize, sigma: f64, seed: u64) -> Grid<u8> {
    let mut data = vec![0u8; w * h];
    data.par_chunks_mut(w).zip(linear.par_chunks(w)).enumerate().for_each(|(y, (out, lin))| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(y as u64);
        for (o, &v) in out.iter_mut().zip(lin) {
            let n: f64 = if sigma > 0.0 { rng.sample(StandardNormal) } else { 0.0 };
            *o = (f64::from(v) + sigma * n).round().clamp(0.0, 255.0) as u8;
        }
    });
    Grid { width: w, height: h, data }
}

fn write_png(path: &Path, img: &Grid<u8>) -> Result<(), SimError> {
    let png =
        encode_png(img).map_err(|source| SimError::Encode { path: path.to_owned(), source })?;
    atomic_write(path, &png).map_err(|source| SimError::Io { path: path.to_owned(), source })
}

fn rot_x(a: f64) -> nalgebra::Matrix3<f64> {
    nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::x_axis(), a).into_inner()
}

fn rot_y(a: f64) -> nalgebra::Matrix3<f64> {
    nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::y_axis(), a).into_inner()
}

fn rot_z(a: f64) -> nalgebra::Matrix3<f64> {
    nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), a).into_inner()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pixel wholly inside a square reads that square's albedo; one split by an edge reads
    /// the area-weighted mean of both sides, exactly, wherever the edge crosses it.
    #[test]
    fn pixel_albedo_integrates_the_footprint() {
        let sim = CalibSim::default();
        let board = sim.albedo(&Pose::identity());
        let at = |x0: f64, y0: f64| {
            let c = [[x0, y0], [x0 + 0.1, y0], [x0, y0 + 0.1], [x0 + 0.1, y0 + 0.1]];
            pixel_albedo(&board, &c)
        };
        assert_eq!(at(5.0, 5.0), BLACK);
        assert_eq!(at(25.0, 5.0), WHITE);
        for f in [0.5, 0.3, 0.137, 0.9] {
            // The edge x = 20 mm leaves `f` of the pixel on the black side.
            let split = at(20.0 - 0.1 * f, 5.0);
            let want = f * BLACK + (1.0 - f) * WHITE;
            assert!((split - want).abs() < 1e-12, "{f}: {split} against {want}");
        }
        // A pixel over a corner, rotated by 45°: a diamond with its centre on the junction
        // (20, 20) is half black, half white.
        let d = [[20.0, 19.9], [20.1, 20.0], [19.9, 20.0], [20.0, 20.1]];
        let v = pixel_albedo(&board, &d);
        assert!((v - (BLACK + WHITE) / 2.0).abs() < 1e-12, "{v}");
    }
}

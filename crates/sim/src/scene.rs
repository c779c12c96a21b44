//! Scenes: a reference plane plus objects, in camera coordinates (mm, camera looking along +z).
//!
//! Every shape answers one question — the first intersection of a ray `o + t·d` with
//! `t_min < t < t_max` — which serves both camera rays and shadow rays towards the projector.

use nalgebra::Vector3;
use rayon::prelude::*;

/// A 3-vector in millimetres.
pub type Vec3 = Vector3<f64>;

/// The built-in scenes of `fringe simulate --scene NAME`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SceneKind {
    /// Only the reference plane.
    Plane,
    /// A sphere standing out of the reference plane.
    Sphere,
    /// A staircase box on the reference plane (sharp edges, cast shadows).
    Steps,
    /// A smooth bust-like relief (sum of Gaussian bumps) on the plane, textured albedo.
    Demo,
}

impl SceneKind {
    /// All built-in scenes, in documentation order.
    pub const ALL: [SceneKind; 4] =
        [SceneKind::Plane, SceneKind::Sphere, SceneKind::Steps, SceneKind::Demo];

    /// The name used on the command line and in `truth.toml`.
    pub fn name(self) -> &'static str {
        match self {
            SceneKind::Plane => "plane",
            SceneKind::Sphere => "sphere",
            SceneKind::Steps => "steps",
            SceneKind::Demo => "demo",
        }
    }
}

impl std::str::FromStr for SceneKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        SceneKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| format!("unknown scene '{s}': choose one of plane, sphere, steps, demo"))
    }
}

/// Where a ray met a surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Ray parameter of the intersection.
    pub t: f64,
    /// Unit surface normal at the hit, facing against the incoming ray.
    pub normal: Vec3,
}

/// One Gaussian bump `a · exp(−((x−x0)²/(2sx²) + (y−y0)²/(2sy²)))` of a [`Relief`], mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bump {
    /// Centre x, mm.
    pub x: f64,
    /// Centre y, mm.
    pub y: f64,
    /// Width along x (standard deviation), mm.
    pub sx: f64,
    /// Width along y, mm.
    pub sy: f64,
    /// Height towards the camera, mm (negative: a dent).
    pub a: f64,
}

/// A smooth height field `z = base_z − h(x, y)` with `h` a sum of Gaussian bumps: the plane
/// `z = base_z` far from the bumps, raised towards the camera on them.
#[derive(Debug, Clone, PartialEq)]
pub struct Relief {
    /// Depth of the flat part, mm.
    pub base_z: f64,
    /// The bumps.
    pub bumps: Vec<Bump>,
    /// Upper bound of `h`.
    h_max: f64,
    /// Lower bound of `h`.
    h_min: f64,
    /// Upper bound of `|∇h|`.
    slope_max: f64,
    /// Upper bounds of `h` per cell, for skipping empty space.
    grid: HeightGrid,
}

/// Upper bounds of a height field on square cells, each valid for the cell and its eight
/// neighbours (so a segment moving at most half a cell from a point stays covered).
#[derive(Debug, Clone, PartialEq)]
struct HeightGrid {
    x0: f64,
    y0: f64,
    cell: f64,
    nx: usize,
    ny: usize,
    bound: Vec<f64>,
    /// Upper bounds of `|∇h|`, same layout.
    slope: Vec<f64>,
}

impl HeightGrid {
    fn flat(bound: f64) -> Self {
        Self { x0: 0.0, y0: 0.0, cell: 1e9, nx: 1, ny: 1, bound: vec![bound], slope: vec![1e9] }
    }

    /// Upper bounds of `h` and `|∇h|` within half a cell of `(x, y)`.
    fn at(&self, x: f64, y: f64) -> (f64, f64) {
        let i = ((x - self.x0) / self.cell).floor().clamp(0.0, (self.nx - 1) as f64) as usize;
        let j = ((y - self.y0) / self.cell).floor().clamp(0.0, (self.ny - 1) as f64) as usize;
        (self.bound[j * self.nx + i], self.slope[j * self.nx + i])
    }
}

impl Relief {
    /// A relief over the plane `z = base_z`.
    ///
    /// The bounds of `h` and `|∇h|` that make ray casting fast and safe are found by sampling a
    /// 1 mm grid over ±4σ of every bump, widened by what the function can do between samples
    /// (Lipschitz bounds of `h` and of `∇h` times half the grid diagonal) and by the bumps' tails
    /// beyond 4σ.
    pub fn new(base_z: f64, bumps: Vec<Bump>) -> Self {
        let min_s = |b: &Bump| b.sx.min(b.sy);
        let lip_h: f64 = bumps.iter().map(|b| b.a.abs() * (-0.5f64).exp() / min_s(b)).sum();
        // The Hessian of a·exp(−r²/2) has spectral norm at most |a|/min(sx, sy)².
        let lip_grad: f64 = bumps.iter().map(|b| b.a.abs() / min_s(b).powi(2)).sum();
        let tail = (-8.0f64).exp();
        let h_tail: f64 = bumps.iter().map(|b| b.a.abs() * tail).sum();
        let g_tail: f64 = bumps.iter().map(|b| b.a.abs() * 4.0 * tail / min_s(b)).sum();
        let mut relief = Self {
            base_z,
            bumps,
            h_max: h_tail,
            h_min: -h_tail,
            slope_max: lip_h,
            grid: HeightGrid::flat(h_tail),
        };
        if relief.bumps.is_empty() {
            return relief;
        }
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for b in &relief.bumps {
            x0 = x0.min(b.x - 4.0 * b.sx);
            x1 = x1.max(b.x + 4.0 * b.sx);
            y0 = y0.min(b.y - 4.0 * b.sy);
            y1 = y1.max(b.y + 4.0 * b.sy);
        }
        let step = 1.0;
        let (nx, ny) = (((x1 - x0) / step).ceil() as usize, ((y1 - y0) / step).ceil() as usize);
        let rows: Vec<ReliefRow> = (0..=ny)
            .into_par_iter()
            .map(|j| {
                let (mut hi, mut lo, mut g) = (0.0f64, 0.0f64, 0.0f64);
                let row = (0..=nx)
                    .map(|i| {
                        let (h, hx, hy) = relief.height(x0 + i as f64 * step, y0 + j as f64 * step);
                        hi = hi.max(h);
                        lo = lo.min(h);
                        g = g.max(hx.hypot(hy));
                        (h, hx.hypot(hy))
                    })
                    .collect();
                (row, hi, lo, g)
            })
            .collect();
        let (mut h_max, mut h_min, mut g_max) = (0.0f64, 0.0f64, 0.0f64);
        for r in &rows {
            (h_max, h_min, g_max) = (h_max.max(r.1), h_min.min(r.2), g_max.max(r.3));
        }
        let half_diag = step * std::f64::consts::FRAC_1_SQRT_2;
        let margin = lip_h * half_diag + h_tail + 1e-6;
        relief.h_max = h_max + margin;
        relief.h_min = h_min - margin;
        relief.slope_max = (g_max + lip_grad * half_diag + g_tail).min(lip_h);
        // Cell maxima on 4 mm cells with one cell of padding (beyond the box h ≤ h_tail),
        // dilated over the 3×3 neighbourhood, plus the between-samples margin.
        let cell = 4.0;
        let (gx0, gy0) = (x0 - cell, y0 - cell);
        let gnx = ((x1 - x0) / cell).ceil() as usize + 3;
        let gny = ((y1 - y0) / cell).ceil() as usize + 3;
        let mut cells = vec![h_tail; gnx * gny];
        let mut slopes = vec![g_tail; gnx * gny];
        for (j, (row, ..)) in rows.iter().enumerate() {
            let cj = (((y0 + j as f64 * step) - gy0) / cell).floor() as usize;
            for (i, &(h, g)) in row.iter().enumerate() {
                let ci = (((x0 + i as f64 * step) - gx0) / cell).floor() as usize;
                let c = &mut cells[cj.min(gny - 1) * gnx + ci.min(gnx - 1)];
                *c = c.max(h);
                let c = &mut slopes[cj.min(gny - 1) * gnx + ci.min(gnx - 1)];
                *c = c.max(g);
            }
        }
        let mut bound = vec![0.0; gnx * gny];
        let mut slope = vec![0.0; gnx * gny];
        let g_margin = lip_grad * half_diag + g_tail;
        for cj in 0..gny {
            for ci in 0..gnx {
                let (mut m, mut ms) = (f64::MIN, 0.0f64);
                for j in cj.saturating_sub(1)..(cj + 2).min(gny) {
                    for i in ci.saturating_sub(1)..(ci + 2).min(gnx) {
                        m = m.max(cells[j * gnx + i]);
                        ms = ms.max(slopes[j * gnx + i]);
                    }
                }
                bound[cj * gnx + ci] = m + margin;
                slope[cj * gnx + ci] = (ms + g_margin).min(lip_h);
            }
        }
        relief.grid = HeightGrid { x0: gx0, y0: gy0, cell, nx: gnx, ny: gny, bound, slope };
        relief
    }

    /// Height `h(x, y)` and its gradient.
    pub fn height(&self, x: f64, y: f64) -> (f64, f64, f64) {
        let (mut h, mut hx, mut hy) = (0.0, 0.0, 0.0);
        for b in &self.bumps {
            let dx = (x - b.x) / b.sx;
            let dy = (y - b.y) / b.sy;
            let g = b.a * (-0.5 * (dx * dx + dy * dy)).exp();
            h += g;
            hx -= g * dx / b.sx;
            hy -= g * dy / b.sy;
        }
        (h, hx, hy)
    }

    /// `G(p) = z − base_z + h(x, y)`: negative in front of the surface, positive behind it.
    fn signed(&self, p: &Vec3) -> f64 {
        let (h, _, _) = self.height(p.x, p.y);
        p.z - self.base_z + h
    }

    fn intersect(&self, o: &Vec3, d: &Vec3, t_min: f64, t_max: f64) -> Option<Hit> {
        // Clip to the slab base_z − h_max ≤ z ≤ base_z − h_min that holds the surface.
        let (z_lo, z_hi) = (self.base_z - self.h_max, self.base_z - self.h_min);
        let (mut t0, mut t1) = (t_min, t_max);
        if d.z.abs() < 1e-15 {
            if o.z < z_lo || o.z > z_hi {
                return None;
            }
        } else {
            let (a, b) = ((z_lo - o.z) / d.z, (z_hi - o.z) / d.z);
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
        if t0 >= t1 {
            return None;
        }
        let dxy = d.x.hypot(d.y);
        let mut t = t0;
        let mut g = self.signed(&(o + d * t));
        if g >= 0.0 {
            // Starting behind the surface: such a ray sees no surface in front of it.
            return None;
        }
        if d.z.abs() > self.slope_max * dxy {
            // dG/dt = d_z + ∇h·d_xy has the sign of d_z along the whole ray: G is monotone.
            if d.z < 0.0 {
                return None;
            }
            let g1 = self.signed(&(o + d * t1));
            if g1 < 0.0 {
                return None;
            }
            return Some(self.newton(o, d, t, t1));
        }
        // Skip what the cell bounds prove empty: over a sub-segment moving at most half a cell,
        // G ≤ max z − base_z + bound(start); and where the ray falls faster than the cell's
        // steepest slope (d_z < −slope·|d_xy|) G keeps decreasing from its negative start.
        let sub = 0.5 * self.grid.cell / dxy.max(1e-300);
        while t < t1 {
            let tb = (t + sub).min(t1);
            let pa = o + d * t;
            let z_top = pa.z.max(o.z + d.z * tb);
            let (h_bound, slope) = self.grid.at(pa.x, pa.y);
            let falling = d.z < 0.0 && -d.z > slope * dxy;
            if !falling && z_top - self.base_z + h_bound >= 0.0 {
                break;
            }
            t = tb;
        }
        if t >= t1 {
            return None;
        }
        g = self.signed(&(o + d * t));
        // Sphere tracing: |dG/dt| ≤ |d_z| + slope_max·|d_xy| =: lip, so from a point in front of
        // the surface (G < 0) a step of −G/lip cannot pass through it. A floor on the step keeps
        // grazing rays fast; a crossing is then bracketed and refined by regula falsi.
        let lip = d.z.abs() + self.slope_max * dxy;
        let min_step = 0.25 / d.norm();
        loop {
            let step = (-g / lip).max(min_step);
            let t_next = (t + step).min(t1);
            let g_next = self.signed(&(o + d * t_next));
            if g_next >= 0.0 {
                let t_hit = self.refine(o, d, (t, g), (t_next, g_next));
                return Some(self.hit_at(o, d, t_hit));
            }
            if t_next >= t1 {
                return None;
            }
            (t, g) = (t_next, g_next);
        }
    }

    fn hit_at(&self, o: &Vec3, d: &Vec3, t: f64) -> Hit {
        let p = o + d * t;
        let (_, hx, hy) = self.height(p.x, p.y);
        let mut normal = -Vec3::new(hx, hy, 1.0).normalize();
        if normal.dot(d) > 0.0 {
            normal = -normal;
        }
        Hit { t, normal }
    }

    /// Safeguarded Newton for a monotone increasing `G` on `[a, b]` with `G(a) < 0 ≤ G(b)`.
    fn newton(&self, o: &Vec3, d: &Vec3, mut a: f64, mut b: f64) -> Hit {
        let slope = |t: f64| {
            let p = o + d * t;
            let (h, hx, hy) = self.height(p.x, p.y);
            (p.z - self.base_z + h, d.z + hx * d.x + hy * d.y)
        };
        // Start from the far end: on the flat part of the relief that is already the answer.
        let (gb, dg) = slope(b);
        let mut t = b - gb / dg;
        let len = d.norm();
        for _ in 0..100 {
            if !(t > a && t < b) {
                t = 0.5 * (a + b);
            }
            let (g, dg) = slope(t);
            if g < 0.0 {
                a = t;
            } else {
                b = t;
            }
            let next = t - g / dg;
            if (next - t).abs() * len < 1e-10 || (b - a) * len < 1e-10 {
                t = next.clamp(a, b);
                break;
            }
            t = next;
        }
        self.hit_at(o, d, t)
    }

    /// Illinois regula falsi on a bracket with `g(a) < 0 ≤ g(b)`.
    fn refine(
        &self,
        o: &Vec3,
        d: &Vec3,
        (mut a, mut ga): (f64, f64),
        (mut b, mut gb): (f64, f64),
    ) -> f64 {
        let mut side = 0;
        for _ in 0..60 {
            if (b - a) * d.norm() < 1e-9 {
                break;
            }
            let c = (a * gb - b * ga) / (gb - ga);
            let gc = self.signed(&(o + d * c));
            if gc == 0.0 {
                return c;
            }
            if gc < 0.0 {
                (a, ga) = (c, gc);
                if side == -1 {
                    gb *= 0.5;
                }
                side = -1;
            } else {
                (b, gb) = (c, gc);
                if side == 1 {
                    ga *= 0.5;
                }
                side = 1;
            }
        }
        0.5 * (a + b)
    }
}

/// A geometric primitive.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// An infinite plane through `point` with unit `normal`.
    Plane {
        /// A point on the plane, mm.
        point: Vec3,
        /// Unit normal (either side).
        normal: Vec3,
    },
    /// A sphere.
    Sphere {
        /// Centre, mm.
        centre: Vec3,
        /// Radius, mm.
        radius: f64,
    },
    /// An axis-aligned box.
    Cuboid {
        /// Minimum corner, mm.
        min: Vec3,
        /// Maximum corner, mm.
        max: Vec3,
    },
    /// A smooth height field over a fronto-parallel plane.
    Relief(Relief),
}

impl Shape {
    /// First intersection of `o + t·d` with `t_min < t < t_max`.
    pub fn intersect(&self, o: &Vec3, d: &Vec3, t_min: f64, t_max: f64) -> Option<Hit> {
        let face = |n: Vec3| if n.dot(d) > 0.0 { -n } else { n };
        match self {
            Shape::Plane { point, normal } => {
                let den = normal.dot(d);
                if den.abs() < 1e-15 {
                    return None;
                }
                let t = normal.dot(&(point - o)) / den;
                (t > t_min && t < t_max).then(|| Hit { t, normal: face(*normal) })
            }
            Shape::Sphere { centre, radius } => {
                let oc = o - centre;
                let a = d.dot(d);
                let b = oc.dot(d);
                let c = oc.dot(&oc) - radius * radius;
                let disc = b * b - a * c;
                if disc < 0.0 {
                    return None;
                }
                let s = disc.sqrt();
                // Numerically stable roots.
                let q = -b - b.signum() * s;
                let (r1, r2) = if q == 0.0 { (0.0, 0.0) } else { (q / a, c / q) };
                let (lo, hi) = if r1 < r2 { (r1, r2) } else { (r2, r1) };
                let t = [lo, hi].into_iter().find(|&t| t > t_min && t < t_max)?;
                Some(Hit { t, normal: face((o + d * t - centre) / *radius) })
            }
            Shape::Cuboid { min, max } => {
                let (mut t_near, mut t_far) = (f64::NEG_INFINITY, f64::INFINITY);
                let (mut n_near, mut n_far) = (Vec3::zeros(), Vec3::zeros());
                for i in 0..3 {
                    if d[i].abs() < 1e-15 {
                        if o[i] < min[i] || o[i] > max[i] {
                            return None;
                        }
                        continue;
                    }
                    let (a, b) = ((min[i] - o[i]) / d[i], (max[i] - o[i]) / d[i]);
                    let (t_in, t_out) = if d[i] > 0.0 { (a, b) } else { (b, a) };
                    // Outward normal of the entry face points against the ray.
                    let mut n = Vec3::zeros();
                    n[i] = -d[i].signum();
                    if t_in > t_near {
                        t_near = t_in;
                        n_near = n;
                    }
                    if t_out < t_far {
                        t_far = t_out;
                        n_far = -n;
                    }
                }
                if t_near > t_far {
                    return None;
                }
                if t_near > t_min && t_near < t_max {
                    Some(Hit { t: t_near, normal: n_near })
                } else if t_far > t_min && t_far < t_max && t_near <= t_min {
                    Some(Hit { t: t_far, normal: face(n_far) })
                } else {
                    None
                }
            }
            Shape::Relief(r) => r.intersect(o, d, t_min, t_max),
        }
    }
}

/// Surface reflectance.
#[derive(Debug, Clone, PartialEq)]
pub enum Albedo {
    /// The same everywhere.
    Uniform(f64),
    /// `mean + amplitude·sin(2πx/px)·sin(2πy/py)` in world millimetres.
    Textured {
        /// Mean albedo.
        mean: f64,
        /// Amplitude of the texture.
        amplitude: f64,
        /// Period along x, mm.
        period_x: f64,
        /// Period along y, mm.
        period_y: f64,
    },
    /// A calibration board (see [`BoardAlbedo`]).
    Board(BoardAlbedo),
}

/// A printed checkerboard on a plane: squares of `square` mm, inner corner `(i, j)` at board
/// coordinates `(i·square, j·square, 0)`, the square between corners `(0, 0)` and `(1, 1)`
/// black, one square of white margin around the squares, and `background` beyond.
#[derive(Debug, Clone, PartialEq)]
pub struct BoardAlbedo {
    /// Board-to-camera rotation (row-major): `X_cam = R · X_board + origin`.
    pub rotation: [[f64; 3]; 3],
    /// The board origin (inner corner (0, 0)) in camera coordinates, mm.
    pub origin: [f64; 3],
    /// Inner corners along the board's x axis.
    pub cols: u32,
    /// Inner corners along its y axis.
    pub rows: u32,
    /// Square side, mm.
    pub square: f64,
    /// Albedo of the black squares.
    pub black: f64,
    /// Albedo of the white squares and the margin.
    pub white: f64,
    /// Albedo outside the board.
    pub background: f64,
}

impl BoardAlbedo {
    /// Board coordinates `(x, y)` (mm) of camera-frame point `p` (its board `z` is dropped).
    pub fn board_xy(&self, p: &Vec3) -> (f64, f64) {
        let d = [p.x - self.origin[0], p.y - self.origin[1], p.z - self.origin[2]];
        let r = &self.rotation;
        let x = r[0][0] * d[0] + r[1][0] * d[1] + r[2][0] * d[2];
        let y = r[0][1] * d[0] + r[1][1] * d[1] + r[2][1] * d[2];
        (x, y)
    }

    /// Albedo at board coordinates `(x, y)`, mm.
    pub fn at_board(&self, x: f64, y: f64) -> f64 {
        let (i, j) = ((x / self.square).floor(), (y / self.square).floor());
        let (nx, ny) = (f64::from(self.cols), f64::from(self.rows));
        if i < -2.0 || j < -2.0 || i > nx || j > ny {
            return self.background;
        }
        if i < -1.0 || j < -1.0 || i > nx - 1.0 || j > ny - 1.0 {
            return self.white;
        }
        if (i + j).rem_euclid(2.0) == 0.0 { self.black } else { self.white }
    }
}

impl Albedo {
    /// Albedo at a world point.
    pub fn at(&self, p: &Vec3) -> f64 {
        match *self {
            Albedo::Uniform(a) => a,
            Albedo::Textured { mean, amplitude, period_x, period_y } => {
                let tau = std::f64::consts::TAU;
                mean + amplitude * (tau * p.x / period_x).sin() * (tau * p.y / period_y).sin()
            }
            Albedo::Board(ref b) => {
                let (x, y) = b.board_xy(p);
                b.at_board(x, y)
            }
        }
    }

    /// Largest albedo anywhere.
    pub fn max(&self) -> f64 {
        match *self {
            Albedo::Uniform(a) => a,
            Albedo::Textured { mean, amplitude, .. } => mean + amplitude.abs(),
            Albedo::Board(ref b) => b.black.max(b.white).max(b.background),
        }
    }
}

/// A scene: shapes (their union) and an albedo.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Scene name (recorded in the ground truth).
    pub name: String,
    /// The shapes; a ray sees the nearest.
    pub shapes: Vec<Shape>,
    /// Reflectance of every surface.
    pub albedo: Albedo,
}

impl Scene {
    /// A built-in scene with its reference plane at depth `distance` mm.
    pub fn builtin(kind: SceneKind, distance: f64) -> Self {
        let l = distance;
        let plane =
            Shape::Plane { point: Vec3::new(0.0, 0.0, l), normal: Vec3::new(0.0, 0.0, -1.0) };
        let (shapes, albedo) = match kind {
            SceneKind::Plane => (vec![plane], Albedo::Uniform(0.85)),
            SceneKind::Sphere => (
                vec![plane, Shape::Sphere { centre: Vec3::new(0.0, 0.0, l - 20.0), radius: 50.0 }],
                Albedo::Uniform(0.85),
            ),
            SceneKind::Steps => {
                // Four 12 mm steps rising towards +x (towards the projector side), 120 mm wide.
                let mut shapes = vec![plane];
                for i in 0..4 {
                    let x0 = -75.0 + 25.0 * f64::from(i);
                    shapes.push(Shape::Cuboid {
                        min: Vec3::new(x0, -60.0, l - 12.0 * f64::from(i + 1)),
                        max: Vec3::new(75.0, 60.0, l),
                    });
                }
                (shapes, Albedo::Uniform(0.85))
            }
            SceneKind::Demo => (vec![Shape::Relief(Relief::new(l, bust()))], demo_albedo()),
        };
        Self { name: kind.name().to_owned(), shapes, albedo }
    }

    /// Nearest intersection with any shape.
    pub fn intersect(&self, o: &Vec3, d: &Vec3, t_min: f64, t_max: f64) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        for s in &self.shapes {
            let limit = best.map_or(t_max, |h| h.t);
            if let Some(h) = s.intersect(o, d, t_min, limit) {
                best = Some(h);
            }
        }
        best
    }

    /// True when the open segment from `p` to `q` touches any surface (`p` itself excluded:
    /// the first `margin` mm are skipped so a point does not shadow itself).
    pub fn occluded(&self, p: &Vec3, q: &Vec3, margin: f64) -> bool {
        let d = q - p;
        let len = d.norm();
        if len <= 2.0 * margin {
            return false;
        }
        let (t0, t1) = (margin / len, 1.0 - margin / len);
        self.shapes.iter().any(|s| s.intersect(p, &d, t0, t1).is_some())
    }
}

/// The bust of the demo scene: head, nose, brows, eye sockets, mouth, chin, neck and shoulders.
fn bust() -> Vec<Bump> {
    let b = |x, y, sx, sy, a| Bump { x, y, sx, sy, a };
    vec![
        b(0.0, -20.0, 34.0, 44.0, 52.0), // head
        b(0.0, -18.0, 6.5, 13.0, 12.0),  // nose
        b(-16.0, -36.0, 7.0, 5.0, -6.0), // eye sockets
        b(16.0, -36.0, 7.0, 5.0, -6.0),
        b(0.0, -45.0, 22.0, 5.0, 3.0),   // brow ridge
        b(0.0, 4.0, 11.0, 3.5, 2.5),     // mouth
        b(0.0, 16.0, 13.0, 7.0, 4.0),    // chin
        b(0.0, 62.0, 16.0, 20.0, 18.0),  // neck
        b(0.0, 100.0, 85.0, 26.0, 26.0), // shoulders
    ]
}

fn demo_albedo() -> Albedo {
    Albedo::Textured { mean: 0.9, amplitude: 0.05, period_x: 41.0, period_y: 57.0 }
}

/// One row of a tabulated relief: (height, slope) samples, then the row's max height,
/// min height and max slope.
type ReliefRow = (Vec<(f64, f64)>, f64, f64, f64);

#[cfg(test)]
mod tests {
    use super::*;

    fn hit_z(s: &Shape, x: f64, y: f64) -> Option<f64> {
        s.intersect(&Vec3::zeros(), &Vec3::new(x, y, 1.0), 1e-9, f64::INFINITY).map(|h| h.t)
    }

    #[test]
    fn sphere_plane_and_box_hits() {
        let sphere = Shape::Sphere { centre: Vec3::new(0.0, 0.0, 500.0), radius: 50.0 };
        assert!((hit_z(&sphere, 0.0, 0.0).unwrap() - 450.0).abs() < 1e-9);
        assert!(hit_z(&sphere, 0.2, 0.0).is_none());
        let cuboid = Shape::Cuboid {
            min: Vec3::new(-10.0, -10.0, 300.0),
            max: Vec3::new(10.0, 10.0, 320.0),
        };
        let h = cuboid
            .intersect(&Vec3::zeros(), &Vec3::new(0.01, 0.0, 1.0), 1e-9, f64::INFINITY)
            .unwrap();
        assert!((h.t - 300.0).abs() < 1e-9 && h.normal == Vec3::new(0.0, 0.0, -1.0));
        // A ray from inside leaves through the far face; one leaving from a face misses.
        let inside =
            cuboid.intersect(&Vec3::new(0.0, 0.0, 310.0), &Vec3::new(1.0, 0.0, 0.0), 1e-9, 1e9);
        assert!((inside.unwrap().t - 10.0).abs() < 1e-9);
        let leaving =
            cuboid.intersect(&Vec3::new(0.0, 0.0, 300.0), &Vec3::new(0.0, 0.0, -1.0), 1e-6, 1e9);
        assert!(leaving.is_none());
        // Entry through a side face, ray towards −x.
        let side =
            cuboid.intersect(&Vec3::new(50.0, 0.0, 310.0), &Vec3::new(-1.0, 0.0, 0.0), 0.0, 1e9);
        let side = side.unwrap();
        assert!((side.t - 40.0).abs() < 1e-9 && side.normal == Vec3::new(1.0, 0.0, 0.0));
    }

    #[test]
    fn relief_hit_lies_on_the_surface() {
        let r = Relief::new(555.0, bust());
        let shape = Shape::Relief(r.clone());
        for &(x, y) in &[(0.0, 0.0), (0.03, -0.04), (-0.1, 0.12), (0.2, 0.2), (0.0, -0.033)] {
            let z = hit_z(&shape, x, y).unwrap();
            let (h, _, _) = r.height(x * z, y * z);
            assert!((z - (555.0 - h)).abs() < 1e-7, "({x},{y}): z {z} vs {}", 555.0 - h);
        }
        // Gradient matches a finite difference.
        let (_, hx, hy) = r.height(3.0, -7.0);
        let e = 1e-5;
        let fx = (r.height(3.0 + e, -7.0).0 - r.height(3.0 - e, -7.0).0) / (2.0 * e);
        let fy = (r.height(3.0, -7.0 + e).0 - r.height(3.0, -7.0 - e).0) / (2.0 * e);
        assert!((hx - fx).abs() < 1e-6 && (hy - fy).abs() < 1e-6);
    }

    #[test]
    fn relief_matches_brute_force_marching_on_steep_and_grazing_rays() {
        let r = Relief::new(555.0, bust());
        // Bounds hold on a fine independent sample.
        for j in -100..100 {
            for i in -100..100 {
                let (h, hx, hy) = r.height(f64::from(i) * 1.37, f64::from(j) * 1.41);
                assert!(h <= r.h_max && h >= r.h_min && hx.hypot(hy) <= r.slope_max);
                let (x, y) = (f64::from(i) * 1.37, f64::from(j) * 1.41);
                for (dx, dy) in [(0.0, 0.0), (1.9, -1.9), (-1.9, 1.2)] {
                    let (h, hx, hy) = r.height(x + dx, y + dy);
                    let (h_bound, g_bound) = r.grid.at(x, y);
                    assert!(h <= h_bound && hx.hypot(hy) <= g_bound);
                }
            }
        }
        let brute = |o: Vec3, d: Vec3| -> Option<f64> {
            let n = 400_000;
            let t_end = 5000.0 / d.norm();
            let mut prev = r.signed(&o);
            for k in 1..=n {
                let t = t_end * f64::from(k) / f64::from(n);
                let g = r.signed(&(o + d * t));
                if prev < 0.0 && g >= 0.0 {
                    return Some(t);
                }
                prev = g;
            }
            None
        };
        let rays = [
            (Vec3::zeros(), Vec3::new(0.05, -0.02, 1.0)), // camera ray (monotone)
            (Vec3::new(-300.0, -20.0, 470.0), Vec3::new(1.0, 0.0, 0.15)), // grazing from the side
            (Vec3::new(0.0, 300.0, 480.0), Vec3::new(0.0, -1.0, 0.02)),
            (Vec3::new(40.0, -20.0, 530.0), Vec3::new(0.3, 0.0, -1.0)), // leaving upwards
            (Vec3::new(-250.0, -20.0, 300.0), Vec3::new(1.0, 0.1, 0.9)),
        ];
        for (o, d) in rays {
            let fast = Shape::Relief(r.clone()).intersect(&o, &d, 1e-9, f64::INFINITY);
            match (fast, brute(o, d)) {
                (Some(h), Some(t)) => {
                    assert!((h.t - t).abs() * d.norm() < 0.02, "{o:?} {d:?}: {} vs {t}", h.t)
                }
                (None, None) => {}
                (a, b) => panic!("{o:?} {d:?}: fast {a:?} vs brute {b:?}"),
            }
        }
    }

    #[test]
    fn scene_names_parse() {
        for k in SceneKind::ALL {
            assert_eq!(k.name().parse::<SceneKind>().unwrap(), k);
        }
        assert!("cube".parse::<SceneKind>().unwrap_err().contains("plane, sphere, steps, demo"));
    }
}

//! Checkerboard corner detection.
//!
//! 1. **Candidates.** After a Gaussian smoothing (σ = 1.5 px) the Hessian of an X-junction has
//!    eigenvalues of opposite sign: `S = I_xy² − I_xx·I_yy` peaks there and nowhere else (edges
//!    have one zero eigenvalue, blobs two of the same sign). Local maxima of `S` above a share of
//!    the strongest are candidates.
//! 2. **Verification.** On a circle around a true junction the grey level crosses its local mean
//!    exactly four times (two dark and two bright sectors); the crossings give the directions of
//!    the two edges. Vignetting and uneven light leave this test unchanged.
//! 3. **Sub-pixel refinement** by gradient orthogonality (the principle of OpenCV's
//!    `cornerSubPix`): at every point `p` near the corner `q` the image gradient `g` is
//!    perpendicular to `p − q`, so `q` solves `Σ w |g| n nᵀ (q − p) = 0` (`n = g / |g|`),
//!    iterated with a Gaussian window re-centred on `q`. The window grows with the square size
//!    (more pixels average more noise) but stays inside the neighbouring squares. Two choices
//!    keep it unbiased on pixel-integrated images: the gradient is evaluated on offsets that
//!    are whole pixels from `q` with a kernel support symmetric about each point, so the samples
//!    are point-symmetric about a true junction; and the weight is `|g|`, not `|g|²`: across a
//!    sampled edge the gradient is a mixture of two kernels whose weights are linear in the
//!    edge's sub-pixel position, which a first moment follows exactly and a second moment
//!    does not (`|g|²` moves corners by up to 0.03 px towards the pixel grid).
//! 4. **Ordering.** Neighbours are found along each corner's edge directions and indexed by a
//!    breadth-first walk; the grid must be complete (a partial view cannot be indexed without
//!    markers and is reported as such). The board frame is made right-handed (its z axis points
//!    away from the camera) and, where the board's colours allow (`cols + rows` odd), the square
//!    between corners (0, 0) and (1, 1) is the black one; otherwise corner (0, 0) is the one
//!    from which the board's x axis points most to the right of the image.

use std::collections::{HashMap, VecDeque};

use rayon::prelude::*;

/// A grey image in `f32`, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Grey levels, row-major.
    pub data: Vec<f32>,
}

impl Image {
    /// The grey level at integer pixel `(x, y)`, clamped to the image.
    fn at(&self, x: isize, y: isize) -> f32 {
        let x = x.clamp(0, self.width as isize - 1) as usize;
        let y = y.clamp(0, self.height as isize - 1) as usize;
        self.data[y * self.width + x]
    }

    /// The gradient at the sub-pixel position `(x, y)` of the image smoothed by a Gaussian of
    /// `sigma` pixels, evaluated exactly (derivative-of-Gaussian weights over the pixels
    /// around it, no interpolation), so it is the same function wherever it is sampled.
    fn gradient(&self, x: f64, y: f64, sigma: f64) -> [f64; 2] {
        // The support is every pixel within 4σ of `(x, y)` on each axis, symmetric about the
        // point itself: a window centred on the nearest pixel would cut the kernel unevenly
        // and pull the gradient towards the pixel grid (a bias of a few hundredths of a pixel
        // on the refined corners).
        let reach = 4.0 * sigma;
        let s2 = 2.0 * sigma * sigma;
        let weights = |c: f64| -> (isize, Vec<(f64, f64)>) {
            let (lo, hi) = ((c - reach).ceil() as isize, (c + reach).floor() as isize);
            let w = (lo..=hi)
                .map(|p| {
                    let d = p as f64 - c;
                    let g = (-d * d / s2).exp();
                    (g, d * g)
                })
                .collect();
            (lo, w)
        };
        let ((x0, wx), (y0, wy)) = (weights(x), weights(y));
        let (mut sx, mut sy, mut norm) = (0.0, 0.0, 0.0);
        for (j, &(gy, dgy)) in wy.iter().enumerate() {
            for (i, &(gx, dgx)) in wx.iter().enumerate() {
                let v = f64::from(self.at(x0 + i as isize, y0 + j as isize));
                sx += dgx * gy * v;
                sy += gx * dgy * v;
                norm += gx * gy;
            }
        }
        let k = 1.0 / (norm * sigma * sigma);
        [sx * k, sy * k]
    }

    /// Bilinear sample at `(x, y)`.
    fn sample(&self, x: f64, y: f64) -> f64 {
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as isize, y0 as isize);
        let a = f64::from(self.at(x0, y0));
        let b = f64::from(self.at(x0 + 1, y0));
        let c = f64::from(self.at(x0, y0 + 1));
        let d = f64::from(self.at(x0 + 1, y0 + 1));
        a * (1.0 - fx) * (1.0 - fy) + b * fx * (1.0 - fy) + c * (1.0 - fx) * fy + d * fx * fy
    }
}

/// Why no board was found in an image.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DetectError {
    /// Too few X-junctions: the board is not in the picture (or far too dark or blurred).
    #[error("no checkerboard found ({found} corner-like points, {wanted} needed)")]
    NoBoard {
        /// Verified junctions found.
        found: usize,
        /// Inner corners of the board.
        wanted: usize,
    },
    /// Junctions were found but do not form the full grid.
    #[error(
        "found a {found_cols}x{found_rows} grid of corners, not the board's {cols}x{rows}: the board is partly out of view, covered or badly lit"
    )]
    Partial {
        /// Grid extent found along the first axis.
        found_cols: usize,
        /// Grid extent found along the second axis.
        found_rows: usize,
        /// Board inner corners along x.
        cols: usize,
        /// Board inner corners along y.
        rows: usize,
    },
    /// The junctions could not be put on one consistent grid.
    #[error("corners could not be put in a consistent order ({0})")]
    Inconsistent(String),
}

/// A verified X-junction.
#[derive(Debug, Clone, Copy)]
struct Junction {
    /// Position, pixels.
    p: [f64; 2],
    /// The two edge directions (unit vectors, defined up to sign).
    edges: [[f64; 2]; 2],
}

/// Smoothing of the saddle response, pixels.
const RESPONSE_SIGMA: f64 = 1.5;
/// Radius of the verification circle, pixels.
const CIRCLE_RADIUS: f64 = 5.0;
/// Angular tolerance for a neighbour along an edge direction, radians.
const NEIGHBOUR_TOLERANCE: f64 = 0.3;
/// Smoothing of the gradients used by the sub-pixel refinement, pixels (at most; less on
/// boards whose squares are under 16 pixels). A sharp edge sampled by pixels has a gradient
/// profile that is the mixture of two kernels one pixel apart, weighted by the edge's
/// sub-pixel position; the wider the kernel the closer its first moment stays to the edge.
const GRADIENT_SIGMA: f64 = 2.0;

/// Detects the `cols × rows` inner corners of a checkerboard; returns them row-major
/// (`j · cols + i` is corner `(i, j)`), in pixel-centre coordinates.
pub fn detect_checkerboard(
    img: &Image,
    cols: usize,
    rows: usize,
) -> Result<Vec<[f64; 2]>, DetectError> {
    let wanted = cols * rows;
    let smooth = gaussian(img, RESPONSE_SIGMA);
    let candidates = saddle_candidates(&smooth, 6 * wanted);
    let junctions: Vec<Junction> =
        candidates.par_iter().filter_map(|&p| verify(&smooth, p)).collect();
    let junctions = dedup(junctions);
    if junctions.len() < wanted {
        return Err(DetectError::NoBoard { found: junctions.len(), wanted });
    }
    let grid = order(&junctions, cols, rows)?;
    let spacing = grid_spacing(&grid, cols, rows);
    let refined: Vec<[f64; 2]> = grid.par_iter().map(|&p| refine(img, p, spacing)).collect();
    Ok(refined)
}

/// Separable Gaussian smoothing with clamped edges.
fn gaussian(img: &Image, sigma: f64) -> Image {
    let r = (3.0 * sigma).ceil() as isize;
    let k: Vec<f32> =
        (-r..=r).map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp() as f32).collect();
    let sum: f32 = k.iter().sum();
    let k: Vec<f32> = k.iter().map(|v| v / sum).collect();
    let (w, h) = (img.width, img.height);
    let mut tmp = vec![0f32; w * h];
    tmp.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, out) in row.iter_mut().enumerate() {
            *out = (-r..=r).map(|i| k[(i + r) as usize] * img.at(x as isize + i, y as isize)).sum();
        }
    });
    let tmp = Image { width: w, height: h, data: tmp };
    let mut out = vec![0f32; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, o) in row.iter_mut().enumerate() {
            *o = (-r..=r).map(|i| k[(i + r) as usize] * tmp.at(x as isize, y as isize + i)).sum();
        }
    });
    Image { width: w, height: h, data: out }
}

/// Local maxima (7×7) of the saddle response above 5% of the strongest, at most `limit`.
fn saddle_candidates(s: &Image, limit: usize) -> Vec<[f64; 2]> {
    let (w, h) = (s.width, s.height);
    let mut resp = vec![0f32; w * h];
    resp.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        if y < 2 || y + 2 >= h {
            return;
        }
        let y = y as isize;
        for (x, out) in row.iter_mut().enumerate().take(w - 2).skip(2) {
            let x = x as isize;
            let c = s.at(x, y);
            let ixx = s.at(x + 1, y) - 2.0 * c + s.at(x - 1, y);
            let iyy = s.at(x, y + 1) - 2.0 * c + s.at(x, y - 1);
            let ixy = 0.25
                * (s.at(x + 1, y + 1) - s.at(x - 1, y + 1) - s.at(x + 1, y - 1)
                    + s.at(x - 1, y - 1));
            *out = (ixy * ixy - ixx * iyy).max(0.0);
        }
    });
    let max = resp.iter().copied().fold(0f32, f32::max);
    if max <= 0.0 {
        return Vec::new();
    }
    let threshold = 0.05 * max;
    let r = Image { width: w, height: h, data: resp };
    let mut peaks: Vec<(f32, [f64; 2])> = (3..h.saturating_sub(3))
        .into_par_iter()
        .flat_map_iter(|y| {
            let r = &r;
            (3..w.saturating_sub(3)).filter_map(move |x| {
                let v = r.data[y * w + x];
                if v < threshold {
                    return None;
                }
                for dy in -3..=3isize {
                    for dx in -3..=3isize {
                        let o = r.at(x as isize + dx, y as isize + dy);
                        // Ties broken by position so a plateau yields one peak.
                        if o > v || (o == v && (dy, dx) < (0, 0)) {
                            return None;
                        }
                    }
                }
                Some((v, [x as f64, y as f64]))
            })
        })
        .collect();
    peaks.sort_by(|a, b| b.0.total_cmp(&a.0));
    peaks.truncate(limit);
    peaks.into_iter().map(|(_, p)| p).collect()
}

/// The verification of step 2; `None` unless the circle around `p` shows four sectors.
fn verify(s: &Image, p: [f64; 2]) -> Option<Junction> {
    const N: usize = 48;
    let samples: Vec<f64> = (0..N)
        .map(|k| {
            let a = k as f64 / N as f64 * std::f64::consts::TAU;
            s.sample(p[0] + CIRCLE_RADIUS * a.cos(), p[1] + CIRCLE_RADIUS * a.sin())
        })
        .collect();
    let (lo, hi) = samples.iter().fold((f64::MAX, f64::MIN), |(l, h), &v| (l.min(v), h.max(v)));
    if hi - lo < 10.0 {
        return None;
    }
    let mean = 0.5 * (lo + hi);
    let mut crossings = Vec::new();
    for k in 0..N {
        let (a, b) = (samples[k] - mean, samples[(k + 1) % N] - mean);
        if (a < 0.0) != (b < 0.0) {
            let t = a / (a - b);
            crossings.push((k as f64 + t) / N as f64 * std::f64::consts::TAU);
        }
    }
    if crossings.len() != 4 {
        return None;
    }
    // Opposite crossings belong to the same edge line.
    let dir = |a: f64, b: f64| {
        let (x, y) = (a.cos() - (b).cos(), a.sin() - (b).sin());
        let n = x.hypot(y);
        [x / n, y / n]
    };
    let e1 = dir(crossings[0], crossings[2]);
    let e2 = dir(crossings[1], crossings[3]);
    // Both edges must really cross (not two edges of one L-corner seen twice).
    if (e1[0] * e2[0] + e1[1] * e2[1]).abs() > 0.95 {
        return None;
    }
    Some(Junction { p, edges: [e1, e2] })
}

/// Drops junctions closer than 3 px to a stronger (earlier) one.
fn dedup(junctions: Vec<Junction>) -> Vec<Junction> {
    let mut kept: Vec<Junction> = Vec::with_capacity(junctions.len());
    for j in junctions {
        if kept.iter().all(|k| (k.p[0] - j.p[0]).hypot(k.p[1] - j.p[1]) > 3.0) {
            kept.push(j);
        }
    }
    kept
}

/// The nearest junction from `from` whose direction is within the tolerance of `dir`.
fn neighbour(junctions: &[Junction], from: usize, dir: [f64; 2]) -> Option<usize> {
    let p = junctions[from].p;
    let cos_tol = NEIGHBOUR_TOLERANCE.cos();
    junctions
        .iter()
        .enumerate()
        .filter(|&(k, _)| k != from)
        .filter_map(|(k, j)| {
            let v = [j.p[0] - p[0], j.p[1] - p[1]];
            let d = v[0].hypot(v[1]);
            let cos = (v[0] * dir[0] + v[1] * dir[1]) / d;
            // The neighbour's own edges must contain the way back.
            let back = j.edges.iter().any(|e| (e[0] * v[0] + e[1] * v[1]).abs() / d > cos_tol);
            (cos > cos_tol && back).then_some((k, d))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(k, _)| k)
}

/// Indexes the junctions by a breadth-first walk from the most central one, then puts the
/// indices in the board's orientation (module docs, step 4).
fn order(junctions: &[Junction], cols: usize, rows: usize) -> Result<Vec<[f64; 2]>, DetectError> {
    let n = junctions.len() as f64;
    let centre = junctions.iter().fold([0.0, 0.0], |a, j| [a[0] + j.p[0] / n, a[1] + j.p[1] / n]);
    let seed = (0..junctions.len())
        .min_by(|&a, &b| {
            let d = |j: &Junction| (j.p[0] - centre[0]).hypot(j.p[1] - centre[1]);
            d(&junctions[a]).total_cmp(&d(&junctions[b]))
        })
        .expect("at least one junction");
    let mut index: HashMap<(i64, i64), usize> = HashMap::new();
    let mut seen: HashMap<usize, (i64, i64)> = HashMap::new();
    let mut queue = VecDeque::new();
    let [a0, b0] = junctions[seed].edges;
    index.insert((0, 0), seed);
    seen.insert(seed, (0, 0));
    queue.push_back((seed, a0, b0));
    while let Some((k, a, b)) = queue.pop_front() {
        let (i, j) = seen[&k];
        for (di, dj, dir) in [(1, 0, a), (-1, 0, neg(a)), (0, 1, b), (0, -1, neg(b))] {
            let Some(q) = neighbour(junctions, k, dir) else { continue };
            let key = (i + di, j + dj);
            match (seen.get(&q), index.get(&key)) {
                (Some(&have), _) if have == key => continue,
                (Some(&have), _) => {
                    return Err(DetectError::Inconsistent(format!(
                        "a corner reached as ({}, {}) and as ({}, {})",
                        have.0, have.1, key.0, key.1
                    )));
                }
                (None, Some(_)) => continue,
                (None, None) => {}
            }
            let p = junctions[q].p;
            let pk = junctions[k].p;
            let step = unit([p[0] - pk[0], p[1] - pk[1]]);
            let step = if di + dj < 0 { neg(step) } else { step };
            // Carry the axes over: the step itself, and the neighbour's edge closest to the
            // other axis (sign matched).
            let (na, nb) = if di != 0 {
                (step, aligned(&junctions[q].edges, b))
            } else {
                (aligned(&junctions[q].edges, a), step)
            };
            index.insert(key, q);
            seen.insert(q, key);
            queue.push_back((q, na, nb));
        }
    }
    let (imin, imax) =
        index.keys().fold((i64::MAX, i64::MIN), |(l, h), k| (l.min(k.0), h.max(k.0)));
    let (jmin, jmax) =
        index.keys().fold((i64::MAX, i64::MIN), |(l, h), k| (l.min(k.1), h.max(k.1)));
    let (si, sj) = ((imax - imin + 1) as usize, (jmax - jmin + 1) as usize);
    let fits = (si, sj) == (cols, rows) || (si, sj) == (rows, cols);
    if !fits || index.len() != cols * rows {
        return Err(DetectError::Partial { found_cols: si, found_rows: sj, cols, rows });
    }
    let at = |i: usize, j: usize| junctions[index[&(i as i64 + imin, j as i64 + jmin)]].p;
    orient(&at, si, sj, cols, rows, junctions)
}

/// Orders the points of a `cols × rows` grid that carry no edge directions of their own (the
/// centres of a circle grid): each point's two grid directions are those of its nearest
/// neighbour and of the most perpendicular of the next three, then the walk of step 4.
pub(crate) fn order_grid(
    points: &[[f64; 2]],
    cols: usize,
    rows: usize,
) -> Result<Vec<[f64; 2]>, DetectError> {
    let junctions: Vec<Junction> = points
        .iter()
        .map(|&p| {
            let mut near: Vec<(f64, [f64; 2])> = points
                .iter()
                .map(|&q| sub(q, p))
                .filter(|v| norm(*v) > 0.0)
                .map(|v| (norm(v), unit(v)))
                .collect();
            near.sort_by(|a, b| a.0.total_cmp(&b.0));
            let e1 = near.first().map_or([1.0, 0.0], |n| n.1);
            let across = |e: &[f64; 2]| (e[0] * e1[0] + e[1] * e1[1]).abs();
            let e2 = near
                .iter()
                .skip(1)
                .take(3)
                .min_by(|a, b| across(&a.1).total_cmp(&across(&b.1)))
                .map_or([-e1[1], e1[0]], |n| n.1);
            Junction { p, edges: [e1, e2] }
        })
        .collect();
    order(&junctions, cols, rows)
}

/// Picks the index map of step 4 and returns the corners row-major in board order.
fn orient(
    at: &dyn Fn(usize, usize) -> [f64; 2],
    si: usize,
    sj: usize,
    cols: usize,
    rows: usize,
    _junctions: &[Junction],
) -> Result<Vec<[f64; 2]>, DetectError> {
    // The eight symmetries of the index square: (transpose, flip i, flip j).
    let mut best: Option<(f64, Vec<[f64; 2]>)> = None;
    for t in [false, true] {
        let (ci, cj) = if t { (sj, si) } else { (si, sj) };
        if (ci, cj) != (cols, rows) {
            continue;
        }
        for fi in [false, true] {
            for fj in [false, true] {
                let map = |i: usize, j: usize| {
                    let (i, j) =
                        (if fi { cols - 1 - i } else { i }, if fj { rows - 1 - j } else { j });
                    if t { at(j, i) } else { at(i, j) }
                };
                let grid: Vec<[f64; 2]> = (0..rows)
                    .flat_map(|j| (0..cols).map(move |i| (i, j)))
                    .map(|(i, j)| map(i, j))
                    .collect();
                let x = sub(grid[cols - 1], grid[0]);
                let y = sub(grid[(rows - 1) * cols], grid[0]);
                if x[0] * y[1] - x[1] * y[0] <= 0.0 {
                    continue;
                }
                let score = x[0] / x[0].hypot(x[1]);
                if best.as_ref().is_none_or(|b| score > b.0) {
                    best = Some((score, grid));
                }
            }
        }
    }
    best.map(|b| b.1).ok_or_else(|| DetectError::Inconsistent("no right-handed ordering".into()))
}

/// Median distance between neighbouring corners, pixels.
fn grid_spacing(grid: &[[f64; 2]], cols: usize, rows: usize) -> f64 {
    let mut d: Vec<f64> = Vec::new();
    for j in 0..rows {
        for i in 0..cols {
            let p = grid[j * cols + i];
            if i + 1 < cols {
                d.push(norm(sub(grid[j * cols + i + 1], p)));
            }
            if j + 1 < rows {
                d.push(norm(sub(grid[(j + 1) * cols + i], p)));
            }
        }
    }
    d.sort_by(f64::total_cmp);
    d.get(d.len() / 2).copied().unwrap_or(10.0)
}

/// Sub-pixel refinement (module docs, step 3) of a corner near `p` on a board whose corners
/// are about `spacing` pixels apart.
pub fn refine(img: &Image, p: [f64; 2], spacing: f64) -> [f64; 2] {
    let half = (0.3 * spacing).clamp(3.0, 12.0);
    let r = half.ceil() as isize;
    let sigma = 0.6 * half;
    let gradient_sigma = (spacing / 8.0).clamp(1.0, GRADIENT_SIGMA);
    let mut q = p;
    for _ in 0..30 {
        // The window is resampled on offsets that are whole pixels from `q` itself, so the
        // samples lie symmetrically about every edge through `q` (integer pixel positions
        // would bias the estimate towards the pixel grid).
        let (mut g11, mut g12, mut g22, mut b1, mut b2) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for dy in -r..=r {
            for dx in -r..=r {
                let (ox, oy) = (dx as f64, dy as f64);
                let d2 = ox * ox + oy * oy;
                if d2 > half * half {
                    continue;
                }
                let [gx, gy] = img.gradient(q[0] + ox, q[1] + oy, gradient_sigma);
                let mag = gx.hypot(gy);
                if mag <= 0.0 {
                    continue;
                }
                let w = (-d2 / (2.0 * sigma * sigma)).exp() / mag;
                let (a, b, c) = (w * gx * gx, w * gx * gy, w * gy * gy);
                g11 += a;
                g12 += b;
                g22 += c;
                b1 += a * ox + b * oy;
                b2 += b * ox + c * oy;
            }
        }
        let det = g11 * g22 - g12 * g12;
        if det.abs() < 1e-12 {
            break;
        }
        let step = [(g22 * b1 - g12 * b2) / det, (g11 * b2 - g12 * b1) / det];
        let next = [q[0] + step[0], q[1] + step[1]];
        if norm(sub(next, p)) > half {
            // Wandered off: keep the unrefined position.
            return p;
        }
        q = next;
        if norm(step) < 1e-5 {
            break;
        }
    }
    q
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn norm(a: [f64; 2]) -> f64 {
    a[0].hypot(a[1])
}

fn neg(a: [f64; 2]) -> [f64; 2] {
    [-a[0], -a[1]]
}

fn unit(a: [f64; 2]) -> [f64; 2] {
    let n = norm(a);
    [a[0] / n, a[1] / n]
}

/// The edge of `edges` most parallel to `to`, with the sign of `to`.
fn aligned(edges: &[[f64; 2]; 2], to: [f64; 2]) -> [f64; 2] {
    let dot = |e: &[f64; 2]| e[0] * to[0] + e[1] * to[1];
    let e = if dot(&edges[0]).abs() >= dot(&edges[1]).abs() { edges[0] } else { edges[1] };
    if dot(&e) < 0.0 { neg(e) } else { e }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 61 × 61 image of an X-junction at `(x0, y0)`, its edges rotated by `angle`, each pixel
    /// the mean over its area (exact for axis-aligned edges, else 128 × 128 sub-samples).
    fn junction(x0: f64, y0: f64, angle: f64) -> Image {
        let (w, h) = (61, 61);
        let (bright, dark) = (200.0, 30.0);
        let (c, s) = (angle.cos(), angle.sin());
        let mut data = vec![0f32; w * h];
        for y in 0..h {
            for x in 0..w {
                let v = if angle == 0.0 {
                    // Shares of the pixel right of and below the edges.
                    let fx = (x as f64 + 0.5 - x0).clamp(0.0, 1.0);
                    let fy = (y as f64 + 0.5 - y0).clamp(0.0, 1.0);
                    let lit = fx * fy + (1.0 - fx) * (1.0 - fy);
                    dark + (bright - dark) * lit
                } else {
                    let n = 128;
                    let mut sum = 0.0;
                    for a in 0..n {
                        for b in 0..n {
                            let px = x as f64 - 0.5 + (b as f64 + 0.5) / n as f64 - x0;
                            let py = y as f64 - 0.5 + (a as f64 + 0.5) / n as f64 - y0;
                            let (u, v) = (c * px + s * py, -s * px + c * py);
                            sum += if (u > 0.0) == (v > 0.0) { bright } else { dark };
                        }
                    }
                    sum / (n * n) as f64
                };
                data[y * w + x] = v as f32;
            }
        }
        Image { width: w, height: h, data }
    }

    /// Anti-aliased X-junctions at sub-pixel positions are refined onto them within 0.01 px,
    /// whatever their position in the pixel and their rotation.
    #[test]
    fn refine_finds_a_subpixel_junction() {
        for angle in [0.0, 0.3, 0.7] {
            for (x0, y0) in [(30.37, 29.81), (30.25, 30.1), (29.9, 30.45), (30.5, 30.0)] {
                let img = junction(x0, y0, angle);
                for spacing in [30.0, 60.0] {
                    let q = refine(&img, [30.0, 30.0], spacing);
                    let e = (q[0] - x0).hypot(q[1] - y0);
                    assert!(e < 0.01, "angle {angle}, ({x0}, {y0}), spacing {spacing}: {q:?}");
                }
            }
        }
    }
}

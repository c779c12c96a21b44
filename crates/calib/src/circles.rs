//! Symmetric circle-grid detection (dark circles on a light board).
//!
//! 1. **Segmentation.** A pixel is dark when it is below the mean of its neighbourhood (a box
//!    of a few circle spacings, so vignetting and uneven light cancel) by a share of the local
//!    contrast; 4-connected dark regions are candidate circles.
//! 2. **Shape test.** A circle seen by a camera is an ellipse: the region's area must match the
//!    area `π·√(λ₁λ₂)·4` of the ellipse of its second moments, and its axes must not be too
//!    unequal (boards tilted more than about 70° are refused).
//! 3. **Centre.** The darkness-weighted centroid over the region grown by two pixels (weights
//!    `max(0, white − I)`, white being the local level around the circle): with pixel-area
//!    integration this is the centroid of the ellipse's area, free of the threshold. (The
//!    centre of the imaged ellipse is not exactly the image of the circle's centre under
//!    perspective; for circles a few percent of the distance wide the difference is below
//!    0.01 px.)
//! 4. **Ordering** as for checkerboard corners: each centre's two grid directions are those
//!    of its nearest neighbour and of the most perpendicular of the next three, and the grid
//!    is indexed by the same walk ([`crate::detect`]); corner (0, 0) is the one from which
//!    the board's x axis points most to the right of the image.

use crate::detect::{DetectError, Image, order_grid};

/// Smallest circle area, pixels.
const MIN_AREA: usize = 12;
/// Largest ratio of ellipse axes accepted.
const MAX_ELONGATION: f64 = 3.0;

/// Detects the `cols × rows` circle centres of a symmetric circle grid; returns them
/// row-major (`j · cols + i` is circle `(i, j)`), in pixel-centre coordinates.
pub fn detect_circles(img: &Image, cols: usize, rows: usize) -> Result<Vec<[f64; 2]>, DetectError> {
    let wanted = cols * rows;
    let (w, h) = (img.width, img.height);
    // The neighbourhood for the local mean: a 16th of the smaller side, at least 15 px.
    let half = (w.min(h) / 16).max(7);
    let mean = box_mean(img, half);
    let dark: Vec<bool> = (0..w * h).map(|i| img.data[i] < 0.8 * mean[i]).collect();
    let regions = components(&dark, w, h);
    let mut centres: Vec<[f64; 2]> = regions
        .iter()
        .filter(|r| r.len() >= MIN_AREA && r.len() < w * h / 20)
        .filter(|r| elliptical(r, w))
        .filter_map(|r| centroid(img, &mean, r, w, h))
        .collect();
    // Of a grid, every circle has a neighbour about as far as the median nearest neighbour.
    if centres.len() < wanted {
        return Err(DetectError::NoBoard { found: centres.len(), wanted });
    }
    let nearest: Vec<f64> = centres.iter().map(|c| nearest_distance(&centres, c)).collect();
    let mut sorted = nearest.clone();
    sorted.sort_by(f64::total_cmp);
    let typical = sorted[sorted.len() / 2];
    centres = centres
        .into_iter()
        .zip(&nearest)
        .filter(|(_, d)| (0.5 * typical..2.0 * typical).contains(*d))
        .map(|(c, _)| c)
        .collect();
    if centres.len() < wanted {
        return Err(DetectError::NoBoard { found: centres.len(), wanted });
    }
    order_grid(&centres, cols, rows)
}

/// Mean over the `(2·half + 1)²` box around every pixel (clamped at the borders), by an
/// integral image.
fn box_mean(img: &Image, half: usize) -> Vec<f32> {
    let (w, h) = (img.width, img.height);
    let mut sat = vec![0f64; (w + 1) * (h + 1)];
    for y in 0..h {
        let mut row = 0.0;
        for x in 0..w {
            row += f64::from(img.data[y * w + x]);
            sat[(y + 1) * (w + 1) + x + 1] = sat[y * (w + 1) + x + 1] + row;
        }
    }
    let mut out = vec![0f32; w * h];
    for y in 0..h {
        let (y0, y1) = (y.saturating_sub(half), (y + half + 1).min(h));
        for x in 0..w {
            let (x0, x1) = (x.saturating_sub(half), (x + half + 1).min(w));
            let s = sat[y1 * (w + 1) + x1] - sat[y0 * (w + 1) + x1] - sat[y1 * (w + 1) + x0]
                + sat[y0 * (w + 1) + x0];
            out[y * w + x] = (s / ((x1 - x0) * (y1 - y0)) as f64) as f32;
        }
    }
    out
}

/// 4-connected regions of `mask`, each as its pixel indices.
fn components(mask: &[bool], w: usize, h: usize) -> Vec<Vec<usize>> {
    let mut seen = vec![false; mask.len()];
    let mut out = Vec::new();
    for start in 0..mask.len() {
        if !mask[start] || seen[start] {
            continue;
        }
        seen[start] = true;
        let mut region = vec![start];
        let mut k = 0;
        while k < region.len() {
            let i = region[k];
            k += 1;
            let (x, y) = (i % w, i / w);
            let mut visit = |j: usize| {
                if mask[j] && !seen[j] {
                    seen[j] = true;
                    region.push(j);
                }
            };
            if x > 0 {
                visit(i - 1);
            }
            if x + 1 < w {
                visit(i + 1);
            }
            if y > 0 {
                visit(i - w);
            }
            if y + 1 < h {
                visit(i + w);
            }
        }
        out.push(region);
    }
    out
}

/// Whether a region is filled like the ellipse of its second moments and not too elongated.
fn elliptical(region: &[usize], w: usize) -> bool {
    let n = region.len() as f64;
    let (mx, my) = region
        .iter()
        .fold((0.0, 0.0), |a, &i| (a.0 + (i % w) as f64 / n, a.1 + (i / w) as f64 / n));
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for &i in region {
        let (dx, dy) = ((i % w) as f64 - mx, (i / w) as f64 - my);
        sxx += dx * dx / n;
        sxy += dx * dy / n;
        syy += dy * dy / n;
    }
    // Eigenvalues of the covariance: a filled ellipse of semi-axes a, b has a²/4, b²/4.
    let tr = sxx + syy;
    let det = sxx * syy - sxy * sxy;
    let disc = (tr * tr / 4.0 - det).max(0.0).sqrt();
    let (l1, l2) = (tr / 2.0 + disc, tr / 2.0 - disc);
    if l2 <= 0.0 {
        return false;
    }
    let area = std::f64::consts::PI * 4.0 * (l1 * l2).sqrt();
    let fill = n / area;
    (0.8..1.25).contains(&fill) && (l1 / l2).sqrt() < MAX_ELONGATION
}

/// The darkness-weighted centroid of a region grown by two pixels (module docs, step 3).
fn centroid(img: &Image, mean: &[f32], region: &[usize], w: usize, h: usize) -> Option<[f64; 2]> {
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
    for &i in region {
        let (x, y) = (i % w, i / w);
        (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
    }
    // Touching the border: the circle is cut, its centroid would be biased.
    if x0 < 3 || y0 < 3 || x1 + 3 >= w || y1 + 3 >= h {
        return None;
    }
    let mut inside = vec![false; (x1 - x0 + 5) * (y1 - y0 + 5)];
    let bw = x1 - x0 + 5;
    for &i in region {
        let (x, y) = (i % w - x0 + 2, i / w - y0 + 2);
        for dy in 0..5 {
            for dx in 0..5 {
                if (dx as i32 - 2).abs() + (dy as i32 - 2).abs() <= 2 {
                    inside[(y + dy - 2) * bw + x + dx - 2] = true;
                }
            }
        }
    }
    // The white level: the local mean is pulled down by the dark circles; the brightest
    // samples of the ring just outside the grown region stand for the board around it.
    let mut ring = Vec::new();
    for y in y0.saturating_sub(4)..=(y1 + 4).min(h - 1) {
        for x in x0.saturating_sub(4)..=(x1 + 4).min(w - 1) {
            let (bx, by) = (x as isize - x0 as isize + 2, y as isize - y0 as isize + 2);
            let grown = bx >= 0
                && by >= 0
                && (bx as usize) < bw
                && (by as usize) < y1 - y0 + 5
                && inside[by as usize * bw + bx as usize];
            if !grown {
                ring.push(img.data[y * w + x]);
            }
        }
    }
    ring.sort_by(f32::total_cmp);
    let white = f64::from(*ring.get(ring.len() / 2)?).max(f64::from(mean[region[0]]));
    let (mut sx, mut sy, mut sw) = (0.0, 0.0, 0.0);
    for by in 0..y1 - y0 + 5 {
        for bx in 0..bw {
            if !inside[by * bw + bx] {
                continue;
            }
            let (x, y) = (x0 + bx - 2, y0 + by - 2);
            let d = (white - f64::from(img.data[y * w + x])).max(0.0);
            sx += d * x as f64;
            sy += d * y as f64;
            sw += d;
        }
    }
    (sw > 0.0).then(|| [sx / sw, sy / sw])
}

fn nearest_distance(all: &[[f64; 2]], c: &[f64; 2]) -> f64 {
    all.iter()
        .map(|o| (o[0] - c[0]).hypot(o[1] - c[1]))
        .filter(|&d| d > 0.0)
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A grid of dark circles seen through an affine map (tilt and rotation), rendered with
    /// pixel-area integration (16 × 16 sub-samples) and vignetting: every centre is found,
    /// in board order, within 0.05 px of its true image (the worst measured is 0.035 px, part
    /// of it the sub-sample grid of the render itself).
    #[test]
    fn finds_a_tilted_circle_grid_in_order() {
        let (w, h) = (400, 320);
        let (cols, rows, spacing, radius) = (7usize, 5usize, 40.0, 12.0);
        // Board (mm-like units) → image: rotation by 0.2 rad, x foreshortened by 0.8.
        let (c, s) = (0.2f64.cos(), 0.2f64.sin());
        let a = [[0.8 * c, -s], [0.8 * s, c]];
        let origin = [90.0, 70.0];
        let to_image = |b: [f64; 2]| {
            [
                origin[0] + a[0][0] * b[0] + a[0][1] * b[1],
                origin[1] + a[1][0] * b[0] + a[1][1] * b[1],
            ]
        };
        let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
        let to_board = |p: [f64; 2]| {
            let (x, y) = (p[0] - origin[0], p[1] - origin[1]);
            [(a[1][1] * x - a[0][1] * y) / det, (-a[1][0] * x + a[0][0] * y) / det]
        };
        let mut data = vec![0f32; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut sum = 0.0;
                for sy in 0..16 {
                    for sx in 0..16 {
                        let p = [
                            x as f64 - 0.5 + (sx as f64 + 0.5) / 16.0,
                            y as f64 - 0.5 + (sy as f64 + 0.5) / 16.0,
                        ];
                        let b = to_board(p);
                        let (i, j) = ((b[0] / spacing).round(), (b[1] / spacing).round());
                        let inside = (0.0..cols as f64).contains(&i)
                            && (0.0..rows as f64).contains(&j)
                            && (b[0] - i * spacing).hypot(b[1] - j * spacing) < radius;
                        sum += if inside { 25.0 } else { 210.0 };
                    }
                }
                let r2 = ((x as f64 - 200.0).powi(2) + (y as f64 - 160.0).powi(2)) / 65600.0;
                data[y * w + x] = (sum / 256.0 * (1.0 - 0.3 * r2)) as f32;
            }
        }
        let img = Image { width: w, height: h, data };
        let found = detect_circles(&img, cols, rows).unwrap();
        let truth: Vec<[f64; 2]> = (0..rows)
            .flat_map(|j| (0..cols).map(move |i| [i as f64 * spacing, j as f64 * spacing]))
            .map(to_image)
            .collect();
        for (k, (f, t)) in found.iter().zip(&truth).enumerate() {
            let e = (f[0] - t[0]).hypot(f[1] - t[1]);
            assert!(e < 0.05, "circle {k}: {f:?} against {t:?}");
        }
    }

    /// An image without circles is refused with the count found.
    #[test]
    fn no_circles_is_no_board() {
        let img = Image { width: 100, height: 80, data: vec![128.0; 8000] };
        assert!(matches!(detect_circles(&img, 4, 3), Err(DetectError::NoBoard { .. })));
    }
}

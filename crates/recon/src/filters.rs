//! Noise removal: Gaussian, median and bilateral filters, mask-aware.
//!
//! * On **phase** the filters act on `sin ψ` and `cos ψ` and the result is `atan2` of the
//!   filtered pair, so they never average across a 2π jump. For an absolute (unwrapped) phase
//!   `Φ` the filtered angle is re-attached to the original orders:
//!   `Φ' = Φ + W(atan2(S̃, C̃) − Φ)`, `W` the wrap to `[−π, π]`.
//! * On **heights** they act on the values directly.
//!
//! Masked (or NaN) pixels neither contribute nor receive values (they stay NaN): the Gaussian
//! is a normalised convolution (`Σ w v / Σ w` over valid neighbours), the median takes the
//! valid neighbours only, the bilateral weighs valid neighbours by distance and by value
//! difference (for phase: by the wrapped difference).

use rayon::prelude::*;

use crate::spatial::wrapped_diff;

/// A noise filter and its parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Filter {
    /// Gaussian of standard deviation `sigma` pixels (truncated at 3σ).
    Gaussian {
        /// Standard deviation, pixels.
        sigma: f32,
    },
    /// Median over a `(2r+1)²` window.
    Median {
        /// Half width `r`, pixels.
        radius: usize,
    },
    /// Bilateral: spatial σ in pixels, range σ in value units (rad for phase, mm for height).
    Bilateral {
        /// Spatial standard deviation, pixels.
        sigma_space: f32,
        /// Range standard deviation, value units.
        sigma_range: f32,
    },
}

impl std::str::FromStr for Filter {
    type Err = String;
    /// `gaussian:SIGMA`, `median:RADIUS`, `bilateral:SIGMA_SPACE:SIGMA_RANGE`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let parts: Vec<&str> = s.split(':').collect();
        let num = |i: usize| -> Result<f32, String> {
            parts
                .get(i)
                .ok_or_else(|| format!("filter '{s}' needs a parameter"))?
                .parse::<f32>()
                .ok()
                .filter(|v| v.is_finite() && *v > 0.0)
                .ok_or_else(|| format!("filter '{s}': parameters must be positive numbers"))
        };
        let f = match parts[0] {
            "gaussian" => Filter::Gaussian { sigma: num(1)? },
            "median" => Filter::Median { radius: num(1)?.round().max(1.0) as usize },
            "bilateral" => Filter::Bilateral { sigma_space: num(1)?, sigma_range: num(2)? },
            other => {
                return Err(format!(
                    "filter must be gaussian:SIGMA, median:RADIUS or bilateral:SIGMA_S:SIGMA_R, not '{other}'"
                ));
            }
        };
        if let Filter::Gaussian { sigma } | Filter::Bilateral { sigma_space: sigma, .. } = f
            && sigma > 50.0
        {
            return Err(format!("filter '{s}': spatial sigma {sigma} > 50 pixels"));
        }
        if let Filter::Median { radius } = f
            && radius > 15
        {
            return Err(format!("filter '{s}': median radius {radius} > 15 pixels"));
        }
        Ok(f)
    }
}

fn gaussian_kernel(sigma: f32) -> Vec<f32> {
    let r = (3.0 * sigma).ceil().max(1.0) as isize;
    (-r..=r).map(|i| (-(i * i) as f32 / (2.0 * sigma * sigma)).exp()).collect()
}

/// One pass of a separable correlation with the (odd-length, centred) kernel `k`:
/// `dst(x) = Σ_d k(d) src(x + d)` along rows (`horizontal`) or columns, zero outside.
fn sep_pass(src: &[f32], w: usize, h: usize, k: &[f32], horizontal: bool) -> Vec<f32> {
    let r = (k.len() / 2) as isize;
    let mut dst = vec![0f32; w * h];
    dst.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, o) in row.iter_mut().enumerate() {
            let mut s = 0f32;
            for (i, &kv) in k.iter().enumerate() {
                let d = i as isize - r;
                let (xx, yy) = if horizontal {
                    (x as isize + d, y as isize)
                } else {
                    (x as isize, y as isize + d)
                };
                if xx >= 0 && yy >= 0 && (xx as usize) < w && (yy as usize) < h {
                    s += kv * src[yy as usize * w + xx as usize];
                }
            }
            *o = s;
        }
    });
    dst
}

/// Normalised separable convolution of several channels sharing one validity map.
fn gaussian_channels(ch: &mut [Vec<f32>], valid: &[bool], w: usize, h: usize, sigma: f32) {
    let k = gaussian_kernel(sigma);
    let nc = ch.len();
    // Horizontal pass on (w·v, w) then vertical, channels + weight together.
    let mut planes: Vec<Vec<f32>> = ch
        .iter()
        .map(|c| c.iter().zip(valid).map(|(&v, &ok)| if ok { v } else { 0.0 }).collect())
        .collect();
    planes.push(valid.iter().map(|&ok| if ok { 1.0 } else { 0.0 }).collect());
    for p in planes.iter_mut() {
        let t = sep_pass(p, w, h, &k, true);
        *p = sep_pass(&t, w, h, &k, false);
    }
    let wsum = planes.pop().expect("weight plane");
    for (c, plane) in ch.iter_mut().zip(planes).take(nc) {
        for i in 0..w * h {
            c[i] = if valid[i] && wsum[i] > 0.0 { plane[i] / wsum[i] } else { f32::NAN };
        }
    }
}

fn median_of(v: &mut [f32]) -> f32 {
    let mid = v.len() / 2;
    let m = *v.select_nth_unstable_by(mid, |a, b| a.total_cmp(b)).1;
    if v.len().is_multiple_of(2) {
        let lo = v[..mid].iter().copied().fold(f32::MIN, f32::max);
        0.5 * (lo + m)
    } else {
        m
    }
}

/// Differences of phase are wrapped to `(−π, π]`; differences of values are plain.
fn delta(phase: bool, x: f32) -> f32 {
    if phase { wrapped_diff(x) } else { x }
}

/// A weighted mean of differences: of their angles (`sin`/`cos` sums) for phase, plain for
/// values.
struct Mean {
    phase: bool,
    a: f32,
    b: f32,
}

impl Mean {
    fn new(phase: bool) -> Self {
        Self { phase, a: 0.0, b: 0.0 }
    }

    fn add(&mut self, weight: f32, d: f32) {
        if self.phase {
            let (s, c) = d.sin_cos();
            self.a += weight * s;
            self.b += weight * c;
        } else {
            self.a += weight * d;
            self.b += weight;
        }
    }

    fn get(&self) -> f32 {
        if self.phase { self.a.atan2(self.b) } else { self.a / self.b }
    }
}

/// The local slope (fringe carrier, for phase) of a map and its steps.
struct Carrier {
    /// Phase gradient along x and y, rad per pixel (0 where unknown).
    gx: Vec<f32>,
    gy: Vec<f32>,
    /// Pixels next to a step: a neighbour difference that departs from the local ones by
    /// more than `step` (a depth edge: the phase jumps by something other than the carrier).
    at_step: Vec<bool>,
    /// The step threshold: six robust standard deviations of the neighbour differences about
    /// their local median (for phase within 0.15–1.5 rad).
    step: f32,
}

/// Analyses the carrier: wrapped neighbour differences `d` along each axis, each compared with
/// the median of the five around it (which follows the carrier and the surface's curvature);
/// differences far from it are steps, and the gradient is the Gaussian (`sigma`) mean of the
/// others over valid pixels (so it is unbiased where a window is cut, and not dragged by a
/// step).
fn carrier(
    phase: &[f32],
    valid: &[bool],
    w: usize,
    h: usize,
    sigma: f32,
    wrapped: bool,
) -> Carrier {
    // Forward differences along one axis (NaN where either end is invalid).
    let diffs = |along_x: bool| -> Vec<f32> {
        (0..w * h)
            .into_par_iter()
            .map(|i| {
                let (x, y) = (i % w, i / w);
                let j =
                    if along_x { (x + 1 < w).then(|| i + 1) } else { (y + 1 < h).then(|| i + w) };
                match j {
                    Some(j) if valid[i] && valid[j] => delta(wrapped, phase[j] - phase[i]),
                    _ => f32::NAN,
                }
            })
            .collect()
    };
    let (dx, dy) = (diffs(true), diffs(false));
    // Departure of each difference from the median of the five around it on its axis.
    let departure = |d: &[f32], along_x: bool| -> Vec<f32> {
        (0..w * h)
            .into_par_iter()
            .map(|i| {
                if !d[i].is_finite() {
                    return f32::NAN;
                }
                let (x, y) = ((i % w) as isize, (i / w) as isize);
                let mut around = [0f32; 5];
                let mut n = 0;
                for o in -2..=2isize {
                    let (xx, yy) = if along_x { (x + o, y) } else { (x, y + o) };
                    if xx >= 0 && yy >= 0 && (xx as usize) < w && (yy as usize) < h {
                        let v = d[yy as usize * w + xx as usize];
                        if v.is_finite() {
                            around[n] = v;
                            n += 1;
                        }
                    }
                }
                (d[i] - median_of(&mut around[..n])).abs()
            })
            .collect()
    };
    let (ex, ey) = (departure(&dx, true), departure(&dy, false));
    let mut sample: Vec<f32> =
        ex.iter().chain(&ey).copied().filter(|v| v.is_finite()).step_by(7).collect();
    let step = match (sample.is_empty(), wrapped) {
        (true, true) => 1.5,
        (true, false) => f32::INFINITY,
        (false, true) => (6.0 * 1.4826 * median_of(&mut sample)).clamp(0.15, 1.5),
        // Values: a noiseless map has no noise scale; the floor is the rounding of its values
        // (so rounding is not taken for steps, while any real step still is).
        (false, false) => {
            let top = (0..w * h).filter(|&i| valid[i]).map(|i| phase[i].abs()).fold(0f32, f32::max);
            (6.0 * 1.4826 * median_of(&mut sample)).max(64.0 * f32::EPSILON * top)
        }
    };
    let mut at_step = vec![false; w * h];
    for i in 0..w * h {
        if ex[i] > step {
            at_step[i] = true;
            at_step[i + 1] = true;
        }
        if ey[i] > step {
            at_step[i] = true;
            at_step[i + w] = true;
        }
    }
    // Per pixel the mean of its backward and forward differences that are not steps.
    let smooth = |d: &[f32], e: &[f32], along_x: bool| -> Vec<f32> {
        let step_of = if along_x { 1 } else { w };
        let mut v = vec![0f32; w * h];
        let mut ok = vec![false; w * h];
        for i in 0..w * h {
            let (x, y) = (i % w, i / w);
            let back = if along_x { x > 0 } else { y > 0 };
            let (mut s, mut n) = (0f32, 0u32);
            for k in [Some(i), back.then(|| i - step_of)].into_iter().flatten() {
                if d[k].is_finite() && e[k] <= step {
                    s += d[k];
                    n += 1;
                }
            }
            if n > 0 {
                v[i] = s / n as f32;
                ok[i] = true;
            }
        }
        let mut ch = vec![v];
        gaussian_channels(&mut ch, &ok, w, h, sigma);
        ch.pop()
            .expect("one channel")
            .into_iter()
            .map(|g| if g.is_finite() { g } else { 0.0 })
            .collect()
    };
    Carrier { gx: smooth(&dx, &ex, true), gy: smooth(&dy, &ey, false), at_step, step }
}

/// Filters a phase map (wrapped, or absolute with `absolute = true`) through `sin`/`cos`.
///
/// The fringe carrier makes the phase slope steeply (a fraction of a radian per pixel), so
/// each filter works on the phase relative to the local plane through the centre pixel (slope
/// from [`carrier`]) wherever that matters, and none of them mixes the two sides of a step (a
/// depth edge, where the phase jumps by something other than the carrier): the Gaussian is
/// separable on whole windows without a step (symmetric, so a linear phase averages without
/// bias) and is redone on the detrended angles, leaving out neighbours across a step, where the
/// mask or the image edge cuts the window (a plain average of `sin`/`cos` there drags the phase
/// towards the side that remains) or a step lies in it; the median (of the same neighbours) and the
/// bilateral compare neighbours with that plane (the median of the detrended angle
/// differences to the centre: a median of `sin` and `cos` separately is biased wherever the
/// window's angles pass an extremum of either; the bilateral's range weight then sees surface
/// steps, not the carrier). What no fixed-size filter removes is the bias of strong curvature
/// (the phase crowding towards a sphere's limb): there the bilateral's range weight helps most.
pub fn filter_phase(
    phase: &[f32],
    w: usize,
    h: usize,
    mask: Option<&[bool]>,
    filter: Filter,
    absolute: bool,
) -> Vec<f32> {
    let valid: Vec<bool> =
        (0..w * h).map(|i| phase[i].is_finite() && mask.is_none_or(|m| m[i])).collect();
    let angle = filter_core(phase, &valid, w, h, filter, true);
    angle
        .iter()
        .zip(phase)
        .zip(&valid)
        .map(|((&a, &p), &ok)| {
            if !ok || !a.is_finite() {
                f32::NAN
            } else if absolute {
                p + wrapped_diff(a - p)
            } else {
                wrapped_diff(a)
            }
        })
        .collect()
}

/// Filters an image of values (heights, or any smooth map), like [`filter_phase`] but on the
/// values themselves: relative to the local plane, and never across a step (a depth edge).
/// NaN or `mask == false` pixels are excluded and come out NaN.
pub fn filter_values(
    values: &[f32],
    w: usize,
    h: usize,
    mask: Option<&[bool]>,
    filter: Filter,
) -> Vec<f32> {
    let valid: Vec<bool> =
        (0..w * h).map(|i| values[i].is_finite() && mask.is_none_or(|m| m[i])).collect();
    let out = filter_core(values, &valid, w, h, filter, false);
    out.iter().zip(&valid).map(|(&v, &ok)| if ok { v } else { f32::NAN }).collect()
}

/// The filters of [`filter_phase`] (`phase`: differences wrapped, means of angles) and
/// [`filter_values`]: each valid pixel's filtered value as its own value plus a filtered
/// difference (for phase possibly outside `(−π, π]`, or a wrapped angle on whole windows).
fn filter_core(
    values: &[f32],
    valid: &[bool],
    w: usize,
    h: usize,
    filter: Filter,
    phase: bool,
) -> Vec<f32> {
    let scale = match filter {
        Filter::Gaussian { sigma } => sigma,
        Filter::Median { radius } => radius as f32,
        Filter::Bilateral { sigma_space, .. } => sigma_space,
    };
    let cr = carrier(values, valid, w, h, scale.max(1.0), phase);
    // Neighbour `j` relative to the plane through the centre `ci`.
    let detrended = |j: usize, ci: usize| -> f32 {
        let (a, b) = (cr.gx[ci], cr.gy[ci]);
        let (dx, dy) = ((j % w) as f32 - (ci % w) as f32, (j / w) as f32 - (ci / w) as f32);
        delta(phase, values[j] - values[ci] - a * dx - b * dy)
    };
    match filter {
        Filter::Gaussian { sigma } => {
            // Whole windows: separable (sin/cos for phase).
            let mut out: Vec<f32> = if phase {
                let (s, c): (Vec<f32>, Vec<f32>) = values.iter().map(|p| p.sin_cos()).unzip();
                let mut ch = vec![s, c];
                gaussian_channels(&mut ch, valid, w, h, sigma);
                ch[0].iter().zip(&ch[1]).map(|(&a, &b)| a.atan2(b)).collect()
            } else {
                let mut ch = vec![values.to_vec()];
                gaussian_channels(&mut ch, valid, w, h, sigma);
                ch.pop().expect("one channel")
            };
            // A whole (symmetric) window without a step averages a linear ramp without bias;
            // a window cut by the mask or the image edge, or holding a step, is redone
            // explicitly on the detrended differences, without the neighbours across a step.
            let k = gaussian_kernel(sigma);
            let r = (k.len() / 2) as isize;
            let ones: Vec<f32> = valid.iter().map(|&v| if v { 1.0 } else { 0.0 }).collect();
            let w0 = sep_pass(&sep_pass(&ones, w, h, &k, true), w, h, &k, false);
            let steps: Vec<f32> = cr.at_step.iter().map(|&v| if v { 1.0 } else { 0.0 }).collect();
            let near_step = sep_pass(&sep_pass(&steps, w, h, &k, true), w, h, &k, false);
            let full: f32 = k.iter().sum::<f32>().powi(2);
            out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
                for (x, o) in row.iter_mut().enumerate() {
                    let ci = y * w + x;
                    if !valid[ci] || (w0[ci] >= full * (1.0 - 1e-5) && near_step[ci] <= 0.0) {
                        continue;
                    }
                    let mut mean = Mean::new(phase);
                    for (iy, &ky) in k.iter().enumerate() {
                        let yy = y as isize + iy as isize - r;
                        if yy < 0 || yy >= h as isize {
                            continue;
                        }
                        for (ix, &kx) in k.iter().enumerate() {
                            let xx = x as isize + ix as isize - r;
                            if xx < 0 || xx >= w as isize {
                                continue;
                            }
                            let j = yy as usize * w + xx as usize;
                            let d = if valid[j] { detrended(j, ci) } else { f32::NAN };
                            if d.abs() <= cr.step {
                                mean.add(kx * ky, d);
                            }
                        }
                    }
                    *o = values[ci] + mean.get();
                }
            });
            out
        }
        Filter::Median { radius } => window_map(w, h, valid, radius as isize, |nb, ci| {
            // Only the neighbours on the centre's side of any step.
            let mut d: Vec<f32> =
                nb.iter().map(|&j| detrended(j, ci)).filter(|d| d.abs() <= cr.step).collect();
            values[ci] + median_of(&mut d)
        }),
        Filter::Bilateral { sigma_space, sigma_range } => {
            let r = (2.0 * sigma_space).ceil() as isize;
            window_map(w, h, valid, r, |nb, ci| {
                let mut mean = Mean::new(phase);
                let (cx, cy) = ((ci % w) as f32, (ci / w) as f32);
                for &j in nb {
                    let (dx, dy) = ((j % w) as f32 - cx, (j / w) as f32 - cy);
                    let dv = detrended(j, ci);
                    let wt = (-(dx * dx + dy * dy) / (2.0 * sigma_space * sigma_space)
                        - dv * dv / (2.0 * sigma_range * sigma_range))
                        .exp();
                    mean.add(wt, dv);
                }
                values[ci] + mean.get()
            })
        }
    }
}

/// Applies `f(valid neighbour indices, centre)` to every valid pixel over a `(2r+1)²` window.
fn window_map(
    w: usize,
    h: usize,
    valid: &[bool],
    r: isize,
    f: impl Fn(&[usize], usize) -> f32 + Sync,
) -> Vec<f32> {
    let mut out = vec![f32::NAN; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        let mut nb = Vec::with_capacity(((2 * r + 1) * (2 * r + 1)) as usize);
        for (x, o) in row.iter_mut().enumerate() {
            let c = y * w + x;
            if !valid[c] {
                continue;
            }
            nb.clear();
            for dy in -r..=r {
                let yy = y as isize + dy;
                if yy < 0 || yy >= h as isize {
                    continue;
                }
                for dx in -r..=r {
                    let xx = x as isize + dx;
                    if xx < 0 || xx >= w as isize {
                        continue;
                    }
                    let j = yy as usize * w + xx as usize;
                    if valid[j] {
                        nb.push(j);
                    }
                }
            }
            *o = f(&nb, c);
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::PI;

    fn noisy_phase(w: usize, h: usize) -> (Vec<f32>, Vec<f32>) {
        let mut truth = vec![0f32; w * h];
        let mut noisy = vec![0f32; w * h];
        let mut s = 9u64;
        for i in 0..w * h {
            let x = (i % w) as f32;
            truth[i] = 0.25 * x; // 2π jumps every 25 pixels when wrapped
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let n = ((s >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.6;
            noisy[i] = truth[i] + n;
        }
        (truth, noisy)
    }

    fn rms_err(a: &[f32], b: &[f32]) -> f32 {
        let v: Vec<f32> = a
            .iter()
            .zip(b)
            .filter(|(x, _)| x.is_finite())
            .map(|(x, y)| wrapped_diff(x - y))
            .collect();
        (v.iter().map(|d| d * d).sum::<f32>() / v.len() as f32).sqrt()
    }

    #[test]
    fn phase_filters_reduce_noise_without_smearing_jumps() {
        let (w, h) = (64, 48);
        let (truth, noisy) = noisy_phase(w, h);
        let wrapped: Vec<f32> = noisy.iter().map(|&p| wrapped_diff(p)).collect();
        let before = rms_err(&wrapped, &truth);
        for f in [
            Filter::Gaussian { sigma: 1.5 },
            Filter::Median { radius: 2 },
            Filter::Bilateral { sigma_space: 2.0, sigma_range: 1.0 },
        ] {
            let out = filter_phase(&wrapped, w, h, None, f, false);
            let after = rms_err(&out, &truth);
            assert!(after < 0.8 * before, "{f:?}: {after} vs {before}");
            // Absolute phase keeps its orders.
            let abs = filter_phase(&noisy, w, h, None, f, true);
            let worst = abs.iter().zip(&truth).map(|(a, t)| (a - t).abs()).fold(0f32, f32::max);
            assert!(worst < PI / 2.0, "{f:?}: {worst}");
        }
    }

    /// A steep noiseless carrier (0.9 rad/pixel, slanted) comes back unchanged from every
    /// filter, also next to a masked hole and at the image border, where the windows are cut
    /// off (a plain average of sin/cos there shifts the phase towards the remaining side, and
    /// a median of sin and cos separately is off wherever the window spans an extremum).
    #[test]
    fn a_clean_carrier_is_left_unbiased_even_where_windows_are_cut() {
        let (w, h) = (60, 40);
        let truth: Vec<f32> =
            (0..w * h).map(|i| 0.9 * (i % w) as f32 + 0.2 * (i / w) as f32).collect();
        let mut mask = vec![true; w * h];
        for y in 10..30 {
            for x in 25..35 {
                mask[y * w + x] = false;
            }
        }
        for f in [
            Filter::Gaussian { sigma: 2.0 },
            Filter::Median { radius: 2 },
            Filter::Bilateral { sigma_space: 2.0, sigma_range: 0.5 },
        ] {
            let out = filter_phase(&truth, w, h, Some(&mask), f, true);
            let worst = (0..w * h)
                .filter(|&i| mask[i])
                .map(|i| (out[i] - truth[i]).abs())
                .fold(0f32, f32::max);
            assert!(worst < 0.02, "{f:?}: worst {worst} rad");
            let wrapped: Vec<f32> = truth.iter().map(|&p| wrapped_diff(p)).collect();
            let out = filter_phase(&wrapped, w, h, Some(&mask), f, false);
            let worst = (0..w * h)
                .filter(|&i| mask[i])
                .map(|i| wrapped_diff(out[i] - truth[i]).abs())
                .fold(0f32, f32::max);
            assert!(worst < 0.02, "{f:?} (wrapped): worst {worst} rad");
        }
    }

    /// Heights: a noisy tilted plane with a 20 mm step and a masked hole. Every filter reduces
    /// the noise, and none drags either side of the step or the hole's edge.
    #[test]
    fn height_filters_keep_steps_and_slopes() {
        let (w, h) = (80, 60);
        let truth: Vec<f32> = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                0.3 * x + 0.1 * y + if x >= 40.0 { 20.0 } else { 0.0 }
            })
            .collect();
        let mut mask = vec![true; w * h];
        for y in 20..40 {
            for x in 10..20 {
                mask[y * w + x] = false;
            }
        }
        let mut seed = 5u64;
        let noisy: Vec<f32> = truth
            .iter()
            .map(|&t| {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                t + ((seed >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.2
            })
            .collect();
        let rms = |v: &[f32], near_edge: bool| {
            let (mut s, mut n) = (0f32, 0);
            for i in (0..w * h).filter(|&i| mask[i]) {
                let x = i % w;
                if near_edge != (37..43).contains(&x) {
                    continue;
                }
                s += (v[i] - truth[i]).powi(2);
                n += 1;
            }
            (s / n as f32).sqrt()
        };
        let before = rms(&noisy, false);
        for f in [
            Filter::Gaussian { sigma: 1.5 },
            Filter::Median { radius: 2 },
            Filter::Bilateral { sigma_space: 1.5, sigma_range: 0.5 },
        ] {
            let out = filter_values(&noisy, w, h, Some(&mask), f);
            assert!(mask.iter().zip(&out).all(|(&m, v)| m == v.is_finite()), "{f:?}: mask");
            let (away, edge) = (rms(&out, false), rms(&out, true));
            assert!(away < 0.6 * before, "{f:?}: {away} vs {before}");
            assert!(edge < 1.5 * before, "{f:?}: {edge} next to the step (noise {before})");
            let clean = filter_values(&truth, w, h, Some(&mask), f);
            let worst = (0..w * h)
                .filter(|&i| mask[i])
                .map(|i| (clean[i] - truth[i]).abs())
                .fold(0f32, f32::max);
            assert!(worst < 1e-3, "{f:?}: clean ramp moved by {worst}");
        }
    }

    #[test]
    fn masked_pixels_do_not_leak() {
        let (w, h) = (20, 10);
        let mut v = vec![5f32; w * h];
        let mut mask = vec![true; w * h];
        for y in 0..h {
            for x in 10..w {
                v[y * w + x] = 1000.0;
                mask[y * w + x] = false;
            }
        }
        for f in [
            Filter::Gaussian { sigma: 2.0 },
            Filter::Median { radius: 2 },
            Filter::Bilateral { sigma_space: 2.0, sigma_range: 5.0 },
        ] {
            let out = filter_values(&v, w, h, Some(&mask), f);
            assert!((out[5 * w + 9] - 5.0).abs() < 1e-4, "{f:?}: {}", out[5 * w + 9]);
            assert!(out[5 * w + 12].is_nan());
        }
    }

    #[test]
    fn parse_filters() {
        assert_eq!("gaussian:1.5".parse::<Filter>().unwrap(), Filter::Gaussian { sigma: 1.5 });
        assert_eq!("median:2".parse::<Filter>().unwrap(), Filter::Median { radius: 2 });
        assert!("bilateral:2".parse::<Filter>().is_err());
        assert!("box:3".parse::<Filter>().unwrap_err().contains("gaussian:SIGMA"));
        assert!("gaussian:-1".parse::<Filter>().is_err());
    }
}

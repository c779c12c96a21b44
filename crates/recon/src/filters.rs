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

/// Normalised separable convolution of several channels sharing one validity map.
fn gaussian_channels(ch: &mut [Vec<f32>], valid: &[bool], w: usize, h: usize, sigma: f32) {
    let k = gaussian_kernel(sigma);
    let r = (k.len() / 2) as isize;
    let nc = ch.len();
    // Horizontal pass on (w·v, w) then vertical, channels + weight together.
    let mut planes: Vec<Vec<f32>> = ch
        .iter()
        .map(|c| c.iter().zip(valid).map(|(&v, &ok)| if ok { v } else { 0.0 }).collect())
        .collect();
    planes.push(valid.iter().map(|&ok| if ok { 1.0 } else { 0.0 }).collect());
    let pass = |src: &Vec<f32>, horizontal: bool| -> Vec<f32> {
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
    };
    for p in planes.iter_mut() {
        let t = pass(p, true);
        *p = pass(&t, false);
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

/// Filters an image of values (heights, or any smooth map). NaN or `mask == false` pixels are
/// excluded and come out NaN.
pub fn filter_values(
    values: &[f32],
    w: usize,
    h: usize,
    mask: Option<&[bool]>,
    filter: Filter,
) -> Vec<f32> {
    let valid: Vec<bool> =
        (0..w * h).map(|i| values[i].is_finite() && mask.is_none_or(|m| m[i])).collect();
    match filter {
        Filter::Gaussian { sigma } => {
            let mut ch = vec![values.to_vec()];
            gaussian_channels(&mut ch, &valid, w, h, sigma);
            ch.pop().expect("one channel")
        }
        Filter::Median { radius } => window_map(w, h, &valid, radius as isize, |nb, _| {
            let mut v: Vec<f32> = nb.iter().map(|&j| values[j]).collect();
            median_of(&mut v)
        }),
        Filter::Bilateral { sigma_space, sigma_range } => {
            let r = (2.0 * sigma_space).ceil() as isize;
            window_map(w, h, &valid, r, |nb, c| {
                let (mut s, mut ws) = (0f32, 0f32);
                let (cx, cy) = ((c % w) as f32, (c / w) as f32);
                for &j in nb {
                    let (dx, dy) = ((j % w) as f32 - cx, (j / w) as f32 - cy);
                    let dv = values[j] - values[c];
                    let wt = (-(dx * dx + dy * dy) / (2.0 * sigma_space * sigma_space)
                        - dv * dv / (2.0 * sigma_range * sigma_range))
                        .exp();
                    s += wt * values[j];
                    ws += wt;
                }
                s / ws
            })
        }
    }
}

/// Filters a phase map (wrapped, or absolute with `absolute = true`) through `sin`/`cos`.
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
    let (s, c): (Vec<f32>, Vec<f32>) = phase.iter().map(|p| p.sin_cos()).unzip();
    let angle: Vec<f32> = match filter {
        Filter::Gaussian { sigma } => {
            let mut ch = vec![s, c];
            gaussian_channels(&mut ch, &valid, w, h, sigma);
            ch[0].iter().zip(&ch[1]).map(|(&a, &b)| a.atan2(b)).collect()
        }
        Filter::Median { radius } => window_map(w, h, &valid, radius as isize, |nb, _| {
            let mut vs: Vec<f32> = nb.iter().map(|&j| s[j]).collect();
            let mut vc: Vec<f32> = nb.iter().map(|&j| c[j]).collect();
            median_of(&mut vs).atan2(median_of(&mut vc))
        }),
        Filter::Bilateral { sigma_space, sigma_range } => {
            let r = (2.0 * sigma_space).ceil() as isize;
            window_map(w, h, &valid, r, |nb, ci| {
                let (mut ss, mut cc) = (0f32, 0f32);
                let (cx, cy) = ((ci % w) as f32, (ci / w) as f32);
                for &j in nb {
                    let (dx, dy) = ((j % w) as f32 - cx, (j / w) as f32 - cy);
                    let dv = wrapped_diff(phase[j] - phase[ci]);
                    let wt = (-(dx * dx + dy * dy) / (2.0 * sigma_space * sigma_space)
                        - dv * dv / (2.0 * sigma_range * sigma_range))
                        .exp();
                    ss += wt * s[j];
                    cc += wt * c[j];
                }
                ss.atan2(cc)
            })
        }
    };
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
                a
            }
        })
        .collect()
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

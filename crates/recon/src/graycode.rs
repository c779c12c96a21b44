//! Gray code + phase shift: binary stripe patterns that number the fringes.
//!
//! The code numbers **half periods** of the phase-shifting frequency `f`: projector column `x`
//! (pixel centre) lies in half period `h = floor(2 f x / W) ∈ [0, 2f)`, sent as the reflected
//! Gray code `h ^ (h >> 1)` on `bits = ceil(log2(2f))` patterns, most significant bit first,
//! each followed by its inverse (complementary pattern). Decoding thresholds each bit by
//! comparing the pattern with its inverse (`I_b > I_b̄`), which is independent of albedo and
//! ambient light, then converts Gray to binary.
//!
//! The half-period code avoids the classic misalignment at the code/phase edges: the middle of
//! the half period, `c = (h + ½)/2` cycles, is within a quarter period of the true phase, so the
//! order is `k = round(c − u)` (`u = ψ/2π`) with a quarter period of tolerance for blur and
//! mis-registration of the stripe edges (the same margin as complementary Gray code).
//!
//! Confidence per pixel: the smallest bit contrast `|I_b − I_b̄|` relative to the fringe
//! modulation, and the rounding margin `½ − |c − (u + k)|` of code against phase (at least ¼ for
//! a correct code, by construction); a pixel is masked if either is too small.
//!
//! In `capture.toml` the code is described by an extra table (ignored by other readers):
//! ```toml
//! [gray]
//! frequency = 64          # the phase-shifting frequency the code numbers
//! bits = 7
//! files = ["gray_b0.png", "gray_b0_inv.png", "gray_b1.png", ...]
//! ```

use std::f32::consts::TAU;

use serde::{Deserialize, Serialize};

use crate::capture::Orientation;

/// The `[gray]` table of a capture.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraySpec {
    /// The phase-shifting frequency whose half periods the code numbers.
    pub frequency: u32,
    /// Number of bit patterns.
    pub bits: u32,
    /// Files, most significant bit first, each pattern followed by its inverse.
    pub files: Vec<String>,
}

/// A `[gray]` table that cannot describe a Gray code.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum GrayTableError {
    /// Frequency or bit count out of range.
    #[error("[gray] needs frequency > 0 and 1..=16 bits (got {frequency} and {bits})")]
    Range {
        /// The frequency given.
        frequency: u32,
        /// The bits given.
        bits: u32,
    },
    /// Too few bits to number the half periods.
    #[error(
        "[gray] {bits} bits cannot number the {} half periods of frequency {frequency} (need {need})",
        2 * frequency
    )]
    TooFewBits {
        /// The frequency.
        frequency: u32,
        /// The bits given.
        bits: u32,
        /// The bits needed.
        need: u32,
    },
    /// Not two files (pattern and inverse) per bit.
    #[error("[gray] lists {files} files but {bits} bits need {} (pattern + inverse each)", 2 * bits)]
    FileCount {
        /// Files listed.
        files: usize,
        /// The bits.
        bits: u32,
    },
}

impl GraySpec {
    /// Bits needed for `frequency`: `ceil(log2(2f))`.
    pub fn bits_for(frequency: u32) -> u32 {
        let halves = 2 * frequency.max(1);
        32 - (halves - 1).leading_zeros()
    }

    /// The spec with the conventional file names `gray_b{b}.png` / `gray_b{b}_inv.png`.
    pub fn new(frequency: u32) -> Self {
        let bits = Self::bits_for(frequency);
        let files = (0..bits)
            .flat_map(|b| [format!("gray_b{b}.png"), format!("gray_b{b}_inv.png")])
            .collect();
        Self { frequency, bits, files }
    }

    /// Checks the table on its own (the frequency is checked against the capture's when
    /// decoding).
    pub fn check(&self) -> Result<(), GrayTableError> {
        let (frequency, bits) = (self.frequency, self.bits);
        if frequency == 0 || bits == 0 || bits > 16 {
            return Err(GrayTableError::Range { frequency, bits });
        }
        let need = Self::bits_for(frequency);
        if bits < need {
            return Err(GrayTableError::TooFewBits { frequency, bits, need });
        }
        if self.files.len() != 2 * bits as usize {
            return Err(GrayTableError::FileCount { files: self.files.len(), bits });
        }
        Ok(())
    }

    /// Number of code frames: `2 · bits` (each bit pattern and its inverse).
    pub fn frame_count(&self) -> usize {
        2 * self.bits as usize
    }

    /// Bit (MSB first) and inversion of code frame `j`, in the order of [`GraySpec::files`]:
    /// frame `2b` is bit `b`, frame `2b + 1` its inverse.
    pub fn frame(&self, j: usize) -> (u32, bool) {
        ((j / 2) as u32, j % 2 == 1)
    }

    /// Half period `h = floor(2 f x / W)` at phase-axis coordinate `x` (pixel centres are
    /// integers, fractional `x` allowed) of a pattern extent `W`, clamped to `[0, 2f)` so the
    /// outer halves of the edge pixels keep their pixel's code.
    pub fn half_period(&self, x: f64, extent: u32) -> u32 {
        let h = (2.0 * f64::from(self.frequency) * x / f64::from(extent.max(1))).floor();
        h.clamp(0.0, f64::from(2 * self.frequency - 1)) as u32
    }

    /// Whether bit `b` (MSB first) of the code is lit at coordinate `x` (see
    /// [`GraySpec::half_period`]): bit `bits − 1 − b` of `h ^ (h >> 1)`.
    pub fn bit_at(&self, b: u32, x: f64, extent: u32) -> bool {
        let h = self.half_period(x, extent);
        let g = h ^ (h >> 1);
        (g >> (self.bits - 1 - b)) & 1 == 1
    }

    /// Bit pattern `b` (MSB first) as 8-bit grey, `width × height`; `inverse` flips it.
    pub fn pattern(
        &self,
        b: u32,
        inverse: bool,
        width: u32,
        height: u32,
        orientation: Orientation,
    ) -> Vec<u8> {
        let extent = orientation.extent(width, height);
        let value = |pos: u32| -> u8 {
            if self.bit_at(b, f64::from(pos), extent) != inverse { 255 } else { 0 }
        };
        let mut out = vec![0u8; (width * height) as usize];
        for y in 0..height {
            for x in 0..width {
                let pos = match orientation {
                    Orientation::Vertical => x,
                    Orientation::Horizontal => y,
                };
                out[(y * width + x) as usize] = value(pos);
            }
        }
        out
    }
}

/// Converts a reflected Gray code to binary.
#[inline]
pub fn gray_to_binary(mut g: u32) -> u32 {
    let mut b = g;
    while g > 0 {
        g >>= 1;
        b ^= g;
    }
    b
}

/// Result of Gray-code decoding.
#[derive(Debug, Clone)]
pub struct GrayDecoded {
    /// Absolute phase of the code's frequency (NaN where masked).
    pub phase: Vec<f32>,
    /// Fringe order.
    pub order: Vec<f32>,
    /// Confidence in `[0, 1]`: `min(bit contrast / (2·modulation), 2·(½ − |residual|))`.
    pub confidence: Vec<f32>,
    /// Valid after decoding.
    pub valid: Vec<bool>,
}

/// Decodes the code frames (`frames[2b]` pattern, `frames[2b+1]` inverse) with the wrapped
/// phase `wrapped` (`[0, 2π)`) of the code's frequency and its modulation `B`.
///
/// A pixel is masked when the confidence is below `min_confidence` or it was invalid before.
pub fn decode(
    spec: &GraySpec,
    frames: &[&[f32]],
    wrapped: &[f32],
    modulation: &[f32],
    valid_in: &[bool],
    min_confidence: f32,
) -> GrayDecoded {
    use rayon::prelude::*;
    let n = wrapped.len();
    let bits = spec.bits as usize;
    let halves = 2 * spec.frequency;
    let mut phase = vec![f32::NAN; n];
    let mut order = vec![0f32; n];
    let mut confidence = vec![0f32; n];
    let mut valid = vec![false; n];
    phase
        .par_iter_mut()
        .zip(order.par_iter_mut())
        .zip(confidence.par_iter_mut())
        .zip(valid.par_iter_mut())
        .enumerate()
        .for_each(|(p, (((ph, or), cf), ok))| {
            let mut g = 0u32;
            let mut contrast = f32::INFINITY;
            for b in 0..bits {
                let d = frames[2 * b][p] - frames[2 * b + 1][p];
                g = (g << 1) | u32::from(d > 0.0);
                contrast = contrast.min(d.abs());
            }
            let h = gray_to_binary(g);
            let u = wrapped[p] / TAU;
            let c = (h as f32 + 0.5) / 2.0;
            let k = (c - u).round();
            let resid = (c - (u + k)).abs();
            let m = modulation[p].max(1e-6);
            let conf = (contrast / (2.0 * m)).min(2.0 * (0.5 - resid)).clamp(0.0, 1.0);
            *cf = conf;
            *or = k;
            let good = valid_in[p] && h < halves && conf >= min_confidence;
            *ok = good;
            *ph = if good { TAU * (u + k) } else { f32::NAN };
        });
    GrayDecoded { phase, order, confidence, valid }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bits_and_gray_conversion() {
        assert_eq!(GraySpec::bits_for(64), 7);
        assert_eq!(GraySpec::bits_for(73), 8);
        assert_eq!(GraySpec::bits_for(1), 1);
        for b in 0..300u32 {
            assert_eq!(gray_to_binary(b ^ (b >> 1)), b);
        }
        let s = GraySpec::new(16);
        assert_eq!(s.files.len(), 10);
        assert_eq!(s.files[1], "gray_b0_inv.png");
    }

    #[test]
    fn patterns_decode_with_phase_to_absolute_phase() {
        let (w, h) = (400u32, 4u32);
        let spec = GraySpec::new(12);
        let pats: Vec<Vec<f32>> = (0..spec.bits)
            .flat_map(|b| [false, true].map(|inv| (b, inv)))
            .map(|(b, inv)| {
                // A camera that sees the pattern at 30 + 0.6·I (albedo, ambient).
                spec.pattern(b, inv, w, h, Orientation::Vertical)
                    .iter()
                    .map(|&v| 30.0 + 0.6 * f32::from(v))
                    .collect()
            })
            .collect();
        let refs: Vec<&[f32]> = pats.iter().map(|v| v.as_slice()).collect();
        let n = (w * h) as usize;
        let truth: Vec<f32> =
            (0..n).map(|p| TAU * 12.0 * (p as u32 % w) as f32 / w as f32).collect();
        // Wrapped phase with a little noise.
        let wrapped: Vec<f32> = truth
            .iter()
            .enumerate()
            .map(|(i, &t)| (t + 0.05 * ((i * 7919 % 13) as f32 / 13.0 - 0.5)).rem_euclid(TAU))
            .collect();
        let modulation = vec![60f32; n];
        let valid = vec![true; n];
        let d = decode(&spec, &refs, &wrapped, &modulation, &valid, 0.2);
        for p in 0..n {
            assert!(d.valid[p], "pixel {p} conf {}", d.confidence[p]);
            assert!(
                (d.phase[p] - truth[p]).abs() < 0.1,
                "pixel {p}: {} vs {}",
                d.phase[p],
                truth[p]
            );
        }
    }

    /// Bit `b` (MSB first) of the half-period Gray code at pixel `x` of extent `w`, restated
    /// in integer arithmetic: `h = floor(2 f x / W)`, `g = h ^ (h >> 1)`, `bits` the smallest
    /// `n` with `2^n >= 2f`.
    fn formula(f: u32, b: u32, inverse: bool, x: u32, w: u32) -> u8 {
        let bits = (0..32).find(|&n| (1u64 << n) >= 2 * u64::from(f)).unwrap();
        let h = 2 * f * x / w;
        let g = h ^ (h >> 1);
        let on = (g >> (bits - 1 - b)) & 1 == 1;
        if on != inverse { 255 } else { 0 }
    }

    #[test]
    fn generated_bit_patterns_match_the_formula_byte_for_byte() {
        use crate::patterns::PatternSet;
        // The DLP4500 default (vertical, code of 73) and a horizontal set coding a lower frequency.
        let vertical = PatternSet::default();
        let horizontal = PatternSet {
            width: 64,
            height: 200,
            orientation: Orientation::Horizontal,
            frequencies: vec![16, 5],
            ..PatternSet::default()
        };
        for (set, freq, want_freq, want_bits) in
            [(&vertical, None, 73, 8), (&horizontal, Some(5), 5, 4), (&horizontal, None, 16, 5)]
        {
            let spec = set.gray_spec(freq).unwrap();
            assert_eq!((spec.frequency, spec.bits), (want_freq, want_bits));
            assert_eq!(spec.files.len(), 2 * want_bits as usize);
            assert_eq!(spec.files[0], "gray_b0.png");
            assert_eq!(
                spec.files[2 * want_bits as usize - 1],
                format!("gray_b{}_inv.png", want_bits - 1)
            );
            let extent = set.extent();
            for j in 0..spec.files.len() {
                let (b, inverse) = (j as u32 / 2, j % 2 == 1);
                let img = set.render_gray(&spec, j);
                assert_eq!((img.width, img.height), (set.width as usize, set.height as usize));
                for y in 0..set.height {
                    for x in 0..set.width {
                        let pos = match set.orientation {
                            Orientation::Vertical => x,
                            Orientation::Horizontal => y,
                        };
                        let want = formula(want_freq, b, inverse, pos, extent);
                        assert_eq!(*img.at(x as usize, y as usize), want, "frame {j} at {x},{y}");
                    }
                }
            }
        }
        // 146 half periods on 8 bits: the MSB is lit from half period 128, pixel
        // ceil(128·912/146) = 800; neighbouring half periods differ in exactly one bit, and
        // every half period gets its own code.
        let spec = vertical.gray_spec(None).unwrap();
        let codes: Vec<u32> = (0..912)
            .map(|x| {
                (0..spec.bits)
                    .fold(0, |g, b| (g << 1) | u32::from(spec.bit_at(b, f64::from(x), 912)))
            })
            .collect();
        assert!(!spec.bit_at(0, 799.0, 912));
        assert!(spec.bit_at(0, 800.0, 912));
        let mut distinct = codes.clone();
        distinct.dedup();
        assert_eq!(distinct.len(), 146);
        assert!(distinct.windows(2).all(|w| (w[0] ^ w[1]).count_ones() == 1));
        distinct.sort_unstable();
        distinct.dedup();
        assert_eq!(distinct.len(), 146);
        // Sub-pixel coordinates of the edge pixels' outer halves keep the edge code.
        assert_eq!(spec.half_period(-0.5, 912), 0);
        assert_eq!(spec.half_period(911.5, 912), 145);
    }

    #[test]
    fn gray_frequency_must_be_one_of_the_set() {
        use crate::patterns::PatternSet;
        let set = PatternSet::default();
        assert_eq!(set.gray_spec(Some(56)).unwrap(), GraySpec::new(56));
        let e = set.gray_spec(Some(50)).unwrap_err().to_string();
        assert!(e.contains("50") && e.contains("[73, 64, 56]"), "{e}");
        let mut few = GraySpec::new(64);
        few.bits = 6;
        few.files.truncate(12);
        assert!(set.check_gray(&few).unwrap_err().to_string().contains("7..=16"));
        let mut short = GraySpec::new(64);
        short.files.pop();
        assert!(set.check_gray(&short).unwrap_err().to_string().contains("14 file names"));
    }

    #[test]
    fn written_gray_set_round_trips_through_capture_toml() {
        use crate::capture::CaptureSpec;
        use crate::patterns::PatternSet;
        let dir = tempfile::tempdir().unwrap();
        // Gamma pre-compensation and 1-bit dithering apply to the fringes, and leave the 0/255
        // code patterns as they are.
        let set = PatternSet {
            width: 96,
            height: 40,
            orientation: Orientation::Horizontal,
            frequencies: vec![7, 6],
            steps: 3,
            gamma: Some(2.2),
            bit_depth: 1,
            ..PatternSet::default()
        };
        let spec = set.gray_spec(Some(6)).unwrap();
        let written = set.write_with_gray(dir.path(), Some(&spec)).unwrap();
        let path = dir.path().join("capture.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains("[gray]") && text.contains("frequency = 6"), "{text}");
        // The description holds the table.
        let capture = CaptureSpec::load(dir.path()).unwrap();
        assert_eq!(capture, written);
        assert_eq!(capture.gray.as_ref(), Some(&spec));
        assert_eq!(capture.images.files.len(), 6);
        for (j, name) in spec.files.iter().enumerate() {
            let img = image::open(dir.path().join(name)).unwrap().to_luma8();
            assert_eq!(img.dimensions(), (96, 40));
            let (b, inverse) = spec.frame(j);
            for (x, y, p) in img.enumerate_pixels() {
                assert_eq!(p.0[0], formula(6, b, inverse, y, 40), "{name} at {x},{y}");
            }
        }
        // Without a code the folder is the plain set, and the table is gone.
        set.write(dir.path()).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(CaptureSpec::load(dir.path()).unwrap().gray, None, "{text}");
    }

    #[test]
    fn gray_table_is_checked() {
        let files = ["a", "b", "c", "d", "e", "f"].map(String::from).to_vec();
        let ok = GraySpec { frequency: 4, bits: 3, files };
        assert_eq!(ok.check(), Ok(()));
        let few = GraySpec { bits: 2, files: ok.files[..4].to_vec(), ..ok.clone() };
        let e = few.check().unwrap_err();
        assert_eq!(e, GrayTableError::TooFewBits { frequency: 4, bits: 2, need: 3 });
        assert!(e.to_string().contains("need 3"), "{e}");
        let odd = GraySpec { files: ok.files[..5].to_vec(), ..ok.clone() };
        assert_eq!(odd.check(), Err(GrayTableError::FileCount { files: 5, bits: 3 }));
        let zero = GraySpec { frequency: 0, ..ok };
        assert!(matches!(zero.check(), Err(GrayTableError::Range { frequency: 0, .. })));
    }
}

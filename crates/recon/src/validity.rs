//! Why no pixel is valid: a decode that masks every pixel is an error, and the error says which
//! test rejected them (saturation, modulation, or the unwrapping's own confidence).

use crate::frames::FrameSet;

/// Why a decode kept no pixel: how many pixels each validity test rejected, with its
/// threshold. Its message names the request option of each test.
#[derive(Debug, Clone, PartialEq)]
pub struct NoValidPixels {
    /// Pixels of the frames.
    pub pixels: usize,
    /// Pixels with a sample at or above the saturation level.
    pub saturated: usize,
    /// The saturation level, grey levels.
    pub saturation: f32,
    /// Pixels whose modulation is below the threshold.
    pub low_modulation: usize,
    /// The modulation threshold, grey levels.
    pub min_modulation: f32,
}

impl NoValidPixels {
    /// Counts, over `frames`, the pixels that the saturation and modulation tests reject.
    pub fn count(
        frames: &FrameSet,
        modulation: &[f32],
        saturation: f32,
        min_modulation: f32,
    ) -> Self {
        let pixels = frames.width * frames.height;
        let saturated = (0..pixels)
            .filter(|&p| (0..frames.len()).any(|i| frames.sample(i, p) >= saturation))
            .count();
        let low_modulation = modulation.iter().filter(|&&b| !(b >= min_modulation)).count();
        Self { pixels, saturated, saturation, low_modulation, min_modulation }
    }

    /// The reasons in one sentence, with the shares and thresholds; `option` writes the name
    /// of a request option (`saturation`, `min_modulation`, `min_confidence`) as the caller
    /// spells it (a command line writes its flag).
    pub fn describe(&self, option: &dyn Fn(&str) -> String) -> String {
        let pct = |k: usize| 100.0 * k as f64 / self.pixels.max(1) as f64;
        let mut reasons = Vec::new();
        if self.saturated > 0 {
            reasons.push(format!(
                "{:.1}% of pixels have a sample at or above the saturation level {} (option {})",
                pct(self.saturated),
                self.saturation,
                option("saturation")
            ));
        }
        if self.low_modulation > 0 {
            reasons.push(format!(
                "{:.1}% have modulation below {} grey levels (option {})",
                pct(self.low_modulation),
                self.min_modulation,
                option("min_modulation")
            ));
        }
        if reasons.is_empty() {
            reasons.push(format!(
                "every pixel passed saturation and modulation but failed the unwrapping's \
                 fringe-order confidence test (option {})",
                option("min_confidence")
            ));
        }
        format!("no valid pixel: {}", reasons.join("; "))
    }
}

/// The reasons, naming the options as the library does.
impl std::fmt::Display for NoValidPixels {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.describe(&|o| o.to_owned()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::FrameData;

    #[test]
    fn names_saturation_and_modulation_with_their_shares() {
        let frames = FrameSet { width: 2, height: 1, data: FrameData::U8(vec![vec![255, 10]; 3]) };
        let n = NoValidPixels::count(&frames, &[0.0, 1.0], 255.0, 5.0);
        assert_eq!((n.pixels, n.saturated, n.low_modulation), (2, 1, 2));
        let m = n.to_string();
        assert!(m.contains("50.0% of pixels") && m.contains("saturation level 255"), "{m}");
        assert!(m.contains("100.0% have modulation below 5"), "{m}");
        assert!(m.contains("(option saturation)"), "{m}");
        let flagged = n.describe(&|o| format!("--{}", o.replace('_', "-")));
        assert!(flagged.contains("(option --min-modulation)"), "{flagged}");
        let m = NoValidPixels::count(&frames, &[9.0, 9.0], 300.0, 5.0).to_string();
        assert!(m.contains("(option min_confidence)"), "{m}");
    }
}

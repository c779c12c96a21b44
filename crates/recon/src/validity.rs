//! Why no pixel is valid: a decode that masks every pixel is an error, and the error says which
//! test rejected them (saturation, modulation, or the unwrapping's own confidence).

use crate::frames::FrameSet;

/// The request options a no-valid-pixel message names, each written `(option NAME)`.
pub const OPTIONS: [&str; 3] = ["saturation", "min_modulation", "min_confidence"];

/// Counts, over `frames`, the pixels that each validity test rejects and names the dominant
/// reasons, with the thresholds, in one sentence.
pub fn explain_no_valid(
    frames: &FrameSet,
    modulation: &[f32],
    saturation: f32,
    min_modulation: f32,
) -> String {
    let n = frames.width * frames.height;
    let saturated =
        (0..n).filter(|&p| (0..frames.len()).any(|i| frames.sample(i, p) >= saturation)).count();
    let low = modulation.iter().filter(|&&b| !(b >= min_modulation)).count();
    let pct = |k: usize| 100.0 * k as f64 / n.max(1) as f64;
    let mut reasons = Vec::new();
    if saturated > 0 {
        reasons.push(format!(
            "{:.1}% of pixels have a sample at or above the saturation level {saturation} (option saturation)",
            pct(saturated)
        ));
    }
    if low > 0 {
        reasons.push(format!(
            "{:.1}% have modulation below {min_modulation} grey levels (option min_modulation)",
            pct(low)
        ));
    }
    if reasons.is_empty() {
        reasons.push(
            "every pixel passed saturation and modulation but failed the unwrapping's fringe-order \
             confidence test (option min_confidence)"
                .into(),
        );
    }
    format!("no valid pixel: {}", reasons.join("; "))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::FrameData;

    #[test]
    fn names_saturation_and_modulation_with_their_shares() {
        let frames = FrameSet { width: 2, height: 1, data: FrameData::U8(vec![vec![255, 10]; 3]) };
        let m = explain_no_valid(&frames, &[0.0, 1.0], 255.0, 5.0);
        assert!(m.contains("50.0% of pixels") && m.contains("saturation level 255"), "{m}");
        assert!(m.contains("100.0% have modulation below 5"), "{m}");
        let m = explain_no_valid(&frames, &[9.0, 9.0], 300.0, 5.0);
        assert!(m.contains("min_confidence"), "{m}");
    }
}

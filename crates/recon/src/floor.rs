//! Memory-bandwidth floors: the least time any decode of a capture can take on this machine.
//!
//! A decode reads every input byte once and writes phase and modulation (`f32`) and a mask
//! (`u8`) per pixel. [`read_write`] does exactly that traffic with almost no arithmetic, on all
//! threads, in the decoder's bands of rows, so a benchmark that times it in the same run as the
//! decoder knows how far the decoder is from the memory system's limit, on whatever CPU it runs.

use rayon::prelude::*;

use crate::decode::Decoded;

/// Rows per parallel work item (the decoder's band height).
const BAND_ROWS: usize = 8;
/// Pixels summed per inner chunk (a few KiB of stack).
const CHUNK: usize = 512;

/// Streams every byte of `frames` (each `out.width × out.height`) in and writes every byte of
/// `out` once: per pixel, the wrapping byte sum of the frames goes to `phase`, `modulation`
/// and (truncated) `mask`. The same traffic as a decode into `out`, on all threads.
///
/// # Panics
/// If a frame or an output is not `width × height` long.
pub fn read_write(frames: &[&[u8]], out: &mut Decoded) {
    let w = out.width.max(1);
    let n = out.width * out.height;
    assert!(frames.iter().all(|f| f.len() == n), "floor: frame size does not match output");
    assert!(
        out.phase.len() == n && out.modulation.len() == n && out.mask.len() == n,
        "floor: output size does not match width x height"
    );
    let len = BAND_ROWS * w;
    out.phase
        .par_chunks_mut(len)
        .zip(out.modulation.par_chunks_mut(len))
        .zip(out.mask.par_chunks_mut(len))
        .enumerate()
        .for_each(|(b, ((phase, modulation), mask))| {
            let start = b * len;
            for c in (0..phase.len()).step_by(CHUNK) {
                let end = (c + CHUNK).min(phase.len());
                let mut acc = [0u16; CHUNK];
                let acc = &mut acc[..end - c];
                for f in frames {
                    let src = &f[start + c..start + end];
                    acc.iter_mut().zip(src).for_each(|(a, &v)| *a = a.wrapping_add(u16::from(v)));
                }
                for (j, &a) in acc.iter().enumerate() {
                    phase[c + j] = f32::from(a);
                    modulation[c + j] = f32::from(a);
                    mask[c + j] = a as u8;
                }
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_the_byte_sum_of_every_pixel() {
        let (w, h) = (37, 19);
        let frames: Vec<Vec<u8>> = (0..12u32)
            .map(|k| (0..w * h).map(|i| ((i as u32 * 7 + k * 31) % 256) as u8).collect())
            .collect();
        let refs: Vec<&[u8]> = frames.iter().map(Vec::as_slice).collect();
        let mut out = Decoded::new(w, h);
        read_write(&refs, &mut out);
        for i in 0..w * h {
            let s: u32 = frames.iter().map(|f| u32::from(f[i])).sum();
            assert_eq!(out.phase[i], s as f32, "pixel {i}");
            assert_eq!(out.modulation[i], s as f32);
            assert_eq!(out.mask[i], s as u8);
        }
    }
}

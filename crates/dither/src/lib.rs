//! The 8×8 Bayer ordered-dither index matrix, shared by the host's pattern generator
//! (`fringe_recon::patterns`, 1-bit fringes) and the projector firmware's bit-depth reduction
//! (`fringe_firmware::sequence::dither`), so that both dither the same way.
//!
//! `no_std` with no dependencies: it builds for the microcontroller targets too.

#![forbid(unsafe_code)]
#![no_std]

/// 8×8 Bayer index matrix `M[row][column]`, values `0..64`, each once: thresholding a level
/// `v ∈ [0, 1]` at `(M + 0.5) / 64` lights `round(64 v)` pixels of every aligned 8×8 tile, in
/// the most evenly spread order.
pub const BAYER8: [[u8; 8]; 8] = bayer8();

/// The matrix entry for image column `x` and row `y` (the matrix tiles the image).
#[inline]
pub const fn index(x: usize, y: usize) -> u8 {
    BAYER8[y % 8][x % 8]
}

const fn bayer8() -> [[u8; 8]; 8] {
    // Recursive construction M(2n) = [[4M, 4M+2], [4M+3, 4M+1]] from M(1) = [0].
    let mut m = [[0u8; 8]; 8];
    let mut size = 1;
    while size < 8 {
        let mut y = 0;
        while y < size {
            let mut x = 0;
            while x < size {
                let v = 4 * m[y][x];
                m[y][x] = v;
                m[y][x + size] = v + 2;
                m[y + size][x] = v + 3;
                m[y + size][x + size] = v + 1;
                x += 1;
            }
            y += 1;
        }
        size *= 2;
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn is_the_standard_matrix() {
        // First rows of the textbook 8×8 Bayer matrix.
        assert_eq!(BAYER8[0], [0, 32, 8, 40, 2, 34, 10, 42]);
        assert_eq!(BAYER8[1], [48, 16, 56, 24, 50, 18, 58, 26]);
        assert_eq!(BAYER8[7], [63, 31, 55, 23, 61, 29, 53, 21]);
        let mut seen = [false; 64];
        for row in BAYER8 {
            for v in row {
                assert!(!seen[v as usize], "{v} twice");
                seen[v as usize] = true;
            }
        }
        assert_eq!(index(9, 17), BAYER8[1][1]);
    }

    #[test]
    fn every_2x2_tile_is_spread() {
        // In each aligned 2×2 tile the four entries fall in the four quarters of 0..64, so any
        // level lights its pixels evenly at the finest scale.
        for ty in (0..8).step_by(2) {
            for tx in (0..8).step_by(2) {
                let mut q = [0u8; 4];
                for (dy, dx) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                    q[(BAYER8[ty + dy][tx + dx] / 16) as usize] += 1;
                }
                assert_eq!(q, [1, 1, 1, 1], "tile at {tx},{ty}");
            }
        }
    }
}

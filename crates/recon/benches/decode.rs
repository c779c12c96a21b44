//! `cargo bench -p fringe-recon --bench decode`: the fast decoder on 12 synthetic 8-bit frames
//! of 2448×2048 (3 frequencies × 4 steps, and 1/8/64 hierarchical), against reading the same
//! bytes once (the memory floor), all measured in the same run. `fringe bench` has the same
//! cases with JSON output.

use std::time::Instant;

use fringe_recon::capture::{Orientation, PatternSpec};
use fringe_recon::decode::{
    DecodePlan, Decoded, SimdPath, Thresholds, read_all, synthetic_frames_u8,
};
use fringe_recon::unwrap::UnwrapMethod;

fn median_ms(repeat: usize, mut f: impl FnMut()) -> f64 {
    f();
    let mut ms: Vec<f64> = (0..repeat)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    ms.sort_by(f64::total_cmp);
    ms[ms.len() / 2]
}

fn main() {
    let (w, h) = (2448, 2048);
    let repeat = 15;
    let th = Thresholds { min_modulation: 5.0, saturation: 255.0, min_background: 0.0 };
    let mut floor = 0.0;
    for (name, freqs, method) in [
        ("heterodyne 73/64/56 x4", vec![73u32, 64, 56], UnwrapMethod::Heterodyne),
        ("hierarchical 1/8/64 x4", vec![1, 8, 64], UnwrapMethod::Hierarchical),
    ] {
        let p = PatternSpec {
            width: 912,
            height: 1140,
            orientation: Orientation::Vertical,
            steps: 4,
            frequencies: freqs,
            shift: 1,
            offset: 0.0,
            gamma: None,
        };
        let frames = synthetic_frames_u8(&p, w, h);
        let refs: Vec<&[u8]> = frames.iter().map(Vec::as_slice).collect();
        if floor == 0.0 {
            floor = median_ms(repeat, || {
                std::hint::black_box(read_all(&refs));
            });
            println!("read 12 frames once (floor)   {floor:8.2} ms");
        }
        let plan = DecodePlan::new(&p, w, h, method, th).expect("plan");
        let mut out = Decoded::new(w, h);
        for path in [SimdPath::detect(), SimdPath::Portable] {
            let ms = median_ms(repeat, || plan.decode_with(path, &refs, &mut out, None));
            println!("{name} {path:?}  {ms:8.2} ms  ({:.2}x floor)", ms / floor);
        }
    }
}

//! Composite packing: round trips for every depth, bit-plane positions against the fact
//! sheet (PROTOCOL.md §3.3, restated here, not imported), and dithering.

use fringe_firmware::sequence::BitDepth;
use fringe_firmware::sequence::composite::{
    self, PackError, extract, images_needed, insert, pack, rgb_to_word, slot_of, word_to_rgb,
};
use fringe_firmware::sequence::dither::{self, Dither, quantize, scratch_len};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// PROTOCOL.md §3.3 written out: for each depth, each pattern's bit planes MSB … LSB as plane
/// names (G0 = bit 0 … G7 = 7, R0 = 8 … R7 = 15, B0 = 16 … B7 = 23).
const FACT_SHEET: [(u8, &[&str]); 8] = [
    (
        1,
        &[
            "G0", "G1", "G2", "G3", "G4", "G5", "G6", "G7", "R0", "R1", "R2", "R3", "R4", "R5",
            "R6", "R7", "B0", "B1", "B2", "B3", "B4", "B5", "B6", "B7",
        ],
    ),
    (
        2,
        &[
            "G1G0", "G3G2", "G5G4", "G7G6", "R1R0", "R3R2", "R5R4", "R7R6", "B1B0", "B3B2", "B5B4",
            "B7B6",
        ],
    ),
    (3, &["G2G1G0", "G5G4G3", "R0G7G6", "R3R2R1", "R6R5R4", "B1B0R7", "B4B3B2", "B7B6B5"]),
    (4, &["G3G2G1G0", "G7G6G5G4", "R3R2R1R0", "R7R6R5R4", "B3B2B1B0", "B7B6B5B4"]),
    (5, &["G5G4G3G2G1", "R3R2R1R0G7", "B1B0R7R6R5", "B7B6B5B4B3"]),
    (6, &["G5G4G3G2G1G0", "R3R2R1R0G7G6", "B1B0R7R6R5R4", "B7B6B5B4B3B2"]),
    (7, &["G7G6G5G4G3G2G1", "R7R6R5R4R3R2R1", "B7B6B5B4B3B2B1"]),
    (8, &["G7G6G5G4G3G2G1G0", "R7R6R5R4R3R2R1R0", "B7B6B5B4B3B2B1B0"]),
];

/// Plane numbers LSB first from a fact-sheet string like "R0G7G6".
fn planes_of(names: &str) -> Vec<u32> {
    let b = names.as_bytes();
    let mut planes: Vec<u32> = b
        .chunks(2)
        .map(|c| {
            let base = match c[0] {
                b'G' => 0,
                b'R' => 8,
                b'B' => 16,
                _ => panic!("bad channel"),
            };
            base + u32::from(c[1] - b'0')
        })
        .collect();
    planes.reverse();
    planes
}

fn depth(bits: u8) -> BitDepth {
    BitDepth::new(bits).unwrap()
}

#[test]
fn patterns_per_image_match_fact_sheet() {
    for (bits, names) in FACT_SHEET {
        assert_eq!(depth(bits).patterns_per_image() as usize, names.len(), "{bits}-bit");
    }
    let per: Vec<u8> = (1..=8).map(|b| depth(b).patterns_per_image()).collect();
    assert_eq!(per, [24, 12, 8, 6, 4, 4, 3, 3]);
    assert!(BitDepth::new(0).is_none());
    assert!(BitDepth::new(9).is_none());
}

#[test]
fn bit_planes_match_fact_sheet() {
    for (bits, names) in FACT_SHEET {
        let d = depth(bits);
        for (n, name) in names.iter().enumerate() {
            let want = planes_of(name);
            // Put the all-ones value of pattern n into an empty composite: exactly its planes
            // are set, and bit k of the value lands on plane want[k].
            let mut comp = [0u32; 1];
            insert(d, n as u8, &[d.max_value()], &mut comp).unwrap();
            let mask: u32 = want.iter().map(|p| 1 << p).sum();
            assert_eq!(comp[0], mask, "{bits}-bit pattern {n} ({name})");
            for (k, &plane) in want.iter().enumerate() {
                let mut comp = [0u32; 1];
                insert(d, n as u8, &[1 << k], &mut comp).unwrap();
                assert_eq!(comp[0], 1 << plane, "{bits}-bit pattern {n} value bit {k}");
            }
            let planes = d.planes(n as u8).unwrap();
            assert_eq!(u32::from(planes.start), want[0]);
            assert_eq!(planes.len(), usize::from(bits));
            let mut text = String::new();
            composite_planes_text(&mut text, planes);
            assert_eq!(text.replace('–', ""), expand_dashes(name));
        }
        assert!(d.planes(names.len() as u8).is_none());
    }
}

fn composite_planes_text(s: &mut String, planes: core::ops::Range<u8>) {
    fringe_firmware::sequence::depth::write_planes(s, planes).unwrap();
    // Expand "G7–G1" into "G7G6G5G4G3G2G1" for comparison.
    let expanded = expand_ranges(s);
    *s = expanded;
}

fn expand_ranges(s: &str) -> String {
    let mut out = String::new();
    let parts: Vec<&str> = s.split('–').collect();
    for (i, part) in parts.iter().enumerate() {
        if i == 0 {
            out.push_str(part);
            continue;
        }
        // previous ended with C<hi>, this starts with C<lo>
        let prev_hi = out.as_bytes()[out.len() - 1] - b'0';
        let ch = part.as_bytes()[0] as char;
        let lo = part.as_bytes()[1] - b'0';
        for b in (lo..prev_hi).rev() {
            out.push(ch);
            out.push((b'0' + b) as char);
        }
        out.push_str(&part[2..]);
    }
    out
}

fn expand_dashes(s: &str) -> String {
    s.to_string()
}

#[test]
fn round_trip_every_depth() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let pixels = 64 * 7;
    for d in BitDepth::all() {
        let per = usize::from(d.patterns_per_image());
        let patterns: Vec<Vec<u8>> = (0..per)
            .map(|_| (0..pixels).map(|_| rng.random_range(0..=d.max_value())).collect())
            .collect();
        let refs: Vec<&[u8]> = patterns.iter().map(|p| p.as_slice()).collect();
        let mut comp = vec![0xFFFF_FFFFu32; pixels];
        pack(d, &refs, &mut comp).unwrap();
        assert!(comp.iter().all(|w| w >> 24 == 0), "{d}: bits above 23 set");
        for (n, p) in patterns.iter().enumerate() {
            let mut out = vec![0u8; pixels];
            extract(d, n as u8, &comp, &mut out).unwrap();
            assert_eq!(&out, p, "{d} pattern {n}");
        }
        // Through RGB bytes (what a BMP/PNG stores) and back.
        let back: Vec<u32> = comp.iter().map(|&w| rgb_to_word(word_to_rgb(w))).collect();
        assert_eq!(back, comp);
        // The whole-sequence wrapper splits across images.
        #[cfg(feature = "alloc")]
        {
            let many: Vec<&[u8]> = refs.iter().chain(refs.iter()).take(per + 1).copied().collect();
            let all = composite::pack_all(d, &many).unwrap();
            assert_eq!(all.len(), images_needed(d, per + 1));
            assert_eq!(all[0], comp);
            let mut first = vec![0u8; pixels];
            extract(d, 0, &all[1], &mut first).unwrap();
            assert_eq!(first, patterns[0]);
        }
    }
}

#[test]
fn rgb_channels() {
    // Green = planes 0–7, red = 8–15, blue = 16–23.
    assert_eq!(word_to_rgb(0x0000_00FF), [0, 255, 0]);
    assert_eq!(word_to_rgb(0x0000_FF00), [255, 0, 0]);
    assert_eq!(word_to_rgb(0x00FF_0000), [0, 0, 255]);
}

#[test]
fn pack_rejects_bad_input() {
    let d = depth(8);
    let p = [0u8; 4];
    let mut comp = [0u32; 4];
    assert!(matches!(
        pack(d, &[&p, &p, &p, &p], &mut comp),
        Err(PackError::TooManyPatterns { count: 4, max: 3, .. })
    ));
    assert!(matches!(insert(depth(2), 0, &[4], &mut [0]), Err(PackError::ValueTooLarge { .. })));
    assert!(matches!(insert(d, 3, &[0], &mut [0]), Err(PackError::NoSuchPattern { .. })));
    assert!(matches!(insert(d, 0, &[0, 0], &mut [0]), Err(PackError::SizeMismatch { .. })));
}

#[test]
fn slots_consecutive_from_image_start() {
    let d = depth(8);
    let slots: Vec<(u16, u8)> =
        (0..12).map(|k| slot_of(d, 0, k)).map(|s| (s.image, s.pattern)).collect();
    assert_eq!(slots[..4], [(0, 0), (0, 1), (0, 2), (1, 0)]);
    assert_eq!(slots[11], (3, 2));
    let s = slot_of(depth(1), 5, 24);
    assert_eq!((s.image, s.pattern), (6, 0));
    assert_eq!(images_needed(d, 12), 4);
    assert_eq!(images_needed(depth(6), 12), 3);
}

#[test]
fn explanation_mentions_the_fix() {
    let mut s = String::new();
    composite::explain(depth(8), 12, &mut s).unwrap();
    assert!(s.contains("holds 3"), "{s}");
    assert!(s.contains("12 patterns need 4 image(s)"), "{s}");
    assert!(s.contains("6-bit"), "{s}");
}

#[test]
fn dithering_preserves_mean_and_range() {
    let width = 64;
    // A horizontal ramp of mid greys, 32 rows.
    let src: Vec<u8> = (0..width * 32).map(|i| (40 + (i % width) * 2) as u8).collect();
    for bits in [1u8, 2, 4] {
        let d = depth(bits);
        for method in [Dither::Round, Dither::Ordered, Dither::FloydSteinberg] {
            let mut out = vec![0u8; src.len()];
            let mut scratch = vec![0i16; scratch_len(method, width)];
            quantize(&src, width, d, method, &mut out, &mut scratch).unwrap();
            assert!(out.iter().all(|&v| v <= d.max_value()));
            if method == Dither::FloydSteinberg {
                // Error diffusion: means of 8-column bands track the source (the bands'
                // source means), away from the left and right edge.
                for band in 1..width / 8 - 1 {
                    let cols = band * 8..band * 8 + 8;
                    let got: f64 = (0..32)
                        .flat_map(|y| cols.clone().map(move |x| y * width + x))
                        .map(|i| f64::from(dither::expand(out[i], d)))
                        .sum::<f64>()
                        / 256.0;
                    let want = cols.clone().map(|x| f64::from(src[x])).sum::<f64>() / 8.0;
                    assert!((got - want).abs() < 12.0, "{bits}-bit band {band}: {got} vs {want}");
                }
                // And the whole-image mean within 2 grey levels.
                let mean_out: f64 =
                    out.iter().map(|&v| f64::from(dither::expand(v, d))).sum::<f64>()
                        / out.len() as f64;
                let mean_in: f64 =
                    src.iter().map(|&v| f64::from(v)).sum::<f64>() / src.len() as f64;
                assert!(
                    (mean_out - mean_in).abs() < 2.0,
                    "{bits}-bit {method:?}: {mean_out} vs {mean_in}"
                );
            }
        }
    }
    // Ordered: on a flat 8×8 tile the mean level is exact to 1/64 of a level step.
    for bits in [1u8, 2, 3] {
        let d = depth(bits);
        for v in [0u8, 1, 17, 42, 100, 128, 200, 254, 255] {
            let tile = [v; 64];
            let mut out = [0u8; 64];
            quantize(&tile, 8, d, Dither::Ordered, &mut out, &mut []).unwrap();
            let mean = out.iter().map(|&l| f64::from(l)).sum::<f64>() / 64.0;
            let want = f64::from(v) * f64::from(d.max_value()) / 255.0;
            assert!((mean - want).abs() <= 1.0 / 64.0 + 1e-9, "{bits}-bit v={v}: {mean} vs {want}");
        }
    }
    // 8-bit rounding is the identity.
    let mut out = vec![0u8; src.len()];
    quantize(&src, width, depth(8), Dither::Round, &mut out, &mut []).unwrap();
    assert_eq!(out, src);
    // Error diffusion without scratch is refused.
    assert!(quantize(&src, width, depth(1), Dither::FloydSteinberg, &mut out, &mut []).is_err());
}

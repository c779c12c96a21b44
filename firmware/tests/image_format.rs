//! Firmware image format: synthetic images, every compression, round trips, golden bytes.
//! Layout facts are restated from PROTOCOL.md §4 (not imported from the crate).
//! Needs feature `alloc` (on in workspace test runs; `cargo test -p fringe-firmware --features std`).
#![cfg(feature = "alloc")]

use fringe_firmware::image::splash::line_length;
use fringe_firmware::image::synthetic::{SyntheticOptions, base_image, minimal_image};
use fringe_firmware::image::{
    Composite, Compression, CompressionChoice, FlashImage, ImageBuilder, ImageError, SeqEntry,
    StartupSequence,
};

const W: u16 = 912;
const H: u16 = 1140;

fn le32(b: &[u8], o: usize) -> u32 {
    u32::from_le_bytes(b[o..o + 4].try_into().unwrap())
}

/// Vertical cosine stripes in the green planes: every row identical → 4-line.
fn stripes(period: f64) -> Vec<u32> {
    let row: Vec<u32> = (0..W as usize)
        .map(|x| {
            let v = 127.5 + 127.5 * (2.0 * std::f64::consts::PI * x as f64 / period).cos();
            v.round() as u32
        })
        .map(|v| v << 8)
        .collect();
    (0..H as usize).flat_map(|_| row.iter().copied()).collect()
}

/// Horizontal bands: long runs, not 4-line periodic → RLE.
fn bands() -> Vec<u32> {
    (0..H as usize * W as usize)
        .map(|i| {
            let y = i / W as usize;
            let x = i % W as usize;
            if (y / 7 + x / 100).is_multiple_of(2) { 0x00FF_0000 } else { 0x0000_00FF }
        })
        .collect()
}

/// Noise: RLE is larger than raw → none.
fn noise(seed: u32) -> Vec<u32> {
    let mut s = seed | 1;
    (0..H as usize * W as usize)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            s & 0x00FF_FFFF
        })
        .collect()
}

fn to_brg(rgb: &[u32]) -> Vec<u8> {
    rgb.iter().flat_map(|&v| [v as u8, (v >> 16) as u8, (v >> 8) as u8]).collect()
}

fn three_image() -> (Vec<u8>, Vec<Vec<u32>>) {
    let imgs = vec![stripes(36.0), bands(), noise(7)];
    let comps: Vec<Composite> =
        imgs.iter().map(|p| Composite::from_rgb(W, H, p).unwrap()).collect();
    let bytes =
        minimal_image(&SyntheticOptions::default(), &comps, CompressionChoice::Auto).unwrap();
    (bytes, imgs)
}

#[test]
fn synthetic_image_follows_documented_layout() {
    let (bytes, _) = three_image();
    // Flash table at 0x20000 with signature 0x01234567, boot address 0xF9000000.
    assert_eq!(le32(&bytes, 0x20000), 0x0123_4567);
    assert_eq!(le32(&bytes, 0x20004), 0xF900_0000);
    // Splash_Data[0] at table offset 176.
    let splash = le32(&bytes, 0x20000 + 176) - 0xF900_0000;
    let s = splash as usize;
    assert_eq!(le32(&bytes, s), 0x1234_5678);
    assert_eq!(le32(&bytes, s + 4), 0x8765_4321);
    assert_eq!(le32(&bytes, s + 8), 3);
    // Blob 0 starts right after the table; blobs back to back.
    let mut expect = s + 12 + 8 * 3;
    for i in 0..3 {
        let a = le32(&bytes, s + 12 + 8 * i) as usize - 0xF900_0000;
        let n = le32(&bytes, s + 16 + 8 * i) as usize;
        assert_eq!(a, expect);
        assert_eq!(&bytes[a..a + 4], b"Splc");
        assert_eq!(u16::from_le_bytes([bytes[a + 4], bytes[a + 5]]), 912);
        assert_eq!(u16::from_le_bytes([bytes[a + 6], bytes[a + 7]]), 1140);
        assert_eq!(le32(&bytes, a + 8) as usize + 32, n);
        assert_eq!(bytes[a + 24], 1); // 24-bit packed
        assert_eq!(bytes[a + 26], 1); // byte order
        expect = a + n;
    }
    assert_eq!(expect, bytes.len(), "nothing after the last blob");
}

#[test]
fn compression_is_chosen_per_image_and_decodes_exactly() {
    let (bytes, imgs) = three_image();
    let img = FlashImage::parse(&bytes).unwrap();
    let blobs: Vec<_> = img.blobs().collect();
    assert_eq!(blobs.len(), 3);
    assert_eq!(blobs[0].header.compression, Compression::FourLine);
    assert_eq!(blobs[0].header.byte_count as usize, 4 * 2736);
    assert_eq!(blobs[1].header.compression, Compression::Rle);
    assert_eq!(blobs[2].header.compression, Compression::None);
    assert_eq!(blobs[2].header.byte_count as usize, 1140 * 2736);
    for (b, px) in blobs.iter().zip(&imgs) {
        let mut out = vec![0u8; b.header.decoded_len()];
        b.decode_into(&mut out).unwrap();
        assert!(out == to_brg(px), "blob {} decodes to the original pixels", b.index);
    }
    // Compressed RLE data is padded to 16 bytes.
    assert_eq!(blobs[1].header.byte_count % 16, 0);
}

#[test]
fn forced_compressions_round_trip() {
    let px = bands();
    let c = Composite::from_rgb(W, H, &px).unwrap();
    for comp in [Compression::None, Compression::Rle] {
        let bytes =
            minimal_image(&SyntheticOptions::default(), &[c], CompressionChoice::Force(comp))
                .unwrap();
        let img = FlashImage::parse(&bytes).unwrap();
        let b = img.blobs().next().unwrap();
        assert_eq!(b.header.compression, comp);
        let mut out = vec![0u8; b.header.decoded_len()];
        b.decode_into(&mut out).unwrap();
        assert!(out == to_brg(&px));
    }
    let err = minimal_image(
        &SyntheticOptions::default(),
        &[c],
        CompressionChoice::Force(Compression::FourLine),
    )
    .unwrap_err();
    assert_eq!(err, ImageError::NotFourLinePeriodic { row: 3 });
}

#[test]
fn parse_then_build_without_change_is_identical() {
    let (bytes, _) = three_image();
    let img = FlashImage::parse(&bytes).unwrap();
    let out = ImageBuilder::from_image(&img).build().unwrap();
    assert!(out == bytes);
    // Re-encoding every image from its decoded pixels gives the same bytes too.
    let mut b = ImageBuilder::from_image(&img);
    for blob in img.blobs() {
        let mut brg = vec![0u8; blob.header.decoded_len()];
        blob.decode_into(&mut brg).unwrap();
        let c = Composite::from_brg(W, H, &brg).unwrap();
        b.replace_splash(blob.index as usize, &c, CompressionChoice::Auto).unwrap();
    }
    assert!(b.build().unwrap() == bytes);
}

#[test]
fn replacing_one_image_changes_only_the_splash_block() {
    let (bytes, _) = three_image();
    let img = FlashImage::parse(&bytes).unwrap();
    let mut b = ImageBuilder::from_image(&img);
    let px = stripes(18.0);
    b.replace_splash(1, &Composite::from_rgb(W, H, &px).unwrap(), CompressionChoice::Auto).unwrap();
    let out = b.build().unwrap();
    let sb = img.splash_block().offset as usize;
    assert_eq!(&out[..sb], &bytes[..sb]);
    let new = FlashImage::parse(&out).unwrap();
    let blobs: Vec<_> = new.blobs().collect();
    assert_eq!(blobs[1].header.compression, Compression::FourLine);
    let mut dec = vec![0u8; blobs[1].header.decoded_len()];
    blobs[1].decode_into(&mut dec).unwrap();
    assert!(dec == to_brg(&px));
    // Image 2 moved but holds the same bytes.
    assert_eq!(blobs[2].bytes, img.blob(2).unwrap().unwrap().bytes);
}

/// RLE golden bytes for a 5×2 image (line length 15 → RLE lines padded to 4 bytes):
/// row 0 = A A A B C, row 1 = D D D D D.
#[test]
fn rle_golden_bytes() {
    let a = 0x0011_2233u32; // R=11 G=22 B=33 → stored B,R,G = 33 11 22
    let bb = 0x0044_5566;
    let c = 0x0077_8899;
    let d = 0x00AA_BBCC;
    let px = [a, a, a, bb, c, d, d, d, d, d];
    let img = Composite::from_rgb(5, 2, &px).unwrap();
    let mut out = [0u8; 64];
    let (n, comp) = img.encode_blob(CompressionChoice::Force(Compression::Rle), &mut out).unwrap();
    assert_eq!(comp, Compression::Rle);
    let data = &out[32..n];
    #[rustfmt::skip]
    let expect: &[u8] = &[
        0x03, 0x33, 0x11, 0x22,             // run of 3 × A
        0x00, 0x02, 0x66, 0x44, 0x55, 0x99, 0x77, 0x88, // literal B, C
        0x00, 0x00,                         // end of line (offset 14 → pad to 16)
        0x00, 0x00,
        0x05, 0xCC, 0xAA, 0xBB,             // run of 5 × D
        0x00, 0x00,                         // end of line (offset 22 → pad to 24)
        0x00, 0x00,
        0x00, 0x01,                         // end of image (offset 26 → pad to 32)
        0, 0, 0, 0, 0, 0,
    ];
    assert_eq!(data, expect);
    // Header: 'Splc', 5, 2, byte count 32, compression 1.
    assert_eq!(&out[0..4], b"Splc");
    assert_eq!(le32(&out, 8), 32);
    assert_eq!(out[25], 1);
    // Raw would be 2 × line length 16 = 32: not smaller, so Auto picks… RLE 32 vs raw 32 → raw.
    assert_eq!(line_length(5), 16);
    assert_eq!(img.resolve(CompressionChoice::Auto).unwrap(), (Compression::None, 32));
}

#[test]
fn startup_sequence_round_trip_with_two_entry_swap() {
    let base = base_image(&SyntheticOptions::default());
    let img = FlashImage::parse(&base).unwrap();
    // TI defaults as documented in §4.5.
    let cfg = img.config();
    assert_eq!(cfg.led_currents(), [0x97, 0x78, 0x7D]);
    let (mut il, mut en) = ([0u8; 256], [SeqEntry::default(); 1824]);
    let s = cfg.startup(&mut il, &mut en).unwrap();
    assert_eq!((s.exposure_us, s.period_us, s.trigger_mode, s.source), (500_000, 500_000, 1, 3));
    assert_eq!(s.entries.len(), 3);
    assert_eq!(s.entries[0].lut, [0x00, 0x18, 0x06]);
    assert_eq!(s.image_lut, &[1]);

    let entries: Vec<SeqEntry> = (0..6u8)
        .map(|k| SeqEntry {
            lut: [(k % 3) << 2, 0x28, if k % 3 == 0 { 4 } else { 0 }],
            ..Default::default()
        })
        .collect();
    let seq = StartupSequence {
        pattern_mode: true,
        autostart: true,
        source: 3,
        trigger_mode: 1,
        exposure_us: 50_000,
        period_us: 50_000,
        repeat: true,
        num_patterns: 6,
        image_lut: &[5, 6],
        entries: &entries,
    };
    let mut b = ImageBuilder::from_image(&img);
    b.set_startup(&seq).unwrap();
    let out = b.build().unwrap();
    let new = FlashImage::parse(&out).unwrap();
    let (off, _) = new.config_region();
    let o = off as usize;
    // Stored: DISPMODE 1 @37, exposure @156, NUM_LUT_ENTRIES N-1 @168, SPLASHLUT reversed @176.
    assert_eq!(out[o + 37], 1);
    assert_eq!(le32(&out, o + 156), 50_000);
    assert_eq!(u16::from_le_bytes([out[o + 168], out[o + 169]]), 5);
    assert_eq!(&out[o + 176..o + 178], &[6, 5]);
    // SEQPATLUT entry 1 at 432 + 16: reserved byte 0, then the three LUT bytes.
    assert_eq!(&out[o + 448..o + 452], &[0, 0x04, 0x28, 0x00]);
    let back = new.config().startup(&mut il, &mut en).unwrap();
    assert_eq!(back, seq);
}

#[test]
fn startup_sequence_limits_are_enforced() {
    let base = base_image(&SyntheticOptions::default());
    let img = FlashImage::parse(&base).unwrap();
    let entries = vec![SeqEntry::default(); 129];
    let seq = StartupSequence {
        pattern_mode: true,
        autostart: false,
        source: 3,
        trigger_mode: 1,
        exposure_us: 1,
        period_us: 1,
        repeat: true,
        num_patterns: 1,
        image_lut: &[0],
        entries: &entries,
    };
    let mut b = ImageBuilder::from_image(&img);
    let e = b.set_startup(&seq).unwrap_err();
    assert_eq!(e.to_string(), "startup sequence: pattern LUT entries is 129, allowed 1..=128");
    // Variable-exposure mode allows 1824.
    let seq = StartupSequence { trigger_mode: 3, ..seq };
    b.set_startup(&seq).unwrap();
}

#[test]
fn malformed_images_name_offset_and_field() {
    let (bytes, _) = three_image();
    let img = FlashImage::parse(&bytes).unwrap();
    let blob = img.blob(2).unwrap().unwrap();
    let mut bad = bytes.clone();
    bad[blob.offset as usize..blob.offset as usize + 4].fill(0);
    let e = FlashImage::parse(&bad).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "splash blob 2 at 0x{:X}: header signature is 0x00000000, expected 'Splc'",
            blob.offset
        )
    );
    let mut bad = bytes.clone();
    bad[0x20000] = 0;
    assert_eq!(
        FlashImage::parse(&bad).unwrap_err().to_string(),
        "flash table at 0x20000: signature is 0x01234500, expected 0x01234567"
    );
    let mut bad = bytes.clone();
    bad[blob.offset as usize + 25] = 2;
    assert_eq!(
        FlashImage::parse(&bad).unwrap_err().to_string(),
        format!(
            "splash blob 2 at 0x{:X}: compression is 2, expected 0 (none), 1 (RLE) or 4 (4-line)",
            blob.offset
        )
    );
    // Corrupt the RLE stream of blob 1: its end-of-image marker.
    let rle = img.blob(1).unwrap().unwrap();
    let mut bad = bytes.clone();
    let data_end = rle.offset as usize + rle.bytes.len();
    let eoi = (rle.offset as usize + 32..data_end)
        .rev()
        .find(|&i| bad[i] == 1 && bad[i - 1] == 0)
        .unwrap();
    bad[eoi] = 0x00;
    let msg = FlashImage::parse(&bad).unwrap_err().to_string();
    assert!(
        msg.starts_with(&format!("splash blob 1 at 0x{:X}: RLE data at data offset", rle.offset)),
        "{msg}"
    );
}

#[test]
fn truncation_at_every_structural_offset_is_an_error_not_a_panic() {
    let small: Vec<u32> = (0..64 * 8).map(|i| if i % 3 == 0 { 0xFF } else { 0 }).collect();
    let c = Composite::from_rgb(64, 8, &small).unwrap();
    let bytes =
        minimal_image(&SyntheticOptions::default(), &[c, c], CompressionChoice::Auto).unwrap();
    FlashImage::parse(&bytes).unwrap();
    let start = 0x20000 - 8;
    for len in start..bytes.len() {
        assert!(FlashImage::parse(&bytes[..len]).is_err(), "length {len}");
    }
}

#[test]
fn blob_never_straddles_the_cs1_cs2_boundary() {
    // Raw 912x1140 images are 3 119 072 bytes; the sixth one would cross 16 MiB.
    let px = noise(3);
    let c = Composite::from_rgb(W, H, &px).unwrap();
    let imgs = [c; 6];
    let bytes = minimal_image(
        &SyntheticOptions::default(),
        &imgs,
        CompressionChoice::Force(Compression::None),
    )
    .unwrap();
    let img = FlashImage::parse(&bytes).unwrap();
    let blobs: Vec<_> = img.blobs().collect();
    let prev_end = blobs[4].offset as usize + blobs[4].bytes.len();
    assert!(prev_end < 0x100_0000 && prev_end + blobs[5].bytes.len() > 0x100_0000);
    assert_eq!(blobs[5].offset, 0x100_0000, "moved to 0xFA000000");
    assert!(bytes[prev_end..0x100_0000].iter().all(|&b| b == 0xFF), "gap filled with 0xFF");
}

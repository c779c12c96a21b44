//! `fringe dlp sequence` end to end: composites written from a pattern folder and read back
//! bit plane by bit plane, a plan refused before any device is opened, and a dry run against
//! the emulator whose pattern-LUT message matches TI's transcript.

use std::process::{Command, Output};

use fringe_firmware::sequence::BitDepth;
use fringe_firmware::sequence::composite::{self, DMD_HEIGHT, DMD_WIDTH};

fn fringe(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fringe")).args(args).output().expect("run fringe")
}

/// 4-bit level of pattern `k` at pixel (x, y).
fn level(k: usize, x: usize, y: usize) -> u8 {
    ((x / 7 + y * 3 + k * 5) % 16) as u8
}

#[test]
fn capture_composites_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    for k in 0..6 {
        let name = format!("p{k}.png");
        let img = image::GrayImage::from_fn(DMD_WIDTH as u32, DMD_HEIGHT as u32, |x, y| {
            // 8-bit values that quantise exactly to 4-bit levels (v = 17·L).
            image::Luma([level(k, x as usize, y as usize) * 17])
        });
        img.save(dir.path().join(&name)).unwrap();
        files.push(format!("\"{name}\""));
    }
    let toml = format!(
        "[pattern]\nwidth = 912\nheight = 1140\norientation = \"vertical\"\nsteps = 6\n\
         frequencies = [1]\nshift = 1\n[images]\nfiles = [{}]\n",
        files.join(", ")
    );
    std::fs::write(dir.path().join("capture.toml"), toml).unwrap();
    let capture = dir.path().to_str().unwrap();
    let o = fringe(&[
        "dlp",
        "sequence",
        "--capture",
        capture,
        "--bit-depth",
        "4",
        "--exposure-us",
        "2000",
        "--trigger",
        "internal",
        "--source",
        "flash",
        "--image-start",
        "2",
        "--dither",
        "round",
        "--plan-only",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bmp_path = dir.path().join("composites").join("image_002.bmp");
    let bmp = std::fs::read(&bmp_path).unwrap();
    assert_eq!(&bmp[..2], b"BM");
    assert_eq!(u16::from_le_bytes([bmp[28], bmp[29]]), 24, "24-bit BMP");
    let from_bmp = image::open(&bmp_path).unwrap().to_rgb8();
    let from_png =
        image::open(dir.path().join("composites").join("image_002.png")).unwrap().to_rgb8();
    assert_eq!(from_bmp, from_png);
    let words: Vec<u32> =
        from_bmp.pixels().map(|p| composite::rgb_to_word([p[0], p[1], p[2]])).collect();
    let depth = BitDepth::new(4).unwrap();
    for k in 0..6 {
        let mut out = vec![0u8; words.len()];
        composite::extract(depth, k as u8, &words, &mut out).unwrap();
        for (i, &v) in out.iter().enumerate().step_by(997) {
            assert_eq!(v, level(k, i % DMD_WIDTH, i / DMD_WIDTH), "pattern {k} pixel {i}");
        }
    }
    // Pattern 2 of 4-bit sits in R3–R0: the red byte's low nibble.
    let p = from_bmp.get_pixel(7 * 3, 0);
    assert_eq!(p[0] & 0x0F, level(2, 21, 0));
}

#[test]
fn refuses_before_opening_a_device() {
    // 5000 µs is below the 8-bit minimum: refused with the reason, no device opened
    // (the default device is the real projector, absent here).
    let o = fringe(&[
        "dlp",
        "sequence",
        "--count",
        "12",
        "--bit-depth",
        "8",
        "--exposure-us",
        "5000",
        "--trigger",
        "internal",
        "--source",
        "flash",
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("8333"), "{err}");
    assert!(err.contains("refusing to send"), "{err}");
}

#[test]
fn sends_to_the_emulator_in_a_dry_run() {
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("seq.jsonl");
    let o = fringe(&[
        "dlp",
        "sequence",
        "--count",
        "32",
        "--bit-depth",
        "1",
        "--exposure-us",
        "1000",
        "--period-us",
        "1500",
        "--trigger",
        "external-positive",
        "--trigger-first-only",
        "--source",
        "flash",
        "--led",
        "blue",
        "--image-start",
        "5",
        "--device",
        "emulator",
        "--dry-run",
        "--transcript",
        t.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&t).unwrap();
    // The pattern LUT data message of TI's transcript (first report after flags and
    // sequence byte: 98-byte length, 0x1A34, the entries); the bring-up messages before
    // it shift the sequence byte.
    assert!(text.contains("6200341a014106074102"), "LUT message missing");
    assert!(text.contains("\"0x1a24\""));
}

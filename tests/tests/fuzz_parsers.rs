//! Property test of every parser of user input or device replies: random bytes and random
//! mutations of valid inputs (capture descriptions and folders, rig files, firmware images and
//! splash blobs, transcripts, HID reports) never panic, never take over 1 s for one case, and the
//! whole run stays under 1 GB. Seeded (fixed ChaCha seeds), so a failure is reproducible; the
//! seeds of the valid inputs are in `tests/corpus/` and `tests/transcripts/`. Over 10⁶ cases.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use fringe_firmware::image::sanity::check_plausible;
use fringe_firmware::image::synthetic::{SyntheticOptions, base_image};
use fringe_firmware::image::{FlashImage, Place, SplashHeader};
use fringe_protocol::frame::{ReplyAssembler, parse_reply};
use fringe_protocol::{Direction, Message, MessageAssembler};
use fringe_recon::{CaptureSpec, Rig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Longest one case may take.
const CASE_LIMIT: Duration = Duration::from_secs(1);

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus")
}

/// One random mutation of `seed`: bit flips, byte overwrites with boundary values, inserted,
/// deleted or duplicated runs, truncation; or, one time in eight, random bytes.
fn mutate(rng: &mut ChaCha8Rng, seed: &[u8]) -> Vec<u8> {
    if rng.random_ratio(1, 8) {
        let n = rng.random_range(0..512);
        return (0..n).map(|_| rng.random()).collect();
    }
    let mut b = seed.to_vec();
    for _ in 0..rng.random_range(1..6) {
        let len = b.len().max(1);
        let at = rng.random_range(0..len);
        match rng.random_range(0..7) {
            0 if !b.is_empty() => {
                let i = at % b.len();
                b[i] ^= 1 << rng.random_range(0..8);
            }
            1 if !b.is_empty() => {
                const EDGE: [u8; 8] = [0, 0xFF, 0x7F, 0x80, b'9', b'-', b'"', b'\n'];
                let i = at % b.len();
                b[i] = EDGE[rng.random_range(0..EDGE.len())];
            }
            2 => {
                let n = rng.random_range(1..16);
                let ins: Vec<u8> = (0..n).map(|_| rng.random()).collect();
                b.splice(at.min(b.len())..at.min(b.len()), ins);
            }
            3 if !b.is_empty() => {
                let end = (at + rng.random_range(1..64)).min(b.len());
                b.drain(at.min(end)..end);
            }
            4 if !b.is_empty() => {
                let end = (at + rng.random_range(1..32)).min(b.len());
                let run = b[at.min(end)..end].to_vec();
                b.splice(at.min(b.len())..at.min(b.len()), run);
            }
            5 => b.truncate(at),
            _ if b.len() >= 4 => {
                let v = [0u32, u32::MAX, 0x8000_0000, 65535, 1140, 913][rng.random_range(0..6)];
                let at = at.min(b.len() - 4);
                b[at..at + 4].copy_from_slice(&v.to_le_bytes());
            }
            _ => {}
        }
    }
    b
}

/// Runs `cases` cases of `check` on inputs from `make`, each under [`CASE_LIMIT`].
fn property(
    name: &str,
    seed: u64,
    cases: usize,
    mut make: impl FnMut(&mut ChaCha8Rng) -> Vec<u8>,
    mut check: impl FnMut(&[u8]),
) -> usize {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for i in 0..cases {
        let input = make(&mut rng);
        let t = Instant::now();
        check(&input);
        let took = t.elapsed();
        assert!(took < CASE_LIMIT, "{name} case {i} (seed {seed}) took {took:?}");
    }
    cases
}

fn capture_text(bytes: &[u8]) {
    let _ = CaptureSpec::parse(&String::from_utf8_lossy(bytes), Path::new("capture.toml"));
}

fn rig_text(bytes: &[u8]) {
    let _ = Rig::parse(&String::from_utf8_lossy(bytes), Path::new("rig.toml"));
}

/// The old `parse_message` fuzz target: OUT reports reassembled, decoded, re-encoded equal.
fn protocol_messages(data: &[u8]) {
    let mut asm = MessageAssembler::new();
    for chunk in data.chunks(64) {
        if let Ok(Some(frame)) = asm.push(chunk)
            && let Ok(msg) = Message::from_frame(&frame)
        {
            let again = msg.to_frame(frame.flags(), frame.seq()).expect("re-encode");
            assert_eq!(again.as_bytes(), frame.as_bytes(), "{msg:?}");
            let _ = msg.parse_reply(frame.payload());
        }
    }
    if data.len() >= 3 {
        let code = u16::from_le_bytes([data[0], data[1]]);
        for dir in [Direction::Read, Direction::Write] {
            for c in [code, 0x1A00 | u16::from(data[2]), u16::from(data[2])] {
                if let Ok(m) = Message::decode(dir, c, &data[3..]) {
                    let mut buf = [0u8; 512];
                    let n = m.encode_payload(&mut buf).expect("encode");
                    assert_eq!(&buf[..n], &data[3..], "{m:?}");
                }
            }
        }
    }
}

/// The old `parse_reply` fuzz target: IN reports reassembled and parsed as every read's reply.
fn protocol_replies(data: &[u8]) {
    let _ = parse_reply(&data[..data.len().min(64)]);
    let mut asm = ReplyAssembler::new();
    for chunk in data.chunks(64) {
        if let Ok(Some(reply)) = asm.push(chunk) {
            let _ = reply.check(true);
            let bytes = reply.data();
            let code =
                u16::from_le_bytes([*data.first().unwrap_or(&0), *data.get(1).unwrap_or(&0x1A)]);
            for c in [code, 0x1A34, 0x0015, 0x1AFF, 0x0205, 0x1A1A, 0x0B01, 0x1A3E] {
                if let Ok(req) = Message::decode(Direction::Read, c, &[]) {
                    let _ = req.parse_reply(bytes);
                }
            }
        }
    }
}

/// Transcript text through the reader, and every OUT record's bytes through the assembler.
fn transcript(bytes: &[u8]) {
    let Ok(records) = fringe_rig::transcript::read(std::io::Cursor::new(bytes), "t.jsonl") else {
        return;
    };
    let mut asm = MessageAssembler::new();
    for r in records {
        if let fringe_rig::transcript::Record::Out(o) = r
            && let Ok(hex) = fringe_rig::transcript::report_from_hex(&o.hex)
            && let Ok(Some(frame)) = asm.push(&hex)
        {
            let _ = Message::from_frame(&frame);
        }
    }
}

/// The old `parse_image` fuzz target plus the plausibility checks: a parsed image's blobs decode
/// within their stated size, which the checks bound to the DMD before anything is allocated.
fn firmware_image(img: &[u8]) {
    let Ok(p) = FlashImage::parse(img) else { return };
    let _ = p.check_table();
    let mut too_large = false;
    check_plausible(&p, |f| too_large |= f.is_error());
    if too_large {
        return;
    }
    let mut out = Vec::new();
    for blob in p.blobs() {
        assert!(blob.header.decoded_len() <= 912 * 1140 * 3);
        out.resize(blob.header.decoded_len(), 0);
        let _ = blob.decode_into(&mut out);
    }
}

/// The old `decode_splash` fuzz target: header, then a bounded decode.
fn splash_blob(data: &[u8]) {
    let place = Place::SplashBlob { index: 0, offset: 0 };
    let Ok(h) = SplashHeader::parse(data, place) else { return };
    if fringe_firmware::image::sanity::check_splash(0, &h).is_some_and(|f| f.is_error()) {
        return;
    }
    let body = &data[32..];
    if h.decode(body, None, place).is_ok() {
        let mut px = vec![0u8; h.decoded_len()];
        h.decode(body, Some(&mut px), place).expect("validated stream decodes");
    }
}

/// Peak resident memory of this process, bytes (Linux `VmHWM`).
fn peak_rss() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

#[test]
fn parsers_survive_random_and_mutated_input() {
    let capture = std::fs::read(corpus_dir().join("capture.toml")).expect("seed corpus");
    let rig = fringe_sim::setup::default_rig(64, 48).to_toml().into_bytes();
    let transcripts: Vec<Vec<u8>> = std::fs::read_dir(corpus_dir().join("../transcripts"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "jsonl"))
        .map(|p| std::fs::read(p).unwrap())
        .collect();
    assert!(!transcripts.is_empty());
    let base = base_image(&SyntheticOptions {
        app_code_len: 16,
        tag: b"fuzz",
        ..SyntheticOptions::default()
    });
    let splash_at = base.len() - 12;
    let reports: Vec<u8> = transcripts[0].iter().copied().take(4096).collect();

    let mut total = 0;
    total += property("capture.toml", 1, 300_000, |r| mutate(r, &capture), capture_text);
    total += property("rig.toml", 2, 200_000, |r| mutate(r, &rig), rig_text);
    total += property(
        "transcript",
        3,
        60_000,
        |r| {
            let t = &transcripts[r.random_range(0..transcripts.len())];
            // One window of lines keeps each case small.
            let start = r.random_range(0..t.len().max(1));
            let start = t[..start].iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
            mutate(r, &t[start..(start + 2048).min(t.len())])
        },
        transcript,
    );
    total += property("protocol messages", 4, 200_000, |r| mutate(r, &reports), protocol_messages);
    total += property("protocol replies", 5, 150_000, |r| mutate(r, &reports), protocol_replies);
    total += property(
        "firmware image",
        6,
        40_000,
        |r| {
            let mut img = base[..splash_at].to_vec();
            img.extend(mutate(r, &base[splash_at..]));
            img
        },
        firmware_image,
    );
    let mut header =
        SplashHeader::new(912, 4, fringe_firmware::image::Compression::None, 0).to_bytes().to_vec();
    header.extend(std::iter::repeat_n(0x5A, 64));
    total += property("splash blob", 7, 100_000, |r| mutate(r, &header), splash_blob);
    assert!(total >= 1_000_000, "{total} cases");
    if let Some(peak) = peak_rss() {
        assert!(peak < 1 << 30, "peak memory {peak} bytes");
    }
}

#[test]
fn capture_folders_survive_mutated_frames_and_descriptions() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let spec = CaptureSpec {
        pattern: fringe_recon::PatternSpec::dlp4500(&[73, 64, 56], 3),
        images: fringe_recon::capture::ImagesSpec {
            files: (0..9).map(|i| format!("f{i}.png")).collect(),
        },
        gray: None,
    };
    let text = spec.to_toml().into_bytes();
    let mut png = std::io::Cursor::new(Vec::new());
    image::GrayImage::from_fn(8, 4, |x, y| image::Luma([(x * 30 + y) as u8]))
        .write_to(&mut png, image::ImageFormat::Png)
        .unwrap();
    let png = png.into_inner();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    for i in 0..400 {
        for k in 0..9 {
            let bytes = if rng.random_ratio(1, 4) { mutate(&mut rng, &png) } else { png.clone() };
            std::fs::write(dir.join(format!("f{k}.png")), bytes).unwrap();
        }
        let toml = if rng.random_ratio(1, 3) { mutate(&mut rng, &text) } else { text.clone() };
        std::fs::write(dir.join("capture.toml"), toml).unwrap();
        let t = Instant::now();
        if let Ok(spec) = CaptureSpec::load(dir) {
            let _ = fringe_recon::frames::load_frames(dir, &spec, |_| {});
        }
        assert!(t.elapsed() < CASE_LIMIT, "case {i} took {:?}", t.elapsed());
    }
}

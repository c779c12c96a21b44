//! `fringe firmware …` end to end: new → info → extract → build from a `fringe patterns`
//! folder → flash to the emulator → the flashed bytes parse back to the same images.

use std::path::Path;
use std::process::Command;

fn fringe(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_fringe")).args(args).output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn ok(args: &[&str]) -> String {
    let (success, out, err) = fringe(args);
    assert!(success, "fringe {args:?} failed:\n{out}\n{err}");
    out
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

#[test]
fn new_info_extract() {
    let dir = tempfile::tempdir().unwrap();
    let img = dir.path().join("min.bin");
    ok(&["firmware", "new", p(&img)]);
    let info = ok(&["firmware", "info", p(&img)]);
    assert!(info.contains("flash table @0x20000: version 0x13"), "{info}");
    assert!(info.contains("splash block @0x27970: 1 images"), "{info}");
    assert!(info.contains("4-line      912x1140"), "{info}");
    assert!(info.contains("default sequence: video mode"), "{info}");
    let out = dir.path().join("png");
    ok(&["firmware", "extract", p(&img), p(&out)]);
    let png = image::open(out.join("splash_000.png")).unwrap().to_rgb8();
    assert_eq!(png.dimensions(), (912, 1140));
    // Default image: cos stripes of period 36 in all channels; x = 0 → 255, x = 18 → 0.
    assert_eq!(png.get_pixel(0, 500).0, [255, 255, 255]);
    assert_eq!(png.get_pixel(18, 7).0, [0, 0, 0]);
}

#[test]
fn malformed_image_is_refused_with_offset_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let img = dir.path().join("min.bin");
    ok(&["firmware", "new", p(&img)]);
    let mut bytes = std::fs::read(&img).unwrap();
    bytes[0x27984] = 0; // first byte of blob 0's "Splc"
    std::fs::write(&img, &bytes).unwrap();
    let (success, _, err) = fringe(&["firmware", "info", p(&img)]);
    assert!(!success);
    assert!(
        err.contains("splash blob 0 at 0x27984: header signature is 0x636C7000, expected 'Splc'"),
        "{err}"
    );
    let (success, _, err) = fringe(&["firmware", "flash", p(&img), "--device", "emulator"]);
    assert!(!success);
    assert!(err.contains("image refused"), "{err}");
}

#[test]
fn build_from_patterns_and_flash_to_emulator() {
    let dir = tempfile::tempdir().unwrap();
    let pats = dir.path().join("pats");
    ok(&["patterns", "--out", p(&pats), "--frequencies", "70,64,59", "--steps", "4"]);
    let base = dir.path().join("base.bin");
    ok(&["firmware", "new", p(&base)]);
    let new = dir.path().join("new.bin");
    let out = ok(&[
        "firmware",
        "build",
        "--base",
        p(&base),
        "--capture",
        p(&pats),
        "--bit-depth",
        "8",
        "--exposure-us",
        "50000",
        "--out",
        p(&new),
    ]);
    assert!(out.contains("default sequence: 12 patterns of 8 bit"), "{out}");
    let info = ok(&["firmware", "info", p(&new)]);
    assert!(info.contains(": 4 images"), "{info}");
    assert!(info.contains("default sequence: pattern mode, autostart on, source flash, trigger mode 1, exposure 50000 µs, period 50000 µs"), "{info}");
    assert!(info.contains("image LUT: 0 1 2 3"), "{info}");
    // Pattern 4 = image 1, pattern number 1 (red planes), buffer swap only on k % 3 == 0.
    assert!(
        info.contains("LUT   3: pattern  0, 8 bit, LEDs RGB, trigger internal, buffer swap"),
        "{info}"
    );
    assert!(info.contains("LUT   4: pattern  1, 8 bit, LEDs RGB, trigger internal\n"), "{info}");

    // Flash to the emulator and keep its flash; it must parse back to the same images.
    let emu = dir.path().join("emu.bin");
    let out = ok(&[
        "firmware",
        "flash",
        p(&new),
        "--device",
        "emulator",
        "--emulator-flash-out",
        p(&emu),
    ]);
    assert!(out.contains("verified"), "{out}");
    assert!(out.contains("link limit = downloaded bytes / 64 B per ms"), "{out}");
    let a = std::fs::read(&new).unwrap();
    let b = std::fs::read(&emu).unwrap();
    assert!(a[0x20000..] == b[0x20000..]);
    let x1 = dir.path().join("x1");
    let x2 = dir.path().join("x2");
    ok(&["firmware", "extract", p(&new), p(&x1)]);
    ok(&["firmware", "extract", p(&emu), p(&x2)]);
    for i in 0..4 {
        let f = format!("splash_{i:03}.png");
        let i1 = image::open(x1.join(&f)).unwrap().to_rgb8();
        let i2 = image::open(x2.join(&f)).unwrap().to_rgb8();
        assert!(i1 == i2, "{f}");
    }
    // Pattern 4 (frequency 64, step 1) is the red channel of image 1.
    let pat4 = image::open(
        pats.join(
            std::fs::read_dir(&pats)
                .unwrap()
                .filter_map(|e| e.ok())
                .map(|e| e.file_name())
                .filter(|n| n.to_string_lossy().ends_with(".png"))
                .map(|n| n.to_string_lossy().into_owned())
                .collect::<std::collections::BTreeSet<_>>()
                .into_iter()
                .nth(4)
                .unwrap(),
        ),
    )
    .unwrap()
    .to_luma8();
    let img1 = image::open(x2.join("splash_001.png")).unwrap().to_rgb8();
    for x in [0u32, 13, 500, 911] {
        assert_eq!(img1.get_pixel(x, 77).0[0], pat4.get_pixel(x, 77).0[0], "x {x}");
    }

    // Second flash onto that flash: nothing to rewrite. Verify-only passes.
    let out =
        ok(&["firmware", "flash", p(&new), "--device", "emulator", "--emulator-flash", p(&emu)]);
    assert!(out.contains("0 written (0 erased), 1 unchanged"), "{out}");
    ok(&[
        "firmware",
        "flash",
        p(&new),
        "--device",
        "emulator",
        "--emulator-flash",
        p(&emu),
        "--verify-only",
    ]);
    let (success, _, err) = fringe(&[
        "firmware",
        "flash",
        p(&base),
        "--device",
        "emulator",
        "--emulator-flash",
        p(&emu),
        "--verify-only",
    ]);
    assert!(!success && err.contains("verify: 1 of 1 sectors differ"), "{err}");

    // Dry run with a transcript: TI's routine, recorded.
    let t = dir.path().join("t.jsonl");
    ok(&[
        "firmware",
        "flash",
        p(&new),
        "--device",
        "emulator",
        "--full",
        "--dry-run",
        "--transcript",
        p(&t),
    ]);
    let text = std::fs::read_to_string(&t).unwrap();
    assert!(text.lines().nth(1).unwrap().contains("\"cmd\":\"0x3001\""));
    assert!(text.contains("\"cmd\":\"0x0025\"") && text.contains("\"cmd\":\"0x0030\""));
}

/// `build` lays splash images out on the flash's 128 KiB sectors (PROTOCOL.md §5, M29W128GL)
/// and says what the padding costs; `--layout packed` is TI's back-to-back layout. A change of
/// one fringe frequency then rewrites one sector of a TI-sized image.
#[test]
fn build_lays_splash_images_out_on_sectors() {
    let dir = tempfile::tempdir().unwrap();
    let pats = dir.path().join("pats");
    ok(&["patterns", "--out", p(&pats), "--frequencies", "70,64,59", "--steps", "4"]);
    let base = dir.path().join("base.bin");
    // Splash block at 0x15F170, 3 728 bytes short of the sector boundary 0x160000.
    ok(&["firmware", "new", p(&base), "--app-code-bytes", "1276416"]);
    assert!(ok(&["firmware", "info", p(&base)]).contains("splash block @0x15F170"));
    let build = |pats: &Path, out: &Path, layout: &[&str]| {
        let args = ["firmware", "build", "--base", p(&base), "--capture", p(pats)];
        let rest = ["--exposure-us", "50000", "--out", p(out)];
        ok(&[&args[..], &rest[..], layout].concat())
    };
    let new = dir.path().join("new.bin");
    let out = build(&pats, &new, &[]);
    assert!(
        out.contains("layout sectors: splash block @0x160000 (moved from 0x15F170 to a sector boundary); 3728 bytes of 0xFF padding"),
        "{out}"
    );
    let info = ok(&["firmware", "info", p(&new)]);
    assert!(info.contains("splash block @0x160000: 4 images"), "{info}");
    assert_eq!(info.matches("(0.4% of raw); sector 0x160000\n").count(), 4, "{info}");
    assert!(info.contains("0 of 4 images span one sector more than their size needs"), "{info}");
    let packed = dir.path().join("packed.bin");
    build(&pats, &packed, &["--layout", "packed"]);
    let info = ok(&["firmware", "info", p(&packed)]);
    assert!(info.contains("splash block @0x15F170: 4 images"), "{info}");
    assert!(info.contains("1 of 4 images span one sector more than their size needs"), "{info}");

    // Flash it, then the same set with the third frequency changed: one sector rewritten.
    let emu = dir.path().join("emu.bin");
    let args = ["firmware", "flash", p(&new), "--device", "emulator", "--emulator-flash-out"];
    ok(&[&args[..], &[p(&emu)]].concat());
    let pats2 = dir.path().join("pats2");
    ok(&["patterns", "--out", p(&pats2), "--frequencies", "70,64,61", "--steps", "4"]);
    let new2 = dir.path().join("new2.bin");
    build(&pats2, &new2, &[]);
    let args = ["firmware", "flash", p(&new2), "--device", "emulator", "--emulator-flash"];
    let out = ok(&[&args[..], &[p(&emu)]].concat());
    assert!(out.contains("11 sectors, 1 written (1 erased), 10 unchanged"), "{out}");
}

/// One item of a recorded transcript, decoded independently of the crate's decoder.
#[derive(Debug)]
enum Item {
    /// A message: flags, sequence, length field, command, payload, reports used.
    Msg { flags: u8, seq: u8, len: u16, cmd: u16, payload: Vec<u8>, parts: usize },
    /// The first IN report of a reply (flags, data bytes from report byte 4).
    Reply { flags: u8, data: Vec<u8> },
    /// Close + re-open of the device.
    Reconnect,
    /// A wait of the host (seconds).
    Delay(f64),
}

/// Reassembles a transcript (shared format) into messages with the rules of PROTOCOL.md
/// §1.3–1.4: header flags, seq, length LE (= 2 + payload), command LE; 4 + length bytes cut
/// into 64-byte reports, no header repeated.
fn items(path: &Path) -> Vec<Item> {
    use fringe_rig::transcript::{Record, from_hex, read_file};
    let mut out = Vec::new();
    let mut pending: Option<(Vec<u8>, usize, usize)> = None; // bytes, total, parts
    for rec in read_file(path).unwrap() {
        match rec {
            Record::Out(o) => {
                let hex = from_hex(&o.hex).unwrap();
                assert_eq!(hex.len(), 64, "reports are 64 bytes");
                assert_eq!(o.hex, o.canonical_hex, "bytes past the message end are zeros");
                let (mut bytes, total, mut parts) = pending.take().unwrap_or_else(|| {
                    let total = 4 + u16::from_le_bytes([hex[2], hex[3]]) as usize;
                    (Vec::new(), total, 0)
                });
                bytes.extend_from_slice(&hex);
                parts += 1;
                if bytes.len() >= total {
                    out.push(Item::Msg {
                        flags: bytes[0],
                        seq: bytes[1],
                        len: u16::from_le_bytes([bytes[2], bytes[3]]),
                        cmd: u16::from_le_bytes([bytes[4], bytes[5]]),
                        payload: bytes[6..total].to_vec(),
                        parts,
                    });
                } else {
                    pending = Some((bytes, total, parts));
                }
            }
            Record::In(i) if i.reply_continuation != Some(true) => {
                let hex = from_hex(&i.hex).unwrap();
                let n = u16::from_le_bytes([hex[2], hex[3]]) as usize;
                out.push(Item::Reply { flags: hex[0], data: hex[4..4 + n.min(60)].to_vec() });
            }
            Record::Event { name } if name == "reconnect" => out.push(Item::Reconnect),
            Record::Delay { seconds } => out.push(Item::Delay(seconds)),
            _ => {}
        }
    }
    assert!(pending.is_none(), "transcript ends inside a message");
    out
}

/// Walks a transcript against PROTOCOL.md §5, written out here from the fact sheet:
/// 0x3001 (flags 0x00, no payload) · wait 5 s, close, wait 5 s, re-open, wait 5 s · 0x3001 ·
/// 0x0015/0x0C, 0x0015/0x0D (read 0xC0) · wait 1 s · 0x002F 0 (ACK 0x40) · per sector from the
/// one holding 0x20000 to the one holding the file end (128 KiB sectors): 0x0029 address,
/// 0x0028, 0x0015/0x00 polls until bit 3 clears · 0x0029 0x20000 · 0x002C size − 0x20000 ·
/// 0x0025 (flags 0x00) ≤ 504 bytes, full chunks length field 0x01FA in 8 reports · 0x0026
/// (0x00) · polls, checksum read = u32 byte sum · 0x0030 (0x00) 0x02 · wait 5 s, close,
/// wait 5 s, re-open. `compare`: a differential run's checksum probes (0x0029/0x002C/0x0026/
/// 0x0015 only) may sit between 0x002F and the first erase. `waits`: TI's delays recorded.
fn check_section5(path: &Path, image: &[u8], compare: bool, waits: bool) {
    let items = items(path);
    let mut i = 0;
    // Reads must carry sequence 0, writes TI's counter (+1 per write).
    let last_write_seq = std::cell::Cell::new(None::<u8>);
    let check_seq = |i: usize, flags: u8, seq: u8| {
        if flags & 0x80 != 0 {
            assert_eq!(seq, 0, "item {i}: read sequence");
        } else {
            if let Some(s) = last_write_seq.get() {
                assert_eq!(seq, s.wrapping_add(1), "item {i}: write sequence");
            }
            last_write_seq.set(Some(seq));
        }
    };
    let msg = |i: &mut usize, cmd: u16, flags: u8, payload: &[u8]| {
        match &items[*i] {
            Item::Msg { flags: f, seq, len, cmd: c, payload: p, parts } => {
                assert_eq!((*c, *f), (cmd, flags), "item {i}: {:?}", items[*i]);
                assert_eq!(p.as_slice(), payload, "item {i}: 0x{cmd:04X} payload");
                assert_eq!(*len as usize, 2 + p.len(), "item {i}: length field");
                assert_eq!(*parts, (4 + *len as usize).div_ceil(64), "item {i}: reports");
                check_seq(*i, *f, *seq);
            }
            other => panic!("item {i}: expected 0x{cmd:04X}, found {other:?}"),
        }
        *i += 1;
    };
    let reply = |i: &mut usize, flags: u8| -> Vec<u8> {
        match &items[*i] {
            Item::Reply { flags: f, data } => {
                assert_eq!(*f, flags, "item {i}: reply flags (bit 5 = NACK)");
                *i += 1;
                data.clone()
            }
            other => panic!("item {i}: expected a reply, found {other:?}"),
        }
    };
    let delay = |i: &mut usize, s: f64| {
        if waits {
            assert!(matches!(items[*i], Item::Delay(d) if d == s), "item {i}: {:?}", items[*i]);
            *i += 1;
        }
    };
    let reconnect = |i: &mut usize| {
        assert!(matches!(items[*i], Item::Reconnect), "item {i}: {:?}", items[*i]);
        *i += 1;
    };
    let is_poll = |i: usize| match &items[i] {
        Item::Msg { cmd, payload, .. } => *cmd == 0x0015 && payload == &[0x00],
        _ => false,
    };
    let len = image.len();

    msg(&mut i, 0x3001, 0x00, &[]);
    delay(&mut i, 5.0);
    delay(&mut i, 5.0);
    reconnect(&mut i);
    delay(&mut i, 5.0);
    msg(&mut i, 0x3001, 0x00, &[]);
    msg(&mut i, 0x0015, 0xC0, &[0x0C]);
    let d = reply(&mut i, 0xC0);
    assert_eq!(d[6..8], [0x20, 0x00], "manufacturer ID (M29W128GL 0x0020)");
    msg(&mut i, 0x0015, 0xC0, &[0x0D]);
    let d = reply(&mut i, 0xC0);
    assert_eq!(d[6..8], [0x7E, 0x22], "device ID 0x227E");
    assert_eq!(d[0] & 0x08, 0, "idle: no status poll follows");
    delay(&mut i, 1.0);
    msg(&mut i, 0x002F, 0x40, &[0x00]);
    reply(&mut i, 0x40);
    if compare {
        let start = i;
        while !matches!(items[i + 2], Item::Msg { cmd: 0x0028, .. }) {
            if let Item::Msg { cmd, flags, seq, .. } = &items[i] {
                assert!([0x0029, 0x002C, 0x0026, 0x0015].contains(cmd), "probe 0x{cmd:04X}");
                check_seq(i, *flags, *seq);
            }
            i += 1;
        }
        assert!(i > start, "a differential run compares first");
    }
    // Erase, in order, every 128 KiB sector from 0x20000 to the one holding the file end.
    let sectors: Vec<u32> = (1..=((len - 1) / 0x20000) as u32).collect();
    assert!(sectors.len() >= 3, "the fixture spans several sectors");
    for s in sectors {
        msg(&mut i, 0x0029, 0x40, &(s * 0x20000).to_le_bytes());
        reply(&mut i, 0x40);
        msg(&mut i, 0x0028, 0x40, &[]);
        reply(&mut i, 0x40);
        let mut polls = 0;
        loop {
            msg(&mut i, 0x0015, 0xC0, &[0x00]);
            let busy = reply(&mut i, 0xC0)[0] & 0x08 != 0;
            polls += 1;
            if !busy {
                break;
            }
        }
        assert!(polls >= 2, "the erase takes time: busy first");
        assert!(!is_poll(i), "no poll after the status cleared");
    }
    msg(&mut i, 0x0029, 0x40, &0x20000u32.to_le_bytes());
    reply(&mut i, 0x40);
    msg(&mut i, 0x002C, 0x40, &((len - 0x20000) as u32).to_le_bytes());
    reply(&mut i, 0x40);
    let mut sent = Vec::new();
    while let Item::Msg { cmd: 0x0025, flags, len: l, payload, parts, .. } = &items[i] {
        assert_eq!(*flags, 0x00, "download without ACK");
        let rest = len - 0x20000 - sent.len();
        if rest >= 504 {
            assert_eq!((*l, *parts, payload.len()), (0x01FA, 8, 504), "full chunk");
        } else {
            assert_eq!(payload.len(), rest, "last chunk");
        }
        msg(&mut i, 0x0025, 0x00, &payload.clone());
        sent.extend_from_slice(payload);
    }
    assert!(sent == image[0x20000..], "downloaded bytes = file bytes from 0x20000");
    msg(&mut i, 0x0026, 0x00, &[]);
    let mut replies = Vec::new();
    while is_poll(i) {
        msg(&mut i, 0x0015, 0xC0, &[0x00]);
        replies.push(reply(&mut i, 0xC0));
    }
    let n = replies.len();
    assert!(n >= 2, "poll(s) then the checksum read");
    assert!(replies[..n - 2].iter().all(|d| d[0] & 0x08 != 0) && replies[n - 2][0] & 0x08 == 0);
    let sum = image[0x20000..].iter().fold(0u32, |s, &b| s.wrapping_add(b as u32));
    assert_eq!(replies[n - 1][6..10], sum.to_le_bytes(), "device checksum = u32 byte sum");
    msg(&mut i, 0x0030, 0x00, &[0x02]);
    delay(&mut i, 5.0);
    delay(&mut i, 5.0);
    reconnect(&mut i);
    assert_eq!(i, items.len(), "nothing after the re-open: {:?}", &items[i..]);
}

/// `--full`, and `--dry-run` without flags, send PROTOCOL.md §5 message for message (the
/// recording of TI's routine they will be checked against); so does a differential run that
/// finds every sector different, after its comparison.
#[test]
fn flash_transcripts_follow_protocol_section_5() {
    let dir = tempfile::tempdir().unwrap();
    let img = dir.path().join("img.bin");
    let old = dir.path().join("old.bin");
    ok(&["firmware", "new", p(&img), "--app-code-bytes", "300000"]);
    ok(&["firmware", "new", p(&old), "--app-code-bytes", "100000", "--compression", "rle"]);
    let image = std::fs::read(&img).unwrap();
    let t = |name: &str| dir.path().join(name);

    // Dry run, no mode flag: TI's full sequence with TI's waits.
    let out = ok(&["firmware", "flash", p(&img), "--dry-run", "--transcript", p(&t("dry.jsonl"))]);
    assert!(out.contains("Full flash") && out.contains("3 written (3 erased)"), "{out}");
    check_section5(&t("dry.jsonl"), &image, false, true);
    let args = ["firmware", "flash", p(&img), "--dry-run", "--full", "--transcript"];
    ok(&[&args[..], &[p(&t("dry_full.jsonl"))]].concat());
    check_section5(&t("dry_full.jsonl"), &image, false, true);
    // --full on the emulator holding other firmware, recorded (no waits on the emulator).
    ok(&[
        "firmware",
        "flash",
        p(&img),
        "--device",
        "emulator",
        "--emulator-flash",
        p(&old),
        "--full",
        "--record",
        p(&t("full.jsonl")),
    ]);
    check_section5(&t("full.jsonl"), &image, false, false);
    // Differential, every sector different: TI's erase-all and single download after the
    // comparison.
    let args = ["firmware", "flash", p(&img), "--device", "emulator", "--emulator-flash"];
    let out = ok(&[&args[..], &[p(&old), "--record", p(&t("diff.jsonl"))]].concat());
    assert!(out.contains("Differential flash") && out.contains("3 written (3 erased)"), "{out}");
    check_section5(&t("diff.jsonl"), &image, true, false);
    // The walk is strict: the comparison is not part of §5, nor are missing waits.
    let diff = t("diff.jsonl");
    assert!(std::panic::catch_unwind(|| check_section5(&diff, &image, false, false)).is_err());
    let full = t("full.jsonl");
    assert!(std::panic::catch_unwind(|| check_section5(&full, &image, false, true)).is_err());
    // ... also in a dry run when asked for explicitly (erased emulator flash).
    let args = ["firmware", "flash", p(&img), "--dry-run", "--differential", "--transcript"];
    ok(&[&args[..], &[p(&t("dry_diff.jsonl"))]].concat());
    check_section5(&t("dry_diff.jsonl"), &image, true, true);
    // --differential excludes --full and --verify-only.
    for other in ["--full", "--verify-only"] {
        let (success, _, err) = fringe(&[
            "firmware",
            "flash",
            p(&img),
            "--device",
            "emulator",
            "--differential",
            other,
        ]);
        assert!(!success && err.contains("cannot be used with"), "{err}");
    }
}

/// TI's v4.4.0 image from `../shared/data/ti-firmware/`, or `None` (with a message) when the
/// shared data is not next to the checkout.
fn ti_image() -> Option<Vec<u8>> {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let path = repo.join("../shared/data/ti-firmware/DLPR350PROM_v4.4.0.bin");
    match std::fs::read(&path) {
        Ok(b) => Some(b),
        Err(e) => {
            eprintln!("skipped: TI's firmware image {} not readable ({e})", path.display());
            None
        }
    }
}

/// The v4.0-era layout of the same image: TI's older `g_iniParam_Info` table has no
/// `PERIPHERALS.I2CBUSYGPIO_ENABLE`/`_SELECT` (bytes 29651/29652 of the v4.4 config), so every
/// later field sits 2 bytes earlier; the config keeps its size (0x7570).
fn as_v4_0_layout(v44: &[u8]) -> Vec<u8> {
    let cfg = 0x93C00;
    let mut out = v44.to_vec();
    let tail = &v44[cfg + 29653..cfg + 30064];
    out[cfg + 29651..cfg + 29651 + tail.len()].copy_from_slice(tail);
    out[cfg + 30062..cfg + 30064].fill(0);
    out
}

/// Pattern `k` of an 8-bit sequence from the `firmware extract` PNGs: image k / 3, bit planes
/// 0–7 = green, 8–15 = red, 16–23 = blue (DLPC350 24-bit port order).
fn extracted_pattern(dir: &Path, k: usize) -> Vec<u8> {
    let img = image::open(dir.join(format!("splash_{:03}.png", k / 3))).unwrap().to_rgb8();
    let channel = [1, 0, 2][k % 3];
    img.pixels().map(|px| px.0[channel]).collect()
}

/// TI's own image: `info` reads the default sequence TI ships (`g_iniParam_Info` defaults:
/// SEQPATLUT 0x00061800, 0x00022804, 0x00024808 — patterns 0/1/2 of 8 bits on R/G/B, internal
/// trigger, buffer swap on the first — 500 ms exposure and period, image LUT [1]); the paper's
/// twelve 8-bit patterns build into 4 composites, flash to the emulator, come back bit-exact,
/// and a change of one pattern re-flashes only the sector that holds it (on the v4.4 file).
/// Info, build, flash and extract also run on its v4.0-era layout; a config whose layout is
/// unknown is refused.
#[test]
fn ti_image_build_flash_extract_and_differential_reflash() {
    let Some(ti) = ti_image() else { return };
    let dir = tempfile::tempdir().unwrap();
    let pats = dir.path().join("pats");
    ok(&["patterns", "--out", p(&pats), "--frequencies", "73,64,56", "--steps", "4"]);
    for (name, base) in [("v4.4", ti.clone()), ("v4.0", as_v4_0_layout(&ti))] {
        let d = dir.path().join(name);
        std::fs::create_dir(&d).unwrap();
        let base_path = d.join("base.bin");
        std::fs::write(&base_path, &base).unwrap();
        let info = ok(&["firmware", "info", p(&base_path)]);
        assert!(info.contains(&format!("firmware {name} layout")), "{info}");
        assert!(info.contains("splash at startup on, splash startup timeout 5000 ms"), "{info}");
        assert!(info.contains("default sequence: video mode, autostart off, source flash, trigger mode 1, exposure 500000 µs, period 500000 µs, repeat, 3 patterns to display\n  image LUT: 1\n"), "{info}");
        assert!(info.contains("LUT   0: pattern  0, 8 bit, LEDs R, trigger internal, buffer swap, black fill\n  LUT   1: pattern  1, 8 bit, LEDs G, trigger internal, black fill\n  LUT   2: pattern  2, 8 bit, LEDs B, trigger internal, black fill\n"), "{info}");

        let build = |caps: &Path, out: &Path| {
            ok(&[
                "firmware",
                "build",
                "--base",
                p(&base_path),
                "--capture",
                p(caps),
                "--bit-depth",
                "8",
                "--exposure-us",
                "50000",
                "--out",
                p(out),
            ])
        };
        let new = d.join("new.bin");
        let out = build(&pats, &new);
        assert!(out.contains("default sequence: 12 patterns of 8 bit"), "{out}");
        let emu = d.join("emu.bin");
        let args = ["firmware", "flash", p(&new), "--device", "emulator", "--emulator-flash-out"];
        let out = ok(&[&args[..], &[p(&emu)]].concat());
        assert!(out.contains("verified"), "{out}");
        let x = d.join("x");
        ok(&["firmware", "extract", p(&emu), p(&x)]);
        let files: Vec<_> = (0..12)
            .map(|k| {
                let f = ["73", "64", "56"][k / 4];
                format!("f{f}_s{}.png", k % 4)
            })
            .collect();
        for (k, f) in files.iter().enumerate() {
            let want = image::open(pats.join(f)).unwrap().to_luma8().into_raw();
            assert!(extracted_pattern(&x, k) == want, "{name}: pattern {k} ({f}) differs");
        }

        if name != "v4.4" {
            continue; // The layouts differ only in the config tail; one re-flash suffices.
        }
        // One pattern changes (pattern 5 = f64_s1, image 1): only its sector is rewritten.
        let pats2 = d.join("pats2");
        std::fs::create_dir(&pats2).unwrap();
        for e in std::fs::read_dir(&pats).unwrap() {
            let e = e.unwrap();
            std::fs::copy(e.path(), pats2.join(e.file_name())).unwrap();
        }
        let mut g = image::open(pats2.join(&files[5])).unwrap().to_luma8();
        g.pixels_mut().for_each(|v| v.0[0] = 255 - v.0[0]);
        g.save(pats2.join(&files[5])).unwrap();
        let new2 = d.join("new2.bin");
        build(&pats2, &new2);
        let emu2 = d.join("emu2.bin");
        let args = ["firmware", "flash", p(&new2), "--device", "emulator", "--emulator-flash"];
        let out = ok(&[&args[..], &[p(&emu), "--emulator-flash-out", p(&emu2)]].concat());
        let a = std::fs::read(&new).unwrap();
        let b = std::fs::read(&new2).unwrap();
        let changed: std::collections::BTreeSet<usize> = (0x20000..a.len().max(b.len()))
            .filter(|&i| a.get(i) != b.get(i))
            .map(|i| i / 0x20000)
            .collect();
        assert_eq!(changed.len(), 1, "{name}: {changed:?}");
        assert!(out.contains("1 written (1 erased)"), "{name}: {out}");
        let x2 = d.join("x2");
        ok(&["firmware", "extract", p(&emu2), p(&x2)]);
        assert!(extracted_pattern(&x2, 5) != extracted_pattern(&x, 5));
        assert!(extracted_pattern(&x2, 4) == extracted_pattern(&x, 4));
    }

    // Neither layout: refused by name, before anything is read as a sequence.
    let mut bad = ti.clone();
    bad[0x93C00 + 29658] = b'X';
    let bad_path = dir.path().join("bad.bin");
    std::fs::write(&bad_path, &bad).unwrap();
    let (success, _, err) = fringe(&["firmware", "info", p(&bad_path)]);
    assert!(!success && err.contains("unknown application-config layout"), "{err}");
}

/// One quantisation for every path from a pattern folder to flash: `fringe dlp sequence
/// --capture` (composites written as files) and `fringe firmware build --capture` give the same
/// flash image for the same 2-bit patterns (12 of them fill one composite, so the default
/// sequence is the same either way), and the 2-bit levels keep the patterns' mean grey, which a
/// plain shift (truncation: about half a level, 42 grey levels, too dark) would not.
#[test]
fn same_patterns_give_the_same_flash_image_through_both_commands() {
    let dir = tempfile::tempdir().unwrap();
    let pats = dir.path().join("pats");
    ok(&["patterns", "--out", p(&pats), "--frequencies", "73,64,56", "--steps", "4"]);
    let comp = dir.path().join("comp");
    let seq = [
        "dlp",
        "sequence",
        "--capture",
        p(&pats),
        "--bit-depth",
        "2",
        "--exposure-us",
        "50000",
        "--trigger",
        "internal",
        "--source",
        "flash",
        "--plan-only",
        "--composites",
        p(&comp),
    ];
    let out = ok(&seq);
    assert!(out.contains("image_000.bmp and .png (12 patterns)"), "{out}");
    let base = dir.path().join("base.bin");
    ok(&["firmware", "new", p(&base)]);
    let build = |input: &[&str], out: &Path| {
        let args = ["firmware", "build", "--base", p(&base), "--bit-depth", "2"];
        let tail = ["--exposure-us", "50000", "--out", p(out)];
        ok(&[&args[..], input, &tail[..]].concat())
    };
    let (a, b) = (dir.path().join("a.bin"), dir.path().join("b.bin"));
    build(&["--capture", p(&pats)], &a);
    let bmp = comp.join("image_000.bmp");
    build(&["--images", p(&bmp)], &b);
    assert!(std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(), "flash images differ");

    // Pattern 0 sits in G0–G1; its levels 0..=3 stand for 0, 85, 170, 255.
    let rgb = image::open(comp.join("image_000.png")).unwrap().to_rgb8();
    let grey = image::open(pats.join("f73_s0.png")).unwrap().to_luma8();
    let n = grey.len() as f64;
    let mean_level = rgb.pixels().map(|px| f64::from(px.0[1] & 3) * 85.0).sum::<f64>() / n;
    let mean_grey = grey.pixels().map(|px| f64::from(px.0[0])).sum::<f64>() / n;
    assert!((mean_level - mean_grey).abs() < 3.0, "2-bit mean {mean_level}, 8-bit {mean_grey}");
}

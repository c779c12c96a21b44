//! `fringe dlp` end to end: the protocol analyser on the shared transcripts (and on broken
//! ones), dry runs and recordings against the emulator, errors before any byte is sent.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn fringe(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fringe")).args(args).output().expect("run fringe")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/transcripts")
}

fn fixture_files() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(fixtures())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "jsonl"))
        .collect();
    v.sort();
    v
}

/// The `out` report hex strings of a transcript (canonical form).
fn out_reports(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter_map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            (v["type"] == "out").then(|| v["canonical_hex"].as_str().unwrap().to_string())
        })
        .collect()
}

fn pad(hex: &str) -> String {
    format!("{hex:0<128}")
}

#[test]
fn decode_accepts_every_shared_transcript() {
    let files = fixture_files();
    assert!(files.len() >= 11);
    for f in files {
        let o = fringe(&["dlp", "decode", f.to_str().unwrap()]);
        assert!(o.status.success(), "{f:?}: {}{}", stdout(&o), stderr(&o));
        assert!(stdout(&o).contains(" 0 problems"), "{}", stdout(&o));
    }
    let o = fringe(&[
        "dlp",
        "decode",
        fixtures().join("ti_dlpc350_api-seq_1bit_32pat.jsonl").to_str().unwrap(),
    ]);
    let s = stdout(&o);
    assert!(s.contains("image LUT [6, 5]"), "{s}");
    assert!(s.contains("pattern LUT [0] pat 0 1-bit ExternalPositive led 4 black swap"), "{s}");
    assert!(s.contains("lut_entries: 32, repeat: false, patterns: 32, images: 2"), "{s}");
    assert!(s.contains("validation 0x00: ok"), "{s}");
    assert!(s.contains("17 messages, 17 replies, 0 problems"), "{s}");
}

/// Rewrites line `n` (0-based) of a fixture with `edit` into a temp file.
fn tampered(name: &str, edit: impl Fn(&mut serde_json::Value) -> bool) -> tempfile::NamedTempFile {
    let text = std::fs::read_to_string(fixtures().join(name)).unwrap();
    let mut done = false;
    let lines: Vec<String> = text
        .lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            if !done && edit(&mut v) {
                done = true;
            }
            v.to_string()
        })
        .collect();
    assert!(done, "edit applied");
    let f = tempfile::Builder::new().suffix(".jsonl").tempfile().unwrap();
    std::fs::write(f.path(), lines.join("\n")).unwrap();
    f
}

fn set_out(v: &mut serde_json::Value, cmd: &str, hex: &str) -> bool {
    if v["type"] == "out" && v["msg"]["cmd"] == cmd {
        v["hex"] = hex.into();
        v["canonical_hex"] = hex.into();
        return true;
    }
    false
}

#[test]
fn decode_rejects_unknown_malformed_and_non_identical_messages() {
    // Unknown command 0x1a99.
    let f = tampered("ti_dlpc350_api-pattern_mode_switch.jsonl", |v| {
        set_out(v, "0x1a24", &pad("40000300991a00"))
    });
    let o = fringe(&["dlp", "decode", f.path().to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(stdout(&o).contains("unknown write command 0x1a99"), "{}", stdout(&o));
    // Out of range: display mode 5.
    let f = tampered("ti_dlpc350_api-pattern_mode_switch.jsonl", |v| {
        set_out(v, "0x1a24", &pad("400003001b1a05"))
    });
    let o = fringe(&["dlp", "decode", f.path().to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(stdout(&o).contains("PROBLEM"), "{}", stdout(&o));
    // Padding byte set in canonical_hex: decodes, but does not re-encode identically.
    let f = tampered("ti_dlpc350_api-pattern_mode_switch.jsonl", |v| {
        set_out(v, "0x1a24", &pad("40000300241a0000ff"))
    });
    let o = fringe(&["dlp", "decode", f.path().to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(stdout(&o).contains("re-encoding differs"), "{}", stdout(&o));
    // A reply that does not parse as the read's reply type (LED current with 2 bytes).
    let f = tampered("ti_dlpc350_api-led_control.jsonl", |v| {
        if v["type"] == "in" && v["reply"]["data"] == "97787d" {
            v["hex"] = pad("c00002009778").into();
            return true;
        }
        false
    });
    let o = fringe(&["dlp", "decode", f.path().to_str().unwrap()]);
    assert!(!o.status.success());
    assert!(stdout(&o).contains("reply to LED current"), "{}", stdout(&o));
}

#[test]
fn dry_run_records_the_messages_and_sends_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("pattern.jsonl");
    let o = fringe(&["dlp", "pattern", "--dry-run", "--transcript", t.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    // stop (0x1A24 = 0), then display mode pattern (0x1A1B = 1), TI sequence numbering.
    assert_eq!(out_reports(&t), [pad("40000300241a00"), pad("400103001b1a01")]);
    let text = std::fs::read_to_string(&t).unwrap();
    assert!(text.lines().next().unwrap().contains("\"type\":\"meta\""));
    assert!(text.contains("\"synthetic\":true"));
    let o = fringe(&["dlp", "decode", t.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stdout(&o));

    // LED with the EVM inversion: brightness 255,128,0 → bytes 00 7f ff.
    let t = dir.path().join("led.jsonl");
    let o = fringe(&[
        "dlp",
        "led",
        "--current",
        "255,128,0",
        "--enable",
        "sequencer",
        "--dry-run",
        "--transcript",
        t.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(out_reports(&t), [pad("40000300071a08"), pad("40010500010b007fff")]);
    let t = dir.path().join("led_raw.jsonl");
    let o = fringe(&[
        "dlp",
        "led",
        "--current",
        "151,120,125",
        "--raw",
        "--dry-run",
        "--transcript",
        t.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    assert_eq!(out_reports(&t), [pad("40000500010b97787d")]);

    // Trigger settings: stop first, then TRIG_OUT_1 / TRIG_IN_2.
    let t = dir.path().join("trig.jsonl");
    let o = fringe(&[
        "dlp",
        "trigger",
        "--out1-polarity",
        "low",
        "--out1-rising",
        "0x10",
        "--in2-edge",
        "falling",
        "--dry-run",
        "--transcript",
        t.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        out_reports(&t),
        [pad("40000300241a00"), pad("400105001d1a0110bb"), pad("40020300361a01")]
    );

    // standby / wake / start / stop / pause / video / reset.
    for (cmd, want) in [
        ("standby", vec![pad("40000300241a00"), pad("40010300000201")]),
        ("wake", vec![pad("40000300000200")]),
        ("stop", vec![pad("40000300241a00")]),
        ("pause", vec![pad("40000300241a01")]),
        ("video", vec![pad("40000300241a00"), pad("400103001b1a00")]),
        ("reset", vec![pad("000002000208")]),
    ] {
        let t = dir.path().join(format!("{cmd}.jsonl"));
        let o = fringe(&["dlp", cmd, "--dry-run", "--transcript", t.to_str().unwrap()]);
        assert!(o.status.success(), "{cmd}: {}", stderr(&o));
        assert_eq!(out_reports(&t), want, "{cmd}");
    }
}

#[test]
fn bad_input_fails_before_any_byte_is_sent() {
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("x.jsonl");
    let ts = t.to_str().unwrap();
    let o = fringe(&["dlp", "led", "--current", "10,300,30", "--dry-run", "--transcript", ts]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("LED current green = 300 is out of range (0..=255)"),
        "{}",
        stderr(&o)
    );
    assert!(!t.exists(), "nothing recorded");
    let o = fringe(&["dlp", "trigger", "--out1-rising", "0xD6", "--dry-run", "--transcript", ts]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("TrigOut1.rising = 214 is out of range (allowed 0..=213)"));
    assert!(!t.exists());
    let o = fringe(&["dlp", "trigger", "--in1-delay", "0x80000", "--dry-run", "--transcript", ts]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("TrigIn1Delay.delay"));
    let o = fringe(&["dlp", "led", "--dry-run", "--transcript", ts]);
    assert!(!o.status.success());
    // --dry-run needs --transcript.
    let o = fringe(&["dlp", "stop", "--dry-run"]);
    assert!(!o.status.success());
}

#[test]
fn info_and_record_on_the_emulator() {
    let o = fringe(&["dlp", "info", "--device", "emulator", "--emulator-images", "7"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    assert!(s.contains("images        7 in flash"), "{s}");
    assert!(s.contains("tag           DLP"), "{s}");
    assert!(s.contains("application 4.4.0"), "{s}");
    assert!(s.contains("EVM brightness 104,135,130"), "{s}");

    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("rec.jsonl");
    let o = fringe(&["dlp", "trigger", "--device", "emulator", "--record", t.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("TRIG_OUT_1  active high, rising 0xbb"));
    // Four reads, each answered.
    assert_eq!(
        out_reports(&t),
        [pad("c00002001d1a"), pad("c00002001e1a"), pad("c0000200351a"), pad("c0000200361a")]
    );
    let o = fringe(&["dlp", "decode", t.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stdout(&o));
    assert!(stdout(&o).contains("4 messages, 4 replies, 0 problems"));

    // Start without a validated sequence is refused by the (emulated) device.
    let o = fringe(&["dlp", "start", "--device", "emulator"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("NACK"), "{}", stderr(&o));
}

/// `fringe dlp sequence … --dry-run` brings the device up in the order of TI's SDK
/// (`lcr4500.cpp`, restated here, not taken from our code): power normal (0x0200 = 0), stop
/// (0x1A24 = 0), pattern display mode (0x1A1B = 1), source flash (0x1A22 = 3), TRIG_OUT_1
/// (0x1A1D) and TRIG_OUT_2 (0x1A1E) set explicitly, LEDs under sequencer control (0x1A07 bit
/// 3), LUT configuration (0x1A31 pattern config, 0x1A23 trigger mode, 0x1A29 exposure), the
/// LUTs through the mailbox (0x1A33 open), validate (0x1A1A write 0x00, then status reads),
/// hardware/system/main status (0x1A0A–0x1A0C), start (0x1A24 = 2), status again. Status is
/// also read after the mode switch and the trigger configuration.
#[test]
fn sequence_bring_up_follows_ti_sdk_order() {
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("seq.jsonl");
    let o = fringe(&[
        "dlp",
        "sequence",
        "--count",
        "12",
        "--bit-depth",
        "8",
        "--exposure-us",
        "50000",
        "--trigger",
        "internal",
        "--source",
        "flash",
        "--repeat",
        "--dry-run",
        "--transcript",
        t.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // (flags, command, first payload byte) of every message, from the raw reports.
    let msgs: Vec<(u8, u16, u8)> = out_reports(&t)
        .iter()
        .map(|h| {
            let b = |i: usize| u8::from_str_radix(&h[2 * i..2 * i + 2], 16).unwrap();
            (b(0), u16::from_le_bytes([b(4), b(5)]), b(6))
        })
        .collect();
    let writes: Vec<(u16, u8)> =
        msgs.iter().filter(|m| m.0 & 0x80 == 0).map(|m| (m.1, m.2)).collect();
    let steps: [(u16, Option<u8>, &str); 13] = [
        (0x0200, Some(0), "power normal"),
        (0x1A24, Some(0), "stop"),
        (0x1A1B, Some(1), "pattern display mode"),
        (0x1A22, Some(3), "source flash"),
        (0x1A1D, None, "TRIG_OUT_1"),
        (0x1A1E, None, "TRIG_OUT_2"),
        (0x1A07, Some(0x08), "LEDs under sequencer control"),
        (0x1A31, None, "LUT configuration"),
        (0x1A23, None, "trigger mode"),
        (0x1A29, None, "exposure and period"),
        (0x1A33, Some(1), "mailbox: image LUT"),
        (0x1A33, Some(2), "mailbox: pattern LUT"),
        (0x1A1A, Some(0), "validate"),
    ];
    assert_eq!(writes[0], (0x0200, 0), "power normal comes first");
    let mut at = 0;
    for (code, value, what) in steps {
        let i = writes[at..]
            .iter()
            .position(|&(c, v)| c == code && value.is_none_or(|x| x == v))
            .unwrap_or_else(|| {
                panic!("{what} (0x{code:04X}) missing or out of order: {writes:x?}")
            });
        at += i + 1;
    }
    // Validation status polled, status read, start, status again.
    let validate = msgs.iter().position(|m| m.0 & 0x80 == 0 && m.1 == 0x1A1A).unwrap();
    assert!(msgs[validate..].iter().any(|m| m.0 & 0x80 != 0 && m.1 == 0x1A1A));
    let tail: Vec<u16> = msgs[msgs.len() - 7..].iter().map(|m| m.1).collect();
    let status = [0x1A0A, 0x1A0B, 0x1A0C];
    assert_eq!(tail[..3], status, "status after validation");
    assert_eq!(tail[3], 0x1A24, "start");
    assert_eq!(msgs[msgs.len() - 4].2, 2, "start");
    assert_eq!(tail[4..], status, "status after start");
    // Status read after the mode switch and after the trigger outputs too.
    let after = |code: u16| {
        let i = msgs.iter().position(|m| m.0 & 0x80 == 0 && m.1 == code).unwrap();
        msgs[i + 1..i + 4].iter().map(|m| (m.0 & 0x80 != 0, m.1)).collect::<Vec<_>>()
    };
    let reads: Vec<(bool, u16)> = status.iter().map(|&c| (true, c)).collect();
    assert_eq!(after(0x1A1B), reads, "status after the display mode");
    assert_eq!(after(0x1A1E), reads, "status after the trigger outputs");
    // The four images' load times were measured (0x1A3A write, then read) before the
    // display mode was set.
    let mode = msgs.iter().position(|m| m.0 & 0x80 == 0 && m.1 == 0x1A1B).unwrap();
    let measured = msgs[..mode].iter().filter(|m| m.1 == 0x1A3A && m.0 & 0x80 == 0).count();
    assert_eq!(measured, 4, "one measurement per image");
    assert_eq!(writes.iter().filter(|w| w.0 == 0x0200).count(), 1);
}

/// `fringe dlp selftest --dry-run --transcript` runs every step against the emulator model,
/// prints each result in plain words and records the messages: status reads (0x1A0A–0x1A0C),
/// version (0x0205), programming mode in and out (0x3001 … 0x0030), validate (0x1A1A),
/// start and stop (0x1A24).
#[test]
fn selftest_dry_run_reports_every_step() {
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("selftest.jsonl");
    let o = fringe(&[
        "dlp",
        "selftest",
        "--device",
        "emulator",
        "--dry-run",
        "--transcript",
        t.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}{}", stdout(&o), stderr(&o));
    let text = stdout(&o);
    for step in ["hardware status", "versions", "flash IDs", "validate", "start", "stop"] {
        assert!(text.contains(&format!("ok    {step}: ")), "{step}: {text}");
    }
    assert!(text.contains("self-test passed"), "{text}");
    let codes: Vec<u16> = out_reports(&t)
        .iter()
        .filter_map(|h| {
            let b = |i: usize| u8::from_str_radix(h.get(2 * i..2 * i + 2)?, 16).ok();
            Some(u16::from_le_bytes([b(4)?, b(5)?]))
        })
        .collect();
    for code in [0x1A0A, 0x1A0B, 0x1A0C, 0x0205, 0x3001, 0x0030, 0x1A1A, 0x1A24] {
        assert!(codes.contains(&code), "0x{code:04X} missing: {codes:x?}");
    }
}

//! Bad firmware images, default sequences and transcripts: refused (or warned about) with the
//! field and the limit, by every command that reads them, before any byte reaches a device.

use std::path::Path;
use std::process::Command;

/// Address-space limit of the resource cases: 1 GiB.
const MEMORY_LIMIT: u64 = 1 << 30;

/// Runs `fringe ARGS` under the memory limit (when `prlimit` exists); (success, stdout, stderr).
fn fringe(args: &[&str]) -> (bool, String, String) {
    let bin = env!("CARGO_BIN_EXE_fringe");
    let mut cmd = if Path::new("/usr/bin/prlimit").exists() {
        let mut c = Command::new("/usr/bin/prlimit");
        c.arg(format!("--as={MEMORY_LIMIT}")).arg(bin);
        c
    } else {
        // Under CI (which has util-linux) a missing prlimit fails instead of testing less.
        assert!(std::env::var("CI").as_deref() != Ok("true"), "prlimit is missing under CI");
        eprintln!("prlimit not found: running without the memory limit");
        Command::new(bin)
    };
    let o = cmd.args(args).output().unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// Offset of blob 0's header in the image of `fringe firmware new`.
const BLOB0: usize = 0x27984;

fn new_image(dir: &Path, name: &str, patch: impl FnOnce(&mut Vec<u8>)) -> std::path::PathBuf {
    let img = dir.join(name);
    let (ok, _, err) = fringe(&["firmware", "new", p(&img)]);
    assert!(ok, "{err}");
    let mut bytes = std::fs::read(&img).unwrap();
    patch(&mut bytes);
    std::fs::write(&img, &bytes).unwrap();
    img
}

fn set_height(b: &mut [u8], h: u16) {
    b[BLOB0 + 6..BLOB0 + 8].copy_from_slice(&h.to_le_bytes());
}

#[test]
fn splash_headers_larger_than_the_dmd_are_errors_everywhere() {
    let dir = tempfile::tempdir().unwrap();
    for (h, name) in [(1163u16, "a.bin"), (64372, "b.bin"), (65535, "c.bin")] {
        let img = new_image(dir.path(), name, |b| set_height(b, h));
        let out = dir.path().join(format!("x{h}"));
        for args in [
            vec!["firmware", "info", p(&img)],
            vec!["firmware", "extract", p(&img), p(&out)],
            vec!["firmware", "flash", p(&img), "--device", "emulator"],
        ] {
            let (ok, _, err) = fringe(&args);
            assert!(!ok, "{args:?} accepted height {h}");
            assert!(
                err.contains(name)
                    && err.contains(&format!("x{h}"))
                    && err.contains("larger than the 912x1140 DMD"),
                "{args:?}: {err}"
            );
            assert!(!err.contains("panicked"), "{err}");
        }
        assert!(!out.exists(), "extract wrote something");
    }
}

#[test]
fn another_splash_size_is_a_warning_and_boot_address_zero_blocks_flashing() {
    let dir = tempfile::tempdir().unwrap();
    let img = new_image(dir.path(), "short.bin", |b| set_height(b, 1000));
    let (_, _, err) = fringe(&["firmware", "info", p(&img)]);
    assert!(err.contains("warning: ") && err.contains("912x1000, not the DMD's 912x1140"), "{err}");
    let img = new_image(dir.path(), "boot0.bin", |b| b[0x20004..0x20008].fill(0));
    let (ok, _, err) = fringe(&["firmware", "info", p(&img)]);
    assert!(ok && err.contains("warning: ") && err.contains("boot address is 0x00000000"), "{err}");
    let t = dir.path().join("t.jsonl");
    let (ok, _, err) = fringe(&["firmware", "flash", p(&img), "--dry-run", "--transcript", p(&t)]);
    assert!(
        !ok && err.contains("boot0.bin") && err.contains("boot address is 0x00000000"),
        "{err}"
    );
    assert!(!t.exists(), "a refused flash wrote a transcript");
}

#[test]
fn build_validates_the_default_sequence_like_dlp_sequence() {
    let dir = tempfile::tempdir().unwrap();
    let base = new_image(dir.path(), "base.bin", |_| {});
    let pats = dir.path().join("pats");
    let (ok, _, err) =
        fringe(&["patterns", "--out", p(&pats), "--frequencies", "70,64,59", "--steps", "4"]);
    assert!(ok, "{err}");
    let out = dir.path().join("new.bin");
    for (exp, period) in [("0", None), ("5000", Some("4000"))] {
        let mut args = vec!["firmware", "build", "--base", p(&base), "--capture", p(&pats)];
        args.extend(["--bit-depth", "8", "--exposure-us", exp, "--out", p(&out)]);
        if let Some(per) = period {
            args.extend(["--period-us", per]);
        }
        let (ok, _, err) = fringe(&args);
        assert!(!ok, "built with exposure {exp} period {period:?}");
        assert!(err.contains("exposure") || err.contains("period"), "{err}");
        assert!(!out.exists(), "an image was written");
        // The same request is refused by `dlp sequence` too.
        let mut seq =
            vec!["dlp", "sequence", "--count", "12", "--bit-depth", "8", "--exposure-us", exp];
        seq.extend(["--trigger", "internal", "--source", "flash"]);
        if let Some(per) = period {
            seq.extend(["--period-us", per]);
        }
        seq.push("--plan-only");
        let (ok, _, _) = fringe(&seq);
        assert!(!ok, "dlp sequence accepted exposure {exp} period {period:?}");
    }
}

/// A pattern folder whose `capture.toml` lists a file outside it, or a file of another size
/// than the DMD, is refused from the headers before any pattern is decoded or image written.
#[test]
fn build_reads_only_dmd_sized_patterns_inside_their_folder() {
    let dir = tempfile::tempdir().unwrap();
    let base = new_image(dir.path(), "base.bin", |_| {});
    let pats = dir.path().join("pats");
    let (ok, _, err) =
        fringe(&["patterns", "--out", p(&pats), "--frequencies", "16", "--steps", "3"]);
    assert!(ok, "{err}");
    let toml_path = pats.join("capture.toml");
    let good = std::fs::read_to_string(&toml_path).unwrap();
    let outside = dir.path().join("outside.png");
    std::fs::copy(pats.join("f16_s0.png"), &outside).unwrap();
    image::GrayImage::new(64, 48).save(pats.join("small.png")).unwrap();
    let out = dir.path().join("new.bin");
    for (name, needle) in [(p(&outside).to_owned(), "outside"), ("small.png".into(), "64×48")] {
        std::fs::write(&toml_path, good.replacen("f16_s0.png", &name, 1)).unwrap();
        let mut args = vec!["firmware", "build", "--base", p(&base), "--capture", p(&pats)];
        args.extend(["--bit-depth", "8", "--exposure-us", "20000", "--out", p(&out)]);
        let (ok, _, err) = fringe(&args);
        assert!(!ok && err.contains(needle), "{name}: {err}");
        assert!(!out.exists(), "an image was written");
    }
}

#[test]
fn transcripts_with_nothing_to_check_or_bad_records_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("t.jsonl");
    let cases: [(&[u8], &[&str]); 4] = [
        (b"", &["t.jsonl", "no OUT record"]),
        (b"{\"type\":\"note\",\"text\":\"hi\"}\n", &["t.jsonl", "1 records and no OUT record"]),
        (b"{\"type\":\"delay\",\"seconds\":-1}\n", &["t.jsonl:1", "delay of -1 s", ">= 0"]),
        (b"\xef\xbb\xbf{\"type\":\"delay\",\"seconds\":1}\n", &["no OUT record"]),
    ];
    for (bytes, needles) in cases {
        std::fs::write(&t, bytes).unwrap();
        let (ok, _, err) = fringe(&["dlp", "decode", p(&t)]);
        assert!(!ok, "{bytes:?} accepted");
        for n in needles {
            assert!(err.contains(n), "{bytes:?}: {err}");
        }
    }
    // A FIFO is refused without blocking.
    std::fs::remove_file(&t).unwrap();
    assert!(Command::new("mkfifo").arg(&t).status().unwrap().success());
    let (ok, _, err) = fringe(&["dlp", "decode", p(&t)]);
    assert!(!ok && err.contains("not a regular file"), "{err}");
}

//! Conflicting or meaningless option combinations are errors naming both options; outputs that
//! would replace an input are refused; nothing is written or sent.

use std::path::Path;
use std::process::Command;

fn fringe(args: &[&str]) -> (bool, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_fringe")).args(args).output().unwrap();
    let text =
        format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    (o.status.success(), text)
}

fn refused(args: &[&str], needles: &[&str]) {
    let (ok, text) = fringe(args);
    assert!(!ok, "{args:?} accepted:\n{text}");
    for n in needles {
        assert!(text.contains(n), "{args:?}: message lacks {n:?}:\n{text}");
    }
    assert!(!text.contains("panicked"), "{text}");
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

const SEQ: [&str; 10] = [
    "dlp",
    "sequence",
    "--count",
    "12",
    "--bit-depth",
    "8",
    "--exposure-us",
    "50000",
    "--source",
    "flash",
];

fn seq(extra: &[&str]) -> Vec<String> {
    SEQ.iter().chain(extra).map(|s| s.to_string()).collect()
}

fn refused_seq(extra: &[&str], needles: &[&str]) {
    let args = seq(extra);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    refused(&args, needles);
}

#[test]
fn sequence_option_conflicts_name_both_options() {
    let dir = tempfile::tempdir().unwrap();
    let t = dir.path().join("t.jsonl");
    // The valid baseline plans fine.
    let args = seq(&["--trigger", "internal", "--plan-only"]);
    let (ok, text) = fringe(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(ok, "{text}");
    refused_seq(
        &["--trigger", "internal", "--plan-only", "--dry-run", "--transcript", p(&t)],
        &["--plan-only", "--dry-run"],
    );
    assert!(!t.exists());
    refused_seq(
        &["--trigger", "internal", "--trigger-first-only", "--plan-only"],
        &["--trigger-first-only", "internal"],
    );
    refused_seq(
        &["--trigger", "internal", "--camera-readout-us", "100", "--plan-only"],
        &["--camera-readout-us", "--camera-exposure-us"],
    );
    refused_seq(
        &["--trigger", "internal", "--dither", "ordered", "--plan-only"],
        &["--dither", "--count"],
    );
    refused_seq(
        &["--trigger", "internal", "--composites", p(dir.path()), "--plan-only"],
        &["--composites", "--count"],
    );
    refused_seq(
        &["--trigger", "internal", "--device", "emulator", "--emulator-images", "100000"],
        &["--emulator-images 100000", "at most 255"],
    );
}

#[test]
fn led_enables_emulator_images_and_confidence_must_make_sense() {
    refused(
        &["dlp", "led", "--enable", "none,red", "--device", "emulator"],
        &["--enable none,red", "`none`"],
    );
    refused(
        &["dlp", "led", "--enable", "sequencer,blue", "--device", "emulator"],
        &["`sequencer`"],
    );
    let dir = tempfile::tempdir().unwrap();
    let (ok, text) = fringe(&[
        "patterns",
        "--out",
        p(&dir.path().join("cap")),
        "--frequencies",
        "70,64,59",
        "--steps",
        "4",
    ]);
    assert!(ok, "{text}");
    refused(
        &[
            "reconstruct",
            p(&dir.path().join("cap")),
            "--out",
            p(&dir.path().join("o")),
            "--unwrap",
            "fused",
            "--min-confidence",
            "-1",
        ],
        &["--min-confidence", ">= 0", "-1"],
    );
    assert!(!dir.path().join("o").exists());
}

#[test]
fn emulator_flash_images_are_checked_and_transcripts_never_replace_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let fw = dir.path().join("fw.bin");
    let (ok, text) = fringe(&["firmware", "new", p(&fw)]);
    assert!(ok, "{text}");
    let original = std::fs::read(&fw).unwrap();
    // The transcript is the image being flashed, or the emulator's image: refused, image intact.
    refused(
        &["firmware", "flash", p(&fw), "--dry-run", "--transcript", p(&fw)],
        &["--transcript", "fw.bin", "input"],
    );
    let other = dir.path().join("other.bin");
    std::fs::copy(&fw, &other).unwrap();
    refused(
        &[
            "firmware",
            "flash",
            p(&other),
            "--device",
            "emulator",
            "--emulator-flash",
            p(&fw),
            "--record",
            p(&fw),
        ],
        &["--record", "fw.bin", "input"],
    );
    assert_eq!(std::fs::read(&fw).unwrap(), original);
    // The emulator's flash written over the image, the initial flash, or the image through a
    // hard link: refused, every file intact.
    let link = dir.path().join("link.bin");
    std::fs::hard_link(&fw, &link).unwrap();
    let emu = ["firmware", "flash", p(&other), "--device", "emulator"];
    for extra in [
        &["--emulator-flash-out", p(&other)][..],
        &["--emulator-flash", p(&fw), "--emulator-flash-out", p(&fw)],
        &["--emulator-flash", p(&fw), "--emulator-flash-out", p(&link)],
    ] {
        refused(&[&emu[..], extra].concat(), &["--emulator-flash-out", "input"]);
    }
    assert_eq!(std::fs::read(&fw).unwrap(), original);
    assert_eq!(std::fs::read(&other).unwrap(), original);
    // A transcript that names a folder is refused before anything runs.
    refused(
        &["firmware", "flash", p(&fw), "--dry-run", "--transcript", p(dir.path())],
        &["is a directory"],
    );
    // A truncated or random --emulator-flash image.
    let bad = dir.path().join("bad.bin");
    for bytes in [original[..original.len() / 2].to_vec(), vec![0x5Au8; 200_000]] {
        std::fs::write(&bad, &bytes).unwrap();
        refused(
            &["dlp", "led", "--enable", "red", "--device", "emulator", "--emulator-flash", p(&bad)],
            &["--emulator-flash", "bad.bin"],
        );
    }
}

/// Reconstruction options the resolved method would ignore are refused, naming the flag and
/// the methods that use it, before any frame is read (the capture has no frames at all).
#[test]
fn reconstruct_options_the_method_ignores_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let cap = dir.path().join("cap");
    std::fs::create_dir(&cap).unwrap();
    let files: Vec<String> = [73, 64, 56]
        .iter()
        .flat_map(|f| (0..4).map(move |k| format!("\"f{f}_s{k}.png\"")))
        .collect();
    let toml = format!(
        "[pattern]\nwidth = 912\nheight = 1140\norientation = \"vertical\"\nsteps = 4\n\
         frequencies = [73, 64, 56]\nshift = 1\noffset = 0.0\n[images]\nfiles = [{}]\n",
        files.join(", ")
    );
    std::fs::write(cap.join("capture.toml"), toml).unwrap();
    let out = dir.path().join("out");
    let base = ["reconstruct", p(&cap), "--out", p(&out)];
    let cases: [(&[&str], &[&str]); 8] = [
        (
            &["--unwrap", "heterodyne", "--noise-sigma", "2"],
            &["--noise-sigma", "phase-shift with heterodyne unwrapping", "only fused"],
        ),
        (&["--max-wrong-rate", "0.001"], &["--max-wrong-rate", "only fused"]),
        (&["--unwrap", "quality", "--min-confidence", "0.5"], &["--min-confidence", "gray"]),
        (&["--method", "phase-shift", "--window", "hann"], &["--window", "only method ftp"]),
        (&["--method", "phase-shift", "--frame", "2"], &["--frame", "only method ftp"]),
        (&["--method", "ftp", "--gamma-correct"], &["--gamma-correct", "ftp with"]),
        (&["--height-filter", "median:2"], &["--height-filter", "reference_plane"]),
        (&["--second-kind", "pi"], &["--second-frame"]),
    ];
    for (extra, needles) in cases {
        let args: Vec<&str> = base.iter().chain(extra).copied().collect();
        refused(&args, needles);
    }
    // The same options where they apply pass the plan and stop at the missing frames.
    let (ok, text) = fringe(&[&base[..], &["--unwrap", "fused", "--noise-sigma", "2"]].concat());
    assert!(!ok && text.contains("f73_s0.png") && !text.contains("not used"), "{text}");
    assert!(!out.exists(), "an output folder was written");
}

/// `simulate`, `patterns` and `firmware extract` write their folder as a whole: a non-empty
/// folder that is not one of theirs is refused and left as it was; one of theirs is replaced,
/// with no file of the previous run left behind.
#[test]
fn folder_writers_never_replace_a_foreign_folder_and_leave_nothing_stale() {
    let dir = tempfile::tempdir().unwrap();
    let fw = dir.path().join("fw.bin");
    assert!(fringe(&["firmware", "new", p(&fw)]).0);
    let foreign = dir.path().join("foreign");
    std::fs::create_dir(&foreign).unwrap();
    std::fs::write(foreign.join("notes.txt"), "keep me").unwrap();
    let foreign_arg = p(&foreign).to_owned();
    let runs: [Vec<&str>; 3] = [
        vec!["simulate", "--scene", "plane", "--camera", "64x48", "--out", &foreign_arg],
        vec!["patterns", "--out", &foreign_arg, "--frequencies", "8", "--steps", "3"],
        vec!["firmware", "extract", p(&fw), &foreign_arg],
    ];
    for args in &runs {
        refused(args, &["not empty", "refusing to replace it"]);
        assert_eq!(std::fs::read_to_string(foreign.join("notes.txt")).unwrap(), "keep me");
        assert_eq!(std::fs::read_dir(&foreign).unwrap().count(), 1, "{args:?} wrote into it");
    }
    // Its own folder is replaced whole: a stale file of the previous run is gone.
    let pats = dir.path().join("pats");
    let pats_arg = p(&pats);
    for f in ["8", "16"] {
        let (ok, text) =
            fringe(&["patterns", "--out", pats_arg, "--frequencies", f, "--steps", "3"]);
        assert!(ok, "{text}");
    }
    assert!(!pats.join("f8_s0.png").exists() && pats.join("f16_s0.png").exists());
}

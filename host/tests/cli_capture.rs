//! `fringe scan`, `fringe capture` and `fringe devices` on the virtual rig, end to end.

use std::path::Path;
use std::process::{Command, Output};

fn fringe(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fringe")).args(args).output().expect("fringe runs")
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// `… ratio R; wrong orders where B ≥ 60: W of N` from the scan's output.
fn figures(out: &str) -> (f64, u64) {
    let ratio = out.split("ratio ").nth(1).and_then(|r| r.split(';').next()).unwrap();
    let wrong = out.split("B ≥ 60: ").nth(1).and_then(|r| r.split(' ').next()).unwrap();
    (ratio.trim().parse().unwrap(), wrong.parse().unwrap())
}

#[test]
fn scan_on_the_virtual_rig_matches_theory() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("scan");
    let o =
        fringe(&["scan", "--rig", "sim", "--out", out.to_str().unwrap(), "--camera", "320x256"]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        out.join("capture/capture.toml").is_file() && out.join("capture/truth").is_dir(),
        "{t}"
    );
    assert!(out.join("capture/frames.jsonl").is_file());
    assert!(out.join("reconstruction/phase.npy").is_file(), "{t}");
    let (ratio, wrong) = figures(&t);
    assert!(ratio <= 1.1, "phase error {ratio}× theory\n{t}");
    assert_eq!(wrong, 0, "{t}");
}

#[test]
fn capture_names_a_fault_and_fails_without_retries() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("cap");
    let args = ["capture", "--rig", "sim", "--camera", "96x80", "--sim-fault", "straddle@3"];
    let o = fringe(&[&args[..], &["--out", out.to_str().unwrap(), "--retries", "0"]].concat());
    let t = text(&o);
    assert!(!o.status.success(), "{t}");
    assert!(t.contains("pattern 3") && t.contains("straddle"), "{t}");
    assert!(!out.exists());
    let partial = Path::new(&format!("{}.partial", out.display())).to_owned();
    assert!(!partial.join("capture.toml").exists());
    // Resume completes it; --discard refuses a folder that is not a partial capture.
    let o = fringe(&["capture", "--resume", partial.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(out.join("capture.toml").is_file());
    let o = fringe(&["capture", "--discard", out.to_str().unwrap()]);
    assert!(!o.status.success() && text(&o).contains("not an interrupted capture"));
}

#[test]
fn devices_never_panics_and_prints_config_lines() {
    let o = fringe(&["devices"]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("[devices]") && t.contains("Cameras"), "{t}");
    let o = fringe(&["setup", "udev", "--dry-run"]);
    let t = text(&o);
    assert!(o.status.success() && t.contains("0451") && t.contains("2ba2"), "{t}");
}

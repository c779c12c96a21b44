//! The report of a synthetic OUT folder in the output-folder format (no simulator needed).

use std::path::Path;

use fringe_report::example::{ExampleOptions, write_example};
use fringe_report::{ReportOptions, build};

fn html_of(out: &Path) -> String {
    std::fs::read_to_string(out.join("report.html")).unwrap()
}

#[test]
fn phase_shift_report_shows_every_step_with_its_equation() {
    let dir = tempfile::tempdir().unwrap();
    let out = write_example(dir.path(), &ExampleOptions::default()).unwrap();
    let s = build(&out, &ReportOptions { max_points: 5000, ..Default::default() }).unwrap();
    assert_eq!(s.html, out.join("report.html"));
    let html = html_of(&out);
    assert_eq!(html.len(), s.html_bytes);

    // Self-contained: no network references at all.
    for bad in ["http://", "https://", "src=\"//", "url(", "@import"] {
        assert!(!html.contains(bad), "page contains {bad}");
    }
    // Panels of every kind, with the paper's equations.
    for needle in [
        "Frame f = 73, step k = 0 (δ = 0)",
        "Frame f = 56, step k = 3 (δ = 3π/2)",
        "Log-magnitude spectrum of frame f73_s0.png",
        "no FTP filter was applied",
        "Wrapped phase, f = 64",
        "eq. 10",
        "Beat phase φ̂₁₂₃",
        "eqs. 16–18",
        "f₁₂₃ = f₁₂ − f₂₃ = 1 (eq. 21)",
        "Fringe order k, f = 73",
        "eq. 24",
        "Unwrapped phase φ, f = 73",
        "eqs. 23, 25",
        "Modulation B",
        "Background A",
        "Phase error vs truth",
        "Depth error vs. ground truth",
        "Height map",
        "3-D point cloud",
        "cloud-canvas",
    ] {
        assert!(html.contains(needle), "page lacks {needle:?}");
    }
    // 12 frames + spectrum + 3 wrapped + 3 beats + order + confidence + unwrapped +
    // modulation + background + mask + error + depth error + height = 28 maps, + cloud view.
    assert_eq!(s.pngs.len(), 29, "{:#?}", s.pngs);
    for (i, p) in s.pngs.iter().enumerate() {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        assert!(name.starts_with(&format!("{:02}_", i + 1)), "{name}");
        let img = image::open(p).unwrap();
        assert!(img.width() > 100 && img.height() > 50);
        // Every PNG is also embedded in the page.
        let b64 = base64_of(&std::fs::read(p).unwrap());
        assert!(html.contains(&b64[..200.min(b64.len())]), "{name} not embedded");
    }
    assert!(s.pngs.iter().any(|p| p.ends_with("report/01_frame.png")));
    assert!(s.pngs.last().unwrap().ends_with("29_points.png"));
    // Sections appear in teaching order.
    let pos = |n: &str| html.find(n).unwrap_or_else(|| panic!("{n}"));
    assert!(pos("id=\"frames\"") < pos("id=\"spectrum\""));
    assert!(pos("id=\"spectrum\"") < pos("id=\"wrapped\""));
    assert!(pos("id=\"wrapped\"") < pos("id=\"beats\""));
    assert!(pos("id=\"beats\"") < pos("id=\"orders\""));
    assert!(pos("id=\"orders\"") < pos("id=\"unwrapped\""));
    assert!(pos("id=\"error\"") < pos("id=\"height\""));
    assert!(pos("id=\"height\"") < pos("id=\"cloud\""));
    // Point cloud subsampled to the limit.
    assert_eq!(s.points_shown, 5000);
    assert!(s.points_total > 50_000);
    assert!(html.contains("\"n\":5000"));
}

fn base64_of(bytes: &[u8]) -> String {
    use base64::Engine as _;
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

#[test]
fn ftp_report_draws_the_filter_window_and_says_which_equations() {
    let dir = tempfile::tempdir().unwrap();
    let out =
        write_example(dir.path(), &ExampleOptions { ftp: true, ..Default::default() }).unwrap();
    let s = build(&out, &ReportOptions::default()).unwrap();
    let html = html_of(&out);
    assert!(html.contains("Log-magnitude spectrum with the FTP filter window"));
    assert!(!html.contains("no FTP filter was applied"));
    assert!(html.contains("FTP window"));
    assert!(html.contains("eq. 8"));
    // The window outline (cyan) is drawn on the spectrum PNG.
    let spec = s.pngs.iter().find(|p| p.to_string_lossy().ends_with("_spectrum.png")).unwrap();
    let img = image::open(spec).unwrap().to_rgba8();
    let cyan = img.pixels().filter(|p| p.0 == [70, 230, 255, 255]).count();
    assert!(cyan > 50, "window outline pixels: {cyan}");
}

#[test]
fn missing_pieces_become_notes_not_failures() {
    let dir = tempfile::tempdir().unwrap();
    let out = write_example(dir.path(), &ExampleOptions { with_rig: false, ..Default::default() })
        .unwrap();
    // Capture folder gone: frames and the computed spectrum cannot be shown.
    std::fs::remove_dir_all(dir.path().join("capture")).unwrap();
    // A listed panel that is corrupt.
    std::fs::write(out.join("intermediate/order.npy"), b"not npy").unwrap();
    let s = build(&out, &ReportOptions::default()).unwrap();
    let notes = s.notes.join("\n");
    assert!(notes.contains("capture folder"), "{notes}");
    assert!(notes.contains("intermediate/order.npy"), "{notes}");
    assert!(notes.contains("no points.ply"), "{notes}");
    assert!(notes.contains("no depth.npy"), "{notes}");
    let html = html_of(&out);
    assert!(html.contains("No point cloud"));
    assert!(!html.contains("cloud-canvas"));
    assert_eq!(s.points_shown, 0);
}

#[test]
fn bad_out_folders_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let e = build(&dir.path().join("nope"), &ReportOptions::default()).unwrap_err();
    assert!(e.to_string().contains("not a folder"), "{e}");
    let e = build(dir.path(), &ReportOptions::default()).unwrap_err();
    assert!(
        e.to_string().contains("reconstruction.json") && e.to_string().contains("not found"),
        "{e}"
    );
    std::fs::write(dir.path().join("reconstruction.json"), "{\"width\": \"wide\"}").unwrap();
    let e = build(dir.path(), &ReportOptions::default()).unwrap_err();
    assert!(e.to_string().contains("reconstruction.json"), "{e}");
}

//! `fringe report` in headless Chromium: the page loads with no console errors, WebGL (via
//! SwiftShader) draws the point cloud, the page degrades cleanly without WebGL, and its
//! screenshot is not blank.
//!
//! Needs the Debian package `chromium` (`apt-get install -y chromium`), found on `PATH` as
//! `.ci/run` finds it (`command -v chromium`). Without it the test skips with a message, except
//! with `CI=true`, where a missing browser fails it (`.ci/run` installs one).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use fringe_report::example::{ExampleOptions, write_example};

/// The browser's command name, looked up on `PATH`.
const CHROMIUM: &str = "chromium";

/// The first `chromium` on `PATH` that is a file, like the shell's `command -v chromium`.
fn find_chromium() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path).map(|d| d.join(CHROMIUM)).find(|p| p.is_file())
}
/// Clear colour of the viewer canvas (0.11, 0.118, 0.141) in 8 bits.
const CANVAS_BG: [u8; 3] = [28, 30, 36];

struct Run {
    stdout: String,
    stderr: String,
}

/// Runs Chromium headless on `url` with a fresh profile; kills it after two minutes.
fn chromium(extra: &[&str], url: &str) -> Run {
    let profile = tempfile::tempdir().unwrap();
    let mut cmd = Command::new(find_chromium().expect("chromium on PATH"));
    cmd.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--hide-scrollbars",
        "--enable-logging=stderr",
        "--v=0",
        "--virtual-time-budget=5000",
    ])
    .arg(format!("--user-data-dir={}", profile.path().display()))
    .args(extra)
    .arg(url)
    .stdin(Stdio::null())
    .stdout(Stdio::piped())
    .stderr(Stdio::piped());
    let mut child = cmd.spawn().expect("start chromium");
    // Read both pipes on threads so a chatty browser cannot block on a full pipe.
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let t_out = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut out, &mut s).ok();
        s
    });
    let t_err = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut err, &mut s).ok();
        s
    });
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if start.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("chromium did not finish within 120 s");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    Run { stdout: t_out.join().unwrap(), stderr: t_err.join().unwrap() }
}

/// Console messages Chromium logged for the page (`INFO:CONSOLE(...)] "..."` lines). The GPU
/// process's own performance notices about read-backs during the screenshot ("GL Driver
/// Message (OpenGL, Performance, ...)") are not the page's and are left out.
fn console_lines(stderr: &str) -> Vec<&str> {
    stderr
        .lines()
        .filter(|l| l.contains(":CONSOLE"))
        .filter(|l| !(l.contains("GL Driver Message") && l.contains("Performance")))
        .collect()
}

fn attr<'a>(dom: &'a str, tag_start: &str, name: &str) -> Option<&'a str> {
    let tag = &dom[dom.find(tag_start)?..];
    let tag = &tag[..tag.find('>')?];
    let key = format!("{name}=\"");
    let v = &tag[tag.find(&key)? + key.len()..];
    Some(&v[..v.find('"')?])
}

fn make_report(dir: &Path) -> PathBuf {
    let out = write_example(dir, &ExampleOptions::default()).unwrap();
    let status = Command::new(env!("CARGO_BIN_EXE_fringe"))
        .args(["report", out.to_str().unwrap(), "--max-points", "40000"])
        .status()
        .unwrap();
    assert!(status.success());
    let html = out.join("report.html");
    assert!(html.is_file());
    html
}

#[test]
fn report_loads_in_headless_chromium_without_errors_and_is_not_blank() {
    if find_chromium().is_none() {
        let ci = std::env::var("CI").is_ok_and(|v| v == "true");
        assert!(!ci, "CI=true but no `{CHROMIUM}` on PATH: the browser test cannot run");
        eprintln!("skipping: no `{CHROMIUM}` on PATH (Debian: apt-get install -y chromium)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let html = make_report(dir.path());
    let url = format!("file://{}", html.display());
    let swiftshader = ["--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"];

    // 1. DOM after load with WebGL on SwiftShader: no script errors, the viewer drew.
    let mut args = swiftshader.to_vec();
    args.push("--dump-dom");
    let run = chromium(&args, &url);
    let dom = &run.stdout;
    assert_eq!(attr(dom, "<body", "data-loaded"), Some("true"), "page did not finish loading");
    let errors = attr(dom, "<pre id=\"report-status\"", "data-errors");
    assert_eq!(
        errors,
        Some("0"),
        "script errors: {}",
        dom.split("report-status").nth(1).unwrap_or("")
    );
    assert_eq!(attr(dom, "<body", "data-viewer"), Some("webgl"), "WebGL viewer did not start");
    assert_eq!(attr(dom, "<body", "data-points"), Some("40000"));
    let console = console_lines(&run.stderr);
    assert!(console.is_empty(), "console messages: {console:#?}");

    // 2. Without WebGL: a clear message and the static view, still no errors.
    let run = chromium(&["--disable-webgl", "--disable-3d-apis", "--dump-dom"], &url);
    let dom = &run.stdout;
    assert_eq!(attr(dom, "<body", "data-loaded"), Some("true"));
    assert_eq!(attr(dom, "<pre id=\"report-status\"", "data-errors"), Some("0"));
    assert_eq!(attr(dom, "<body", "data-viewer"), Some("no-webgl"));
    assert!(dom.contains("WebGL is not available in this browser"));
    let console = console_lines(&run.stderr);
    assert!(console.is_empty(), "console messages without WebGL: {console:#?}");

    // 3. Screenshot of the whole page: the top is a real page, the canvas shows points.
    let shot = dir.path().join("shot.png");
    let mut args = swiftshader.to_vec();
    let shot_arg = format!("--screenshot={}", shot.display());
    args.extend(["--window-size=1400,14000", shot_arg.as_str()]);
    let run = chromium(&args, &url);
    let console = console_lines(&run.stderr);
    assert!(console.is_empty(), "console messages during the screenshot: {console:#?}");
    let img = image::open(&shot).expect("screenshot written").to_rgb8();
    let (w, h) = img.dimensions();
    assert!(w >= 1400 && h >= 2000, "{w}x{h}");
    // Top of the page: header, summary and frames — plenty of non-background pixels.
    let bg = img.get_pixel(w - 3, h - 3).0;
    let top = (0..1800.min(h)).flat_map(|y| (0..w).map(move |x| (x, y)));
    let (mut n, mut differ, mut sum, mut sum2) = (0u64, 0u64, 0f64, 0f64);
    for (x, y) in top {
        let p = img.get_pixel(x, y).0;
        let l = 0.299 * f64::from(p[0]) + 0.587 * f64::from(p[1]) + 0.114 * f64::from(p[2]);
        n += 1;
        sum += l;
        sum2 += l * l;
        if p.iter().zip(bg).any(|(&a, b)| a.abs_diff(b) > 16) {
            differ += 1;
        }
    }
    let var = sum2 / n as f64 - (sum / n as f64).powi(2);
    let frac = differ as f64 / n as f64;
    eprintln!("screenshot {w}x{h}: top variance {var:.0}, non-background fraction {frac:.3}");
    assert!(var > 500.0, "top of the page looks blank (variance {var})");
    assert!(frac > 0.2, "top of the page looks blank ({frac})");
    // The WebGL canvas: rows dominated by its clear colour, with drawn points inside.
    let canvas_rows: Vec<u32> = (0..h)
        .filter(|&y| (0..w).filter(|&x| img.get_pixel(x, y).0 == CANVAS_BG).count() > 600)
        .collect();
    assert!(canvas_rows.len() > 300, "viewer canvas not found ({} rows)", canvas_rows.len());
    let (y0, y1) = (canvas_rows[0], *canvas_rows.last().unwrap());
    let xs: Vec<u32> = (0..w).filter(|&x| img.get_pixel(x, (y0 + y1) / 2).0 == CANVAS_BG).collect();
    let (x0, x1) = (xs[0], *xs.last().unwrap());
    let drawn = (y0..=y1)
        .flat_map(|y| (x0..=x1).map(move |x| (x, y)))
        .filter(|&(x, y)| {
            let p = img.get_pixel(x, y).0;
            p.iter().zip(CANVAS_BG).map(|(&a, b)| u32::from(a.abs_diff(b))).sum::<u32>() > 60
        })
        .count();
    eprintln!("viewer canvas rows {y0}..{y1}, columns {x0}..{x1}: {drawn} drawn pixels");
    assert!(drawn > 5000, "the point cloud was not drawn ({drawn} pixels)");
}

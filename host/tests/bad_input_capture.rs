//! Bad capture folders and output folders given to `fringe reconstruct`: each class of bad input
//! is refused with a message naming the file, field or option and the limit, within bounded
//! memory, touching nothing outside the output.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

const W: u32 = 40;
const H: u32 = 6;
const FREQS: [u32; 3] = [73, 64, 56];
const STEPS: u32 = 4;
/// Address-space limit of the resource cases: 1 GiB.
const MEMORY_LIMIT: u64 = 1 << 30;

/// Writes a valid 3-frequency 4-step capture of `W × H` 8-bit frames into `dir`; returns the
/// file names.
fn write_capture(dir: &Path) -> Vec<String> {
    let mut files = Vec::new();
    for &f in &FREQS {
        for k in 0..STEPS {
            let img = image::GrayImage::from_fn(W, H, |x, _| {
                let phi =
                    std::f64::consts::TAU * f64::from(f) * (10.0 + 20.0 * f64::from(x)) / 912.0;
                let d = std::f64::consts::TAU * f64::from(k) / f64::from(STEPS);
                image::Luma([(120.0 + 90.0 * (phi + d).cos()).round() as u8])
            });
            let name = format!("f{f}_s{k}.png");
            img.save(dir.join(&name)).unwrap();
            files.push(name);
        }
    }
    write_toml(dir, "frequencies = [73, 64, 56]", &files);
    files
}

fn write_toml(dir: &Path, freqs: &str, files: &[String]) {
    let list: Vec<String> = files.iter().map(|f| format!("\"{f}\"")).collect();
    let toml = format!(
        "[pattern]\nwidth = 912\nheight = 1140\norientation = \"vertical\"\nsteps = {STEPS}\n\
         {freqs}\nshift = 1\noffset = 0.0\n[images]\nfiles = [{}]\n",
        list.join(", ")
    );
    std::fs::write(dir.join("capture.toml"), toml).unwrap();
}

/// Every file under `root` with its bytes (symlinks and FIFOs by name only).
fn snapshot(root: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_owned()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            let m = std::fs::symlink_metadata(&p).unwrap();
            if m.is_dir() {
                stack.push(p);
            } else if m.is_file() {
                out.insert(p.clone(), std::fs::read(&p).unwrap());
            } else {
                out.insert(p, Vec::new());
            }
        }
    }
    out
}

/// Runs `fringe reconstruct DIR --out OUT EXTRA...` under a 1 GiB address-space limit (when
/// `prlimit` exists) and a 60 s timeout; returns (success, stdout+stderr).
fn run(dir: &Path, out: &Path, extra: &[&str]) -> (bool, String) {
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
    let o = cmd.arg("reconstruct").arg(dir).arg("--out").arg(out).args(extra).output().unwrap();
    let text =
        format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    (o.status.success(), text)
}

/// A failing case: non-zero exit, every needle in the message, nothing in `root` changed except
/// that OUT does not exist.
fn refused(root: &Path, dir: &Path, out: &Path, extra: &[&str], needles: &[&str]) -> String {
    let before = snapshot(root);
    let (ok, text) = run(dir, out, extra);
    assert!(!ok, "expected a refusal, got success:\n{text}");
    for n in needles {
        assert!(text.contains(n), "message lacks {n:?}:\n{text}");
    }
    assert!(!text.contains("panicked"), "{text}");
    assert_eq!(snapshot(root), before, "files changed by a refused run:\n{text}");
    text
}

fn setup() -> (tempfile::TempDir, PathBuf, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    let cap = tmp.path().join("cap");
    std::fs::create_dir(&cap).unwrap();
    let out = tmp.path().join("out");
    (tmp, cap, out)
}

/// A PNG of nothing but a signature and an IHDR claiming `w × h`, `bits`, `colour`.
fn png_header_only(w: u32, h: u32, bits: u8, colour: u8) -> Vec<u8> {
    let mut b = b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR".to_vec();
    b.extend_from_slice(&w.to_be_bytes());
    b.extend_from_slice(&h.to_be_bytes());
    b.extend_from_slice(&[bits, colour, 0, 0, 0, 0, 0, 0, 0]);
    b
}

#[test]
fn frequencies_beyond_nyquist_are_refused_before_any_allocation() {
    let (tmp, cap, out) = setup();
    let files = write_capture(&cap);
    for (freqs, f) in [
        ("frequencies = [4294967295, 4294967294, 4294967293]", "4294967295"),
        ("frequencies = [1000000007, 1000000000, 999999937]", "1000000007"),
        ("frequencies = [73, 64, 560]", "560"),
    ] {
        write_toml(&cap, freqs, &files);
        for unwrap in ["number-theoretic", "auto", "fused"] {
            refused(
                tmp.path(),
                &cap,
                &out,
                &["--unwrap", unwrap],
                &["capture.toml", "pattern.frequencies", f, "Nyquist limit of 456"],
            );
        }
    }
}

#[test]
fn pattern_sizes_and_step_counts_beyond_any_projector_are_refused() {
    let (tmp, cap, out) = setup();
    let files = write_capture(&cap);
    let path = cap.join("capture.toml");
    let good = std::fs::read_to_string(&path).unwrap();
    for (from, to, needles) in [
        ("width = 912", "width = 4294967295", ["pattern.width", "1..=16384", "4294967295x1140"]),
        ("height = 1140", "height = 0", ["pattern.width", "1..=16384", "912x0"]),
        ("steps = 4", "steps = 100000", ["pattern.steps", "1..=64", "100000"]),
    ] {
        std::fs::write(&path, good.replace(from, to)).unwrap();
        refused(tmp.path(), &cap, &out, &[], &needles);
    }
    write_toml(&cap, "frequencies = [73, 64, 56]", &files);
}

#[test]
fn oversized_frame_headers_are_refused_before_decoding() {
    let (tmp, cap, out) = setup();
    let files = write_capture(&cap);
    // Twelve frames each claiming 20000 × 20000 (400 Mpx): refused from the header alone.
    for f in &files {
        std::fs::write(cap.join(f), png_header_only(20000, 20000, 8, 0)).unwrap();
    }
    refused(tmp.path(), &cap, &out, &[], &["f73_s0.png", "20000x20000", "67108864 pixels"]);
    // One frame of another size than the first: refused by header, naming both.
    let files = write_capture(&cap);
    std::fs::write(cap.join(&files[5]), png_header_only(4000, 4000, 8, 0)).unwrap();
    refused(tmp.path(), &cap, &out, &[], &["f64_s1.png", "4000x4000", "f73_s0.png is 40x6"]);
}

#[test]
fn palette_low_depth_colour_and_duplicate_frames_are_refused() {
    let (tmp, cap, out) = setup();
    let files = write_capture(&cap);
    std::fs::write(cap.join(&files[2]), png_header_only(W, H, 8, 3)).unwrap();
    refused(tmp.path(), &cap, &out, &[], &["f73_s2.png", "palette", "8- or 16-bit grey"]);
    std::fs::write(cap.join(&files[2]), png_header_only(W, H, 4, 0)).unwrap();
    refused(tmp.path(), &cap, &out, &[], &["f73_s2.png", "4-bit", "8 or 16 bits"]);
    // A real RGB frame among grey ones.
    write_capture(&cap);
    image::RgbImage::from_pixel(W, H, image::Rgb([100, 120, 140]))
        .save(cap.join(&files[7]))
        .unwrap();
    refused(
        tmp.path(),
        &cap,
        &out,
        &[],
        &["f64_s3.png", "8-bit RGB", "same size, bit depth and colour type"],
    );
    write_capture(&cap);
    let mut dup = files.clone();
    dup[4] = dup[3].clone();
    write_toml(&cap, "frequencies = [73, 64, 56]", &dup);
    refused(
        tmp.path(),
        &cap,
        &out,
        &[],
        &["images.files", "f73_s3.png", "twice", "entries 4 and 5"],
    );
    // The same file under another name, or through a symbolic link.
    dup[4] = format!("./{}", dup[3]);
    write_toml(&cap, "frequencies = [73, 64, 56]", &dup);
    let needles = ["images.files", "entries 4 (\"f73_s3.png\") and 5", "same file"];
    refused(tmp.path(), &cap, &out, &[], &needles);
    dup[4] = "link.png".into();
    std::os::unix::fs::symlink(cap.join(&dup[3]), cap.join("link.png")).unwrap();
    write_toml(&cap, "frequencies = [73, 64, 56]", &dup);
    refused(tmp.path(), &cap, &out, &[], &["entries 4 (\"f73_s3.png\") and 5 (\"link.png\")"]);
    std::fs::remove_file(cap.join("link.png")).unwrap();
}

#[test]
fn fifos_devices_and_files_outside_the_capture_are_refused() {
    let (tmp, cap, out) = setup();
    let files = write_capture(&cap);
    // A FIFO as a frame: refused without blocking (the test would hang otherwise).
    let fifo = cap.join(&files[0]);
    std::fs::remove_file(&fifo).unwrap();
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    refused(tmp.path(), &cap, &out, &[], &["f73_s0.png", "not a regular file (a FIFO)"]);
    std::fs::remove_file(&fifo).unwrap();
    write_capture(&cap);
    // capture.toml linked to /dev/zero.
    std::fs::remove_file(cap.join("capture.toml")).unwrap();
    std::os::unix::fs::symlink("/dev/zero", cap.join("capture.toml")).unwrap();
    refused(tmp.path(), &cap, &out, &[], &["capture.toml", "a character device"]);
    std::fs::remove_file(cap.join("capture.toml")).unwrap();
    // Entries outside the folder: absolute, `..`, a link pointing out.
    let other = tmp.path().join("other");
    std::fs::create_dir(&other).unwrap();
    std::fs::copy(cap.join(&files[1]), other.join("x.png")).unwrap();
    std::os::unix::fs::symlink(other.join("x.png"), cap.join("link.png")).unwrap();
    for bad in ["/etc/passwd", "../other/x.png", "link.png"] {
        let mut list = files.clone();
        list[1] = bad.into();
        write_toml(&cap, "frequencies = [73, 64, 56]", &list);
        refused(tmp.path(), &cap, &out, &[], &[bad, "lies outside", "inside their folder"]);
    }
    // ... unless the flag allows it.
    let mut list = files.clone();
    list[1] = "../other/x.png".into();
    write_toml(&cap, "frequencies = [73, 64, 56]", &list);
    let (ok, text) = run(&cap, &out, &["--allow-outside-files"]);
    assert!(ok, "{text}");
}

#[test]
fn the_output_never_overlaps_the_input_and_is_replaced_as_a_whole() {
    let (tmp, cap, out) = setup();
    write_capture(&cap);
    let root = tmp.path();
    refused(root, &cap, &cap, &[], &["output folder", "is the input folder"]);
    refused(root, &cap, &cap.join("o"), &[], &["lies inside the input folder"]);
    refused(root, &cap, root, &[], &["contains the input folder"]);
    // A foreign non-empty folder is refused; nothing in it is touched.
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("thesis.tex"), "years of work").unwrap();
    refused(root, &cap, &out, &[], &["out", "not empty", "reconstruction.json"]);
    std::fs::remove_file(out.join("thesis.tex")).unwrap();
    // A previous output is replaced whole: no stale file of the first run survives.
    let (ok, text) = run(&cap, &out, &[]);
    assert!(ok, "{text}");
    std::fs::write(out.join("depth.npy"), "stale").unwrap();
    std::fs::create_dir_all(out.join("intermediate/old")).unwrap();
    let (ok, text) = run(&cap, &out, &["--no-intermediates"]);
    assert!(ok, "{text}");
    assert!(!out.join("depth.npy").exists() && !out.join("intermediate").exists());
    let siblings: Vec<_> =
        std::fs::read_dir(root).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(siblings.len(), 2, "staging folders left behind: {siblings:?}");
    // An unwritable output is found before any frame is decoded.
    std::fs::write(root.join("file"), "x").unwrap();
    let msg = refused(root, &cap, &root.join("file/sub"), &[], &["file", "cannot write"]);
    assert!(!msg.contains("decoding"), "{msg}");
}

#[test]
fn no_valid_pixel_is_an_error_naming_the_test() {
    let (tmp, cap, out) = setup();
    write_capture(&cap);
    refused(
        tmp.path(),
        &cap,
        &out,
        &["--saturation", "0"],
        &["no valid pixel", "saturation level 0", "--saturation"],
    );
    refused(
        tmp.path(),
        &cap,
        &out,
        &["--min-modulation", "1000"],
        &["no valid pixel", "modulation below 1000", "--min-modulation"],
    );
}

#[test]
fn messages_name_field_and_line_and_say_nothing_twice() {
    let (tmp, cap, out) = setup();
    let files = write_capture(&cap);
    let text = std::fs::read_to_string(cap.join("capture.toml")).unwrap();
    std::fs::write(cap.join("capture.toml"), text.replace("steps = 4", "steps = \"four\""))
        .unwrap();
    let msg = refused(
        tmp.path(),
        &cap,
        &out,
        &[],
        &["capture.toml", "line 5", "steps = \"four\"", "invalid type"],
    );
    assert_eq!(msg.matches("capture.toml").count(), 1, "{msg}");
    write_capture(&cap);
    std::fs::remove_file(cap.join(&files[0])).unwrap();
    let msg = refused(tmp.path(), &cap, &out, &[], &["f73_s0.png", "No such file or directory"]);
    assert_eq!(msg.matches("No such file").count(), 1, "{msg}");
    let msg = refused(tmp.path(), &tmp.path().join("nope"), &out, &[], &["nope", "No such file"]);
    assert_eq!(msg.matches("No such file").count(), 1, "{msg}");
    // A byte-order mark is accepted.
    write_capture(&cap);
    let text = std::fs::read_to_string(cap.join("capture.toml")).unwrap();
    std::fs::write(cap.join("capture.toml"), format!("\u{feff}{text}")).unwrap();
    let (ok, text) = run(&cap, &out, &[]);
    assert!(ok, "{text}");
}

#[test]
fn report_panels_are_bounded_and_stay_inside_the_folder() {
    let (tmp, cap, out) = setup();
    write_capture(&cap);
    let (ok, text) = run(&cap, &out, &["--intermediates"]);
    assert!(ok, "{text}");
    let manifest_path = out.join("reconstruction.json");
    let original: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&manifest_path).unwrap()).unwrap();
    let secret = tmp.path().join("secret.npy");
    std::fs::write(
        &secret,
        fringe_recon::io::npy::encode(&[H as usize, W as usize], &[7.0f32; (W * H) as usize]),
    )
    .unwrap();
    let report = |m: &serde_json::Value| {
        std::fs::write(&manifest_path, serde_json::to_vec(m).unwrap()).unwrap();
        let o =
            Command::new(env!("CARGO_BIN_EXE_fringe")).arg("report").arg(&out).output().unwrap();
        (
            o.status.success(),
            format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr)),
        )
    };
    // 2000 panels: refused at once, naming the count and the limit.
    let mut m = original.clone();
    let one = m["panels"][0].clone();
    m["panels"] = serde_json::Value::Array(vec![one; 2000]);
    let (ok, text) = report(&m);
    assert!(!ok && text.contains("2000 entries") && text.contains("at most 64"), "{text}");
    // Panels outside the folder are not read (so never embedded), with a note naming them.
    let mut m = original.clone();
    m["panels"][0]["file"] = serde_json::json!(secret.display().to_string());
    m["panels"][1]["file"] = serde_json::json!("../secret.npy");
    let (ok, text) = report(&m);
    assert!(ok, "{text}");
    let html: String = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "html"))
        .map(|p| std::fs::read_to_string(p).unwrap())
        .collect();
    assert!(html.contains("lies outside"), "no note about the outside panels");
    assert!(!html.contains("secret.npy not shown") || html.contains("outside"));
    let html_of = |out: &Path| -> String {
        std::fs::read_dir(out)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "html"))
            .map(|p| std::fs::read_to_string(p).unwrap())
            .collect()
    };
    // The FTP spectrum is read as a panel is: outside the folder, a FIFO (which would block),
    // or a PNG claiming 60000 x 60000 pixels (decoded within the map budget) is only a note.
    let fifo = out.join("fifo.npy");
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    std::fs::write(out.join("bomb.png"), png_header_only(60000, 60000, 8, 0)).unwrap();
    for (file, needle) in [
        ("../secret.npy", "lies outside"),
        ("fifo.npy", "not a regular file"),
        ("bomb.png", "FTP spectrum bomb.png not shown"),
    ] {
        let mut m = original.clone();
        m["ftp"] = serde_json::json!({"spectrum": file});
        let (ok, text) = report(&m);
        assert!(ok, "{file}: {text}");
        assert!(html_of(&out).contains(needle), "{file}: no note {needle:?}");
    }
    std::fs::remove_file(&fifo).unwrap();
    // The report never replaces an input: the manifest, an output it lists, a capture file.
    std::fs::write(&manifest_path, serde_json::to_vec(&original).unwrap()).unwrap();
    let before = snapshot(tmp.path());
    for target in [manifest_path.clone(), out.join("phase.npy"), cap.join("report.html")] {
        let o = Command::new(env!("CARGO_BIN_EXE_fringe"))
            .args(["report", out.to_str().unwrap(), "--out", target.to_str().unwrap()])
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && text.contains("an input of the report"), "{text}");
    }
    assert_eq!(snapshot(tmp.path()), before, "a refused report changed files");
}

/// A change to a rig.
type RigEdit = Box<dyn Fn(&mut fringe_recon::Rig)>;

/// The virtual rig's calibration for the `W × H` test camera.
fn sim_rig() -> fringe_recon::Rig {
    fringe_sim::setup::default_rig(W, H)
}

#[test]
fn a_rig_that_does_not_fit_the_capture_is_refused_before_any_frame_is_decoded() {
    let (tmp, cap, out) = setup();
    let files = write_capture(&cap);
    let rig_path = cap.join("rig.toml");
    // Frames whose headers are right but whose pixels cannot be decoded: a refusal naming the
    // rig shows that the rig was checked against the headers alone.
    for f in &files {
        std::fs::write(cap.join(f), png_header_only(W, H, 8, 0)).unwrap();
    }
    let mut r = sim_rig();
    r.projector.width = 1824;
    std::fs::write(&rig_path, r.to_toml()).unwrap();
    refused(tmp.path(), &cap, &out, &[], &["rig.toml", "1824x1140", "need 912x1140", "native"]);
    let mut r = sim_rig();
    r.camera.width = 64;
    std::fs::write(&rig_path, r.to_toml()).unwrap();
    refused(
        tmp.path(),
        &cap,
        &out,
        &["--no-triangulate"],
        &["rig.toml", "camera is 64x6 but the frames are 40x6", "f73_s0.png"],
    );
}

#[test]
fn implausible_rig_geometry_is_refused_or_warned_with_the_reason() {
    let (tmp, cap, out) = setup();
    write_capture(&cap);
    let rig_path = cap.join("rig.toml");
    let cases: Vec<(RigEdit, &[&str])> = vec![
        (Box::new(|r| r.pose.rotation[0][1] = f64::NAN), &["pose.rotation", "NaN"]),
        (Box::new(|r| r.pose.translation = [0.0; 3]), &["baseline", "at least 1 mm"]),
        (Box::new(|r| r.camera.distortion[0] = 1e30), &["camera.distortion", "not a lens"]),
        (Box::new(|r| r.projector.cx = 1e6), &["lights none of the camera's view"]),
    ];
    for (edit, needles) in cases {
        let mut r = sim_rig();
        edit(&mut r);
        std::fs::write(&rig_path, r.to_toml()).unwrap();
        let mut all = vec!["rig.toml"];
        all.extend_from_slice(needles);
        refused(tmp.path(), &cap, &out, &[], &all);
    }
    // A wrong type names the field and its line in the file as written.
    let text = sim_rig().to_toml().replacen("fy = ", "fy = \"tall\" #", 1);
    let line = text.lines().position(|l| l.contains("\"tall\"")).unwrap() + 1;
    std::fs::write(&rig_path, text).unwrap();
    refused(
        tmp.path(),
        &cap,
        &out,
        &[],
        &["rig.toml", &format!("line {line} (fy = \"tall\""), "invalid type"],
    );
}

#[test]
fn a_non_utf8_capture_path_is_kept_exactly_in_the_manifest() {
    use std::os::unix::ffi::{OsStrExt, OsStringExt};
    let tmp = tempfile::tempdir().unwrap();
    let name = std::ffi::OsString::from_vec(b"cap-\xff\xfe".to_vec());
    let cap = tmp.path().join(&name);
    std::fs::create_dir(&cap).unwrap();
    write_capture(&cap);
    let out = tmp.path().join("out");
    let (ok, text) = run(&cap, &out, &["--no-intermediates"]);
    assert!(ok, "{text}");
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("reconstruction.json")).unwrap()).unwrap();
    let bytes: Vec<u8> = m["capture_path_bytes"]
        .as_array()
        .expect("capture_path_bytes for a path that is not UTF-8")
        .iter()
        .map(|b| b.as_u64().unwrap() as u8)
        .collect();
    let real = std::fs::canonicalize(&cap).unwrap();
    assert_eq!(bytes, real.as_os_str().as_bytes());
}

#[test]
fn a_run_that_cannot_write_everything_leaves_the_previous_output_whole() {
    let (_tmp, cap, out) = setup();
    write_capture(&cap);
    let (ok, text) = run(&cap, &out, &[]);
    assert!(ok, "{text}");
    let before = snapshot(&out);
    if !Path::new("/usr/bin/prlimit").exists() {
        assert!(std::env::var("CI").as_deref() != Ok("true"), "prlimit is missing under CI");
        eprintln!("prlimit not found: the full-disk case is not run");
        return;
    }
    // A file-size limit of 1 KiB stands for a full disk: the first output larger than that
    // fails (EFBIG, or SIGXFSZ ends the run), after some smaller ones were written.
    let o = Command::new("/usr/bin/prlimit")
        .arg("--fsize=1024")
        .arg(env!("CARGO_BIN_EXE_fringe"))
        .arg("reconstruct")
        .arg(&cap)
        .arg("--out")
        .arg(&out)
        .arg("--min-modulation")
        .arg("6")
        .output()
        .unwrap();
    assert!(!o.status.success(), "the run under a 1 KiB file limit succeeded");
    assert_eq!(snapshot(&out), before, "the previous output was changed by a failed run");
}

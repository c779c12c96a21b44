//! [`build`]: the report of one OUT folder, one function per section of the page — captured
//! frames, listed panels, spectrum, standard outputs, depth and errors, figures, point cloud,
//! summary.

use std::path::{Path, PathBuf};

use fringe_recon::capture::{CaptureSpec, RIG_FILE};
use fringe_recon::io::ply;
use fringe_recon::rig::Rig;
use fringe_viz::{self as viz, Colormap};

use super::{
    Overlay, Panel, ReportError, ReportOptions, ReportSummary, ScaleBar, delta_text, fmt_value,
    gradient_css, json_short, nonempty, percentile, pipeline_steps, render, section_intro,
};
use crate::cloud::Cloud;
use crate::guard;
use crate::html::{CloudHtml, FigureHtml, PageHtml};
use crate::kinds::{self, Context, Section};
use crate::manifest::{self, FtpWindow, Manifest};
use crate::maps::{self, Map};

/// What the sections collect: the panels in page order, and notes on what is not shown.
struct Page<'a> {
    out_dir: &'a Path,
    opts: &'a ReportOptions,
    m: Manifest,
    ctx: Context,
    panels: Vec<Panel>,
    notes: Vec<String>,
}

impl Page<'_> {
    /// A panel of `map` with the kind's description and no marks.
    fn plain(&self, info: kinds::KindInfo, kind: &str, source: String, map: Map) -> Panel {
        Panel {
            info,
            kind: kind.into(),
            source,
            map,
            overlays: Vec::new(),
            scale_bar: None,
            max_side: self.opts.panel_side,
            spectrum: kind == "spectrum",
        }
    }
}

/// Writes the report of OUT folder `out_dir`; see the crate docs.
pub fn build(out_dir: &Path, opts: &ReportOptions) -> Result<ReportSummary, ReportError> {
    opts.check()?;
    if !out_dir.is_dir() {
        return Err(ReportError::NotAFolder(out_dir.to_path_buf()));
    }
    let m = Manifest::load(out_dir)?;
    guard::check_panel_count(&m, &out_dir.join(manifest::MANIFEST_FILE))?;
    let html_path = opts.html.clone().unwrap_or_else(|| out_dir.join("report.html"));
    guard::check_html_out(&html_path, out_dir, &m)?;
    let ctx = Context {
        ftp: m.is_ftp(),
        unwrap: m.unwrap.clone(),
        frequencies: m.frequencies.iter().map(|&f| f64::from(f)).collect(),
        steps: m.steps,
    };
    let mut page = Page { out_dir, opts, m, ctx, panels: Vec::new(), notes: Vec::new() };
    let (first_frame, rig) = frames(&mut page);
    let listed = listed(&mut page);
    if !listed.iter().any(|k| k == "spectrum") {
        spectrum(&mut page, first_frame);
    }
    standard_outputs(&mut page, &listed);
    depth_and_errors(&mut page, &listed, rig.as_ref());
    // Order: stable, so the manifest's order is kept within a section.
    page.panels.sort_by_key(|p| p.info.section);
    let png_dir = opts.png_dir.clone().unwrap_or_else(|| out_dir.join("report"));
    std::fs::create_dir_all(&png_dir)
        .map_err(|source| ReportError::Write { path: png_dir.clone(), source })?;
    let (sections, mut pngs) = figures(&page, &png_dir)?;
    let (cloud, points) = point_cloud(&page, &png_dir, &mut pngs)?;
    if let Err(why) = &cloud {
        page.notes.push(why.clone());
    }
    let html = PageHtml {
        title: "Fringe projection: how this scan was reconstructed".into(),
        subtitle: format!(
            "{} · {} · {}",
            page.m.capture.as_deref().unwrap_or("unknown capture"),
            page.m.method.as_deref().unwrap_or("?"),
            page.m.unwrap.as_deref().unwrap_or("?")
        ),
        summary: summary(out_dir, &page.m),
        steps: pipeline_steps(&page.m, &page.ctx),
        warnings: page.m.warnings.clone(),
        notes: page.notes.clone(),
        sections,
        cloud,
        footer: "Equation numbers refer to the fringe-projection paper in the project's \
                 reference folder (§2.2 phase calculation, §2.3 multi-frequency heterodyne). \
                 Written by fringe report; the page is self-contained and works offline."
            .into(),
    };
    let text = crate::html::page(&html);
    fringe_recon::io::atomic_write(&html_path, text.as_bytes())
        .map_err(|source| ReportError::Write { path: html_path.clone(), source })?;
    Ok(ReportSummary {
        html: html_path,
        html_bytes: text.len(),
        pngs,
        points_shown: points.0,
        points_total: points.1,
        notes: page.notes,
    })
}

/// The captured frames of the capture folder the manifest names; returns the first frame (for
/// a computed spectrum) and the capture's rig (for the lateral scale).
fn frames(page: &mut Page<'_>) -> (Option<(Map, String)>, Option<Rig>) {
    let Some(dir) = page.m.capture.as_ref().map(PathBuf::from) else {
        page.notes.push("Captured frames not shown: the manifest names no capture folder.".into());
        return (None, None);
    };
    if !dir.is_dir() {
        page.notes.push(format!(
            "Captured frames not shown: the capture folder {} named in the manifest is not there.",
            dir.display()
        ));
        return (None, None);
    }
    let mut rig = None;
    let rig_path = dir.join(RIG_FILE);
    if rig_path.is_file() {
        match Rig::load(&rig_path) {
            Ok(r) => rig = Some(r),
            Err(e) => page.notes.push(format!("rig.toml not used: {e}")),
        }
    }
    let spec = match CaptureSpec::load(&dir) {
        Ok(spec) => spec,
        Err(e) => {
            page.notes.push(format!("Captured frames not shown: {e}"));
            return (None, rig);
        }
    };
    let max = page.opts.max_frames;
    let total = spec.images.files.len();
    if total > max {
        page.notes.push(format!("The capture has {total} frames; the first {max} are shown."));
    }
    let mut first = None;
    for (i, file) in spec.images.files.iter().enumerate().take(max) {
        let path = dir.join(file);
        let img = guard::read_image_inside(&dir, file, &page.m);
        let img = match img {
            Ok(g) => g,
            Err(e) => {
                page.notes.push(format!("frame {} not shown: {e}", path.display()));
                continue;
            }
        };
        let steps = spec.pattern.steps.max(1) as usize;
        let (fi, k) = (i / steps, (i % steps) as u32);
        let f = spec.pattern.frequencies.get(fi).copied().unwrap_or(0);
        let delta = delta_text(k, spec.pattern.steps, spec.pattern.shift);
        let mut info = kinds::describe("frame", file, &page.ctx);
        info.title = if spec.pattern.steps > 1 {
            format!("Frame f = {f}, step k = {k} (δ = {delta})")
        } else {
            format!("Frame f = {f}")
        };
        info.range = fringe_viz::Range::Fixed(0.0, img.full_scale);
        if first.is_none() {
            first = Some((img.map.clone(), file.clone()));
        }
        let mut p = page.plain(info, "frame", format!("capture: {}", path.display()), img.map);
        p.max_side = page.opts.frame_side;
        page.panels.push(p);
    }
    (first, rig)
}

/// The FTP window as a mark on a spectrum of `width × height`.
fn window_overlay(m: &Manifest, w: &FtpWindow, width: usize, height: usize) -> Overlay {
    // DC pixel of the shifted spectrum: `ftp.spectrum_dc` when the writer states it, else
    // `(W/2, H/2)` (the output folder's fft-shift convention).
    let dc = m.entries.ftp.as_ref().and_then(|f| f.spectrum_dc).map(|d| d.map(|x| x as f64));
    Overlay::Window {
        rect: w.shape.starts_with("rect"),
        cx: dc.map_or((width / 2) as f64, |d| d[0]) + f64::from(w.center[0]),
        cy: dc.map_or((height / 2) as f64, |d| d[1]) + f64::from(w.center[1]),
        rx: f64::from(w.radius[0].abs()),
        ry: f64::from(w.radius[1].abs()),
        label: format!("{} window", w.shape),
    }
}

/// The panels the manifest lists, rendered generically by kind; returns their kinds.
fn listed(page: &mut Page<'_>) -> Vec<String> {
    let window = page.m.entries.ftp.as_ref().and_then(|f| f.window.clone());
    let mut kinds_listed = Vec::new();
    if page.m.panels.is_empty() {
        page.notes.push(
            "No intermediate maps (wrapped phases, beats, fringe orders): reconstruct with \
             `fringe reconstruct ... --intermediates` to have them in the report."
                .into(),
        );
    }
    for entry in page.m.panels.clone() {
        let map = guard::read_inside(page.out_dir, &entry.file, &page.m);
        let map = match map {
            Ok(map) => map,
            Err(e) => {
                page.notes.push(format!("panel {} ({}) not shown: {e}", entry.file, entry.kind));
                continue;
            }
        };
        let mut info = kinds::describe(&entry.kind, &entry.file, &page.ctx);
        if let Some(t) = nonempty(&entry.title) {
            info.title = t.to_owned();
        }
        if let Some(eq) = nonempty(&entry.equation) {
            info.equation = eq.to_owned();
        }
        if let Some(u) = nonempty(&entry.units) {
            info.units = u.to_owned();
        }
        if let Some(c) = nonempty(&entry.caption) {
            info.caption = c.to_owned();
        }
        let mut p = page.plain(info, &entry.kind, entry.file.clone(), map);
        if let (true, Some(w)) = (entry.kind == "spectrum", &window) {
            p.overlays.push(window_overlay(&page.m, w, p.map.width, p.map.height));
        }
        kinds_listed.push(entry.kind.clone());
        page.panels.push(p);
    }
    kinds_listed
}

/// The spectrum: from the manifest's `ftp` table, or computed here from the first frame.
fn spectrum(page: &mut Page<'_>, first_frame: Option<(Map, String)>) {
    let ftp_spec = page.m.entries.ftp.as_ref().and_then(|f| f.spectrum.clone());
    let from_file = ftp_spec.and_then(|f| match guard::read_inside(page.out_dir, &f, &page.m) {
        Ok(map) => Some((map, f)),
        Err(e) => {
            page.notes.push(format!("FTP spectrum {f} not shown: {e}"));
            None
        }
    });
    if let Some((map, file)) = from_file {
        let mut info = kinds::describe("spectrum", &file, &page.ctx);
        info.title = "Log-magnitude spectrum with the FTP filter window".into();
        let mut p = page.plain(info, "spectrum", file, map);
        if let Some(w) = page.m.entries.ftp.as_ref().and_then(|f| f.window.as_ref()) {
            p.overlays.push(window_overlay(&page.m, w, p.map.width, p.map.height));
        }
        page.panels.push(p);
    } else if let Some((frame, file)) = &first_frame {
        let spec = maps::log_spectrum(frame);
        let mut info = kinds::describe("spectrum", "spectrum", &page.ctx);
        info.title = format!("Log-magnitude spectrum of frame {file}");
        info.equation = "eq. 7".into();
        let peak = maps::first_order_peak(&spec);
        info.caption = format!(
            "{} This reconstruction used {} and no FTP filter was applied: the report \
             computed this spectrum of frame {file} itself (mean removed, borders tapered) \
             and marked the strongest first-order lobe{}; the centre of the spectrum is \
             shown enlarged.",
            info.caption,
            page.m.method.as_deref().unwrap_or("phase shifting"),
            peak.map(|[u, v]| format!(" at (u, v) = ({u:.0}, {v:.0}) bins")).unwrap_or_default()
        );
        let (cx, cy) = ((spec.width / 2) as f64, (spec.height / 2) as f64);
        let mut p =
            page.plain(info, "spectrum", format!("computed from capture frame {file}"), spec);
        if let Some([u, v]) = peak {
            p.overlays.push(Overlay::Point { x: cx + u, y: cy + v, label: "+1 order".into() });
        }
        page.panels.push(p);
    } else {
        page.notes.push(
            "No spectrum shown: no FTP spectrum in the manifest and no captured frame to transform."
                .into(),
        );
    }
}

/// A standard output file as a panel, when present; returns its map.
fn add_file(page: &mut Page<'_>, kind: &str, file: &str, title: Option<String>) -> Option<Map> {
    let path = page.out_dir.join(file);
    if !path.is_file() {
        return None;
    }
    match guard::read_inside(page.out_dir, file, &page.m) {
        Ok(map) => {
            let mut info = kinds::describe(kind, file, &page.ctx);
            if let Some(t) = title {
                info.title = t;
            }
            let p = page.plain(info, kind, file.into(), map.clone());
            page.panels.push(p);
            Some(map)
        }
        Err(e) => {
            page.notes.push(format!("{file} not shown: {e}"));
            None
        }
    }
}

/// Phase, modulation and mask, unless the manifest lists them as panels.
fn standard_outputs(page: &mut Page<'_>, listed: &[String]) {
    let has = |k: &str| listed.iter().any(|l| l == k);
    let phase_f = page
        .m
        .phase_frequency
        .map(|f| f.to_string())
        .or_else(|| page.m.frequencies.first().map(|f| format!("{f}")));
    if !has("unwrapped_phase") {
        let t = phase_f.as_ref().map(|f| format!("Unwrapped phase φ, f = {f}"));
        add_file(page, "unwrapped_phase", "phase.npy", t);
    }
    if !has("modulation") {
        add_file(page, "modulation", "modulation.npy", None);
    }
    if !has("mask") {
        add_file(page, "mask", "mask.png", None);
    }
}

/// The height map (unless listed) with its lateral scale, the phase error of `fringe eval`,
/// and the depth error against a simulated capture's truth.
fn depth_and_errors(page: &mut Page<'_>, listed: &[String], rig: Option<&Rig>) {
    let has = |k: &str| listed.iter().any(|l| l == k);
    let depth = page.out_dir.join("depth.npy");
    let depth = if depth.is_file() {
        match guard::read_inside(page.out_dir, "depth.npy", &page.m) {
            Ok(d) => Some(d),
            Err(e) => {
                page.notes.push(format!("depth.npy not used: {e}"));
                None
            }
        }
    } else {
        None
    };
    let scale_bar = match (rig, &depth) {
        (Some(r), Some(d)) => percentile(&d.data, 0.5)
            .map(|z| ScaleBar { mm_per_px: f64::from(z) / r.camera.fx, z_mm: f64::from(z) }),
        _ => None,
    };
    if has("height") {
        for p in page.panels.iter_mut().filter(|p| p.kind == "height") {
            p.scale_bar = scale_bar;
        }
    } else if let Some(d) = &depth {
        height_from_depth(page, d, scale_bar);
    } else {
        page.notes.push(
            "No height map: the OUT folder has no depth.npy (reconstruct with a rig.toml to get one)."
                .into(),
        );
    }
    eval_error(page, has("error"));
    depth_error(page, depth.as_ref(), has("error"));
}

/// The height `h = z_far − z` computed from `depth.npy`.
fn height_from_depth(page: &mut Page<'_>, d: &Map, scale_bar: Option<ScaleBar>) {
    let Some(z_far) = percentile(&d.data, 0.99) else { return };
    let data = d.data.iter().map(|&z| z_far - z).collect();
    let mut info = kinds::describe("height", "depth.npy", &page.ctx);
    info.title = "Height map".into();
    info.caption = format!(
        "{} Computed from depth.npy as h = z_far − z: the height towards the camera above \
         the farthest surface (z_far = {} mm, the 99th percentile of the depth). Yellow = \
         closest to the camera.{}",
        info.caption,
        fmt_value(z_far.into()),
        scale_bar
            .map(|b| format!(
                " The scale bar is the lateral size at the median depth z = {} mm.",
                fmt_value(b.z_mm)
            ))
            .unwrap_or_default()
    );
    let map = Map { width: d.width, height: d.height, data };
    let mut p = page.plain(info, "height", "depth.npy".into(), map);
    p.scale_bar = scale_bar;
    page.panels.push(p);
}

/// The phase error map of `fringe eval` (`evaluation.json`), when no error panel is listed.
fn eval_error(page: &mut Page<'_>, error_listed: bool) {
    let eval_map = page.out_dir.join("phase_error.npy");
    if error_listed || !page.out_dir.join("evaluation.json").is_file() || !eval_map.is_file() {
        return;
    }
    match guard::read_inside(page.out_dir, "phase_error.npy", &page.m) {
        Ok(map) => {
            let mut info = kinds::describe("error", "phase_error.npy", &page.ctx);
            info.title = "Phase error vs. ground truth (fringe eval)".into();
            let p = page.plain(info, "error", "phase_error.npy".into(), map);
            page.panels.push(p);
        }
        Err(e) => page.notes.push(format!("Phase error map not shown: {e}")),
    }
}

/// The depth error against `truth/depth.npy` of a simulated capture, unless one is listed.
fn depth_error(page: &mut Page<'_>, depth: Option<&Map>, error_listed: bool) {
    if page.m.panels.iter().any(|p| p.kind == "error" && p.file.contains("depth")) {
        return;
    }
    const TRUTH_DEPTH: &str = "truth/depth.npy";
    let capture =
        page.m.capture.as_ref().map(PathBuf::from).filter(|c| c.join(TRUTH_DEPTH).is_file());
    match (depth, capture) {
        (Some(d), Some(capture)) => match guard::read_inside(&capture, TRUTH_DEPTH, &page.m) {
            Ok(t) if (t.width, t.height) == (d.width, d.height) => {
                let data = d.data.iter().zip(&t.data).map(|(a, b)| a - b).collect();
                let mut info = kinds::describe("error", "depth_error", &page.ctx);
                info.title = "Depth error vs. ground truth".into();
                info.label = "depth error".into();
                info.units = "mm".into();
                info.caption = "Measured minus true depth from the simulator, mm (blue = \
                                measured too near, red = too far). Noise shows as fine \
                                grain; masked pixels are grey."
                    .into();
                let map = Map { width: d.width, height: d.height, data };
                let truth = capture.join(TRUTH_DEPTH);
                let p = page.plain(info, "error", format!("depth.npy − {}", truth.display()), map);
                page.panels.push(p);
            }
            Ok(_) => page
                .notes
                .push("Depth error not shown: truth/depth.npy has a different size.".into()),
            Err(e) => page.notes.push(format!("Depth error not shown: {e}")),
        },
        _ if page.m.extra.contains_key("truth") && !error_listed => page.notes.push(
            "No error map: the manifest lists no error panel and there is no depth to compare."
                .into(),
        ),
        _ => {}
    }
}

/// The fields of a typed manifest table as `(key, value)`, in key order.
fn object_entries(t: serde_json::Result<serde_json::Value>) -> Vec<(String, serde_json::Value)> {
    match t {
        Ok(serde_json::Value::Object(o)) => o.into_iter().collect(),
        _ => Vec::new(),
    }
}

/// The page's sections: each with its introduction and figures.
type Sections = Vec<(Section, String, Vec<FigureHtml>)>;

/// Numbers and renders every panel into its section, writing the PNGs.
fn figures(page: &Page<'_>, png_dir: &Path) -> Result<(Sections, Vec<PathBuf>), ReportError> {
    let mut pngs = Vec::new();
    let mut sections: Sections =
        Section::ALL.iter().map(|&s| (s, section_intro(s, &page.ctx), Vec::new())).collect();
    let safe = |k: &str| -> String {
        k.chars()
            .map(|c| if c.is_ascii_alphanumeric() || c == '_' || c == '-' { c } else { '_' })
            .collect()
    };
    for (i, p) in page.panels.iter().enumerate() {
        let number = i + 1;
        let title = format!("{number}. {}", p.info.title);
        let (png, range) = render(p, &title)?;
        let name = format!("{number:02}_{}.png", safe(&p.kind));
        let path = png_dir.join(&name);
        fringe_recon::io::atomic_write(&path, &png)
            .map_err(|source| ReportError::Write { path: path.clone(), source })?;
        let source = format!(
            "{} · {}×{} · valid {:.1}% · {} · PNG {}",
            p.source,
            p.map.width,
            p.map.height,
            100.0 * p.map.valid_fraction(),
            range,
            path.strip_prefix(page.out_dir).unwrap_or(&path).display()
        );
        let idx = Section::ALL.iter().position(|&s| s == p.info.section).unwrap_or(0);
        // Frames share one caption: show it on the first only.
        let repeat =
            p.kind == "frame" && sections[idx].2.iter().any(|f| f.caption == p.info.caption);
        sections[idx].2.push(FigureHtml {
            number,
            title: p.info.title.clone(),
            equation: p.info.equation.clone(),
            caption: if repeat { String::new() } else { p.info.caption.clone() },
            source,
            png,
        });
        pngs.push(path);
    }
    Ok((sections, pngs))
}

/// The point cloud of `points.ply`: the 3-D view and its fixed-view picture, or why not.
#[allow(clippy::type_complexity)]
fn point_cloud(
    page: &Page<'_>,
    png_dir: &Path,
    pngs: &mut Vec<PathBuf>,
) -> Result<(Result<CloudHtml, String>, (usize, usize)), ReportError> {
    let ply_path = page.out_dir.join("points.ply");
    if !ply_path.is_file() {
        let why = "No point cloud: the OUT folder has no points.ply (reconstruct with a rig.toml to get one).";
        return Ok((Err(why.to_owned()), (0, 0)));
    }
    let all = match std::fs::read(&ply_path)
        .map_err(|e| e.to_string())
        .and_then(|b| ply::decode(&b).map_err(|e| e.to_string()))
    {
        Err(e) => return Ok((Err(format!("points.ply could not be read: {e}")), (0, 0))),
        Ok(all) if all.is_empty() => {
            return Ok((Err("points.ply holds no points.".into()), (0, 0)));
        }
        Ok(all) => all,
    };
    let c = Cloud::new(&all, page.opts.max_points);
    let points = (c.points.len(), c.total);
    let number = page.panels.len() + 1;
    let name = format!("{number:02}_points.png");
    let title = format!("{number}. Point cloud (fixed view, coloured by height)");
    let fallback_png = match c.render(960, 620, &title) {
        Some(img) => Some(
            viz::encode_png(&img)
                .map_err(|source| ReportError::Render { what: title.clone(), source })?,
        ),
        None => None,
    };
    if let Some(png) = &fallback_png {
        let path = png_dir.join(&name);
        fringe_recon::io::atomic_write(&path, png)
            .map_err(|source| ReportError::Write { path: path.clone(), source })?;
        pngs.push(path);
    }
    let (_, extent) = c.centre_extent();
    let meta = serde_json::json!({
        "n": c.points.len(), "total": c.total, "extent": extent,
        "height_range_mm": [c.height_range.0, c.height_range.1],
        "quality_range": [c.quality_range.0, c.quality_range.1],
    });
    let html = CloudHtml {
        number,
        meta_json: meta.to_string(),
        packed: c.pack(),
        fallback_png,
        caption: format!(
            "Every valid pixel as a point in camera coordinates (mm). Colour by height \
             (h = z_far − z, towards the camera, z_far = {} mm) or by quality (the \
             modulation B of the pixel: bright = strong fringes, precise). {} of {} \
             points shown{}.",
            fmt_value(c.z_far.into()),
            c.points.len(),
            c.total,
            if c.points.len() < c.total {
                " (evenly subsampled; raise --max-points for more)"
            } else {
                ""
            }
        ),
        legends: vec![
            (
                "height".into(),
                gradient_css(Colormap::Viridis),
                format!("{} mm", fmt_value(c.height_range.0.into())),
                format!("{} mm", fmt_value(c.height_range.1.into())),
            ),
            (
                "quality".into(),
                gradient_css(Colormap::Inferno),
                fmt_value(c.quality_range.0.into()),
                fmt_value(c.quality_range.1.into()),
            ),
        ],
        source: format!(
            "points.ply · PNG {}/{name}",
            png_dir.strip_prefix(page.out_dir).unwrap_or(png_dir).display()
        ),
    };
    Ok((Ok(html), points))
}

/// The summary table: what was reconstructed, how, and the manifest's other entries.
fn summary(out_dir: &Path, m: &Manifest) -> Vec<(String, String)> {
    let mut summary: Vec<(String, String)> =
        vec![("OUT folder".into(), out_dir.display().to_string())];
    let mut row = |k: &str, v: Option<String>| {
        if let Some(v) = v {
            summary.push((k.to_owned(), v));
        }
    };
    row("Capture", m.capture.clone());
    row("Method", m.method.clone());
    row("Unwrapping", m.unwrap.clone());
    row("Image size", m.width.zip(m.height).map(|(w, h)| format!("{w} × {h} pixels")));
    row(
        "Frequencies",
        (!m.frequencies.is_empty())
            .then(|| m.frequencies.iter().map(|f| format!("{f}")).collect::<Vec<_>>().join(", ")),
    );
    row("Phase steps", m.steps.map(|s| s.to_string()));
    row("Valid pixels", m.valid_fraction.map(|v| format!("{:.2}%", 100.0 * v)));
    row("orientation", m.orientation.clone());
    row("phase frequency", m.phase_frequency.map(|f| f.to_string()));
    row("phase reference", m.phase_reference.clone());
    row("min modulation", m.min_modulation.map(|v| fmt_value(v.into())));
    row("points", m.points.map(|p| p.to_string()));
    // Errors against a simulator's truth, in manifests of earlier versions (today
    // `evaluation.json` holds them).
    if let Some(t) = m.extra.get("truth").and_then(|t| t.as_object()) {
        for (k, v) in t {
            row(&format!("truth: {}", k.replace('_', " ")), Some(json_short(v)));
        }
    }
    if let Some(w) = m.entries.ftp.as_ref().and_then(|f| f.window.as_ref()) {
        let v = |x: f32| fmt_value(x.into());
        let (c, r) = (w.center, w.radius);
        let text = format!(
            "{} centre (u, v) = ({}, {}) bins, semi-axes ({}, {}) bins",
            w.shape,
            v(c[0]),
            v(c[1]),
            v(r[0]),
            v(r[1])
        );
        row("FTP window", Some(text));
    }
    for (table, v) in object_entries(serde_json::to_value(&m.entries)) {
        for (k, v) in v.as_object().into_iter().flatten() {
            if table == "ftp" && matches!(k.as_str(), "window" | "spectrum") {
                continue;
            }
            let name = if table == "ftp" { format!("FTP {k}") } else { format!("{table} {k}") };
            row(&name.replace('_', " "), Some(json_short(v)));
        }
    }
    for (k, v) in object_entries(serde_json::to_value(m.stage_seconds)) {
        if let Some(s) = v.as_f64() {
            row(&format!("time: {k}"), Some(format!("{} s", fmt_value(s))));
        }
    }
    for (k, v) in m.extra.iter().filter(|(k, _)| *k != "truth") {
        row(&k.replace('_', " "), Some(json_short(v)));
    }
    row(
        "Written by",
        Some(format!(
            "{} {}",
            m.tool.as_deref().unwrap_or("?"),
            m.version.as_deref().unwrap_or("")
        )),
    );
    summary
}

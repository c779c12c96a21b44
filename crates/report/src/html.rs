//! The self-contained HTML page: inline CSS and JavaScript, images as `data:` URIs, the point
//! cloud as base64 inside the page. Nothing is fetched from the network.

use std::fmt::Write as _;

use base64::Engine as _;
use base64::engine::general_purpose::STANDARD as B64;

use crate::kinds::Section;

/// The viewer script (plain WebGL 1, written for this project).
pub const VIEWER_JS: &str = include_str!("viewer.js");

/// Records script errors and `console.error` calls before anything else runs, and publishes
/// their count as `data-errors` on `#report-status` at `load` (read by the headless test).
const ERROR_TRAP_JS: &str = r#"(function () {
  'use strict';
  var errors = [];
  window.__fringeErrors = errors;
  window.addEventListener('error', function (e) { errors.push('error: ' + (e.message || e.type)); }, true);
  window.addEventListener('unhandledrejection', function (e) { errors.push('rejection: ' + String(e.reason)); });
  var original = console.error;
  console.error = function () {
    errors.push('console.error: ' + Array.prototype.join.call(arguments, ' '));
    return original.apply(console, arguments);
  };
  window.addEventListener('load', function () {
    var s = document.getElementById('report-status');
    if (s) {
      s.setAttribute('data-errors', String(errors.length));
      s.textContent = errors.join('\n');
    }
    document.body.setAttribute('data-loaded', 'true');
  });
})();"#;

const CSS: &str = r#"
:root { --ink: #1d2126; --muted: #5b636e; --line: #d9dde3; --card: #ffffff; --bg: #f3f4f6; --accent: #2d6cdf; }
* { box-sizing: border-box; }
body { margin: 0; font: 15px/1.5 system-ui, -apple-system, "Segoe UI", Roboto, "DejaVu Sans", sans-serif; color: var(--ink); background: var(--bg); }
header { background: #1f2a38; color: #f4f6f8; padding: 22px 32px 18px; }
header h1 { margin: 0 0 4px; font-size: 26px; font-weight: 650; }
header p { margin: 0; color: #c7d0db; }
nav { background: #26344a; padding: 6px 32px; position: sticky; top: 0; z-index: 5; }
nav a { color: #dfe7f1; text-decoration: none; margin-right: 16px; font-size: 13.5px; white-space: nowrap; }
nav a:hover { text-decoration: underline; }
main { padding: 8px 32px 40px; max-width: 1700px; }
section { margin-top: 26px; }
h2 { font-size: 21px; margin: 0 0 6px; border-bottom: 2px solid var(--line); padding-bottom: 4px; }
.intro { max-width: 75em; color: #2f353d; margin: 6px 0 12px; }
.summary { display: grid; grid-template-columns: minmax(280px, 1fr) minmax(280px, 1.4fr); gap: 18px; }
table { border-collapse: collapse; background: var(--card); width: 100%; font-size: 14px; }
td, th { border: 1px solid var(--line); padding: 4px 10px; text-align: left; vertical-align: top; }
th { background: #eef1f5; font-weight: 600; width: 38%; }
ol.steps { background: var(--card); border: 1px solid var(--line); margin: 0; padding: 10px 14px 10px 34px; }
ol.steps li { margin: 3px 0; }
.eqref { display: inline-block; background: #e6eefc; color: #1f4fa8; border-radius: 4px; padding: 0 6px; font-size: 12.5px; font-weight: 600; white-space: nowrap; }
.warn { background: #fff4d6; border: 1px solid #f0d48a; padding: 6px 12px; margin: 8px 0; }
.note { background: #eaf3ea; border: 1px solid #b9d8b9; padding: 6px 12px; margin: 8px 0; }
.grid { display: grid; grid-template-columns: repeat(auto-fill, minmax(440px, 1fr)); gap: 16px; }
.grid.small { grid-template-columns: repeat(auto-fill, minmax(250px, 1fr)); }
figure { margin: 0; background: var(--card); border: 1px solid var(--line); border-radius: 6px; padding: 10px; }
figure img { width: 100%; height: auto; display: block; image-rendering: auto; }
figcaption { margin-top: 8px; font-size: 14px; }
figcaption h3 { font-size: 15.5px; margin: 0 0 4px; }
figcaption .src { color: var(--muted); font-size: 12.5px; margin-top: 4px; word-break: break-all; }
.viewer { background: var(--card); border: 1px solid var(--line); border-radius: 6px; padding: 10px; }
.viewer canvas { width: 100%; height: 620px; display: block; background: #1c1e24; border-radius: 4px; cursor: grab; touch-action: none; }
.viewer canvas:active { cursor: grabbing; }
.controls { margin-top: 8px; display: flex; flex-wrap: wrap; gap: 10px; align-items: center; font-size: 14px; }
.controls button { font: inherit; padding: 3px 10px; border: 1px solid #9aa5b4; background: #f7f8fa; border-radius: 4px; cursor: pointer; }
.controls button[aria-pressed="true"] { background: var(--accent); color: #fff; border-color: var(--accent); }
.legend { display: inline-flex; align-items: center; gap: 6px; }
.legend .bar { width: 180px; height: 12px; border: 1px solid #555; display: inline-block; }
.viewer-msg { background: #fff4d6; border: 1px solid #f0d48a; padding: 8px 12px; margin-bottom: 8px; }
footer { color: var(--muted); font-size: 12.5px; padding: 12px 32px 30px; }
@media print { nav { display: none; } .viewer canvas { height: 420px; } figure { break-inside: avoid; } }
"#;

/// HTML-escapes text for element content and attribute values.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// A `data:image/png;base64,...` URI.
pub fn png_data_uri(png: &[u8]) -> String {
    format!("data:image/png;base64,{}", B64.encode(png))
}

/// One figure of the page.
#[derive(Debug, Clone)]
pub struct FigureHtml {
    /// Panel number (also the PNG's `NN`).
    pub number: usize,
    /// Title.
    pub title: String,
    /// The paper's equation(s).
    pub equation: String,
    /// Plain-language caption.
    pub caption: String,
    /// Where the data came from, value range, PNG name.
    pub source: String,
    /// The PNG.
    pub png: Vec<u8>,
}

/// The point-cloud viewer block.
#[derive(Debug, Clone)]
pub struct CloudHtml {
    /// Panel number.
    pub number: usize,
    /// JSON for `#cloud-meta`.
    pub meta_json: String,
    /// The packed cloud (see [`crate::cloud::Cloud::pack`]).
    pub packed: Vec<u8>,
    /// Static view PNG (fallback and panel PNG).
    pub fallback_png: Option<Vec<u8>>,
    /// Caption.
    pub caption: String,
    /// Legends: `(mode, css gradient, low label, high label)`.
    pub legends: Vec<(String, String, String, String)>,
    /// Source line.
    pub source: String,
}

/// Everything the page shows.
#[derive(Debug, Clone)]
pub struct PageHtml {
    /// Page title.
    pub title: String,
    /// Subtitle (capture path, method).
    pub subtitle: String,
    /// Summary table rows.
    pub summary: Vec<(String, String)>,
    /// Processing steps with equation references: `(text, equation)`.
    pub steps: Vec<(String, String)>,
    /// Warnings of the reconstruction.
    pub warnings: Vec<String>,
    /// Notes of the report itself (what is missing and why).
    pub notes: Vec<String>,
    /// Sections with their intro paragraph and figures.
    pub sections: Vec<(Section, String, Vec<FigureHtml>)>,
    /// The 3-D view, or a note why there is none.
    pub cloud: Result<CloudHtml, String>,
    /// Footer text.
    pub footer: String,
}

impl Default for PageHtml {
    fn default() -> Self {
        Self {
            title: String::new(),
            subtitle: String::new(),
            summary: Vec::new(),
            steps: Vec::new(),
            warnings: Vec::new(),
            notes: Vec::new(),
            sections: Vec::new(),
            cloud: Err(String::new()),
            footer: String::new(),
        }
    }
}

fn figure(out: &mut String, f: &FigureHtml) {
    let alt = escape(&format!("{}. {}", f.number, f.title));
    let _ = write!(
        out,
        "<figure id=\"panel-{n:02}\"><img src=\"{uri}\" alt=\"{alt}\" loading=\"eager\">\
         <figcaption><h3>{n}. {title} <span class=\"eqref\">{eq}</span></h3><div>{cap}</div>\
         <div class=\"src\">{src}</div></figcaption></figure>",
        n = f.number,
        uri = png_data_uri(&f.png),
        title = escape(&f.title),
        eq = escape(&f.equation),
        cap = escape(&f.caption),
        src = escape(&f.source),
    );
}

fn cloud_block(out: &mut String, c: &CloudHtml) {
    let _ = write!(
        out,
        "<div class=\"viewer\" id=\"viewer\"><div class=\"viewer-msg\" id=\"cloud-msg\" hidden></div>\
         <canvas id=\"cloud-canvas\" width=\"960\" height=\"620\" aria-label=\"3-D point cloud; drag to rotate, scroll to zoom\"></canvas>"
    );
    if let Some(png) = &c.fallback_png {
        let _ = write!(
            out,
            "<img id=\"cloud-fallback\" hidden src=\"{}\" alt=\"static view of the point cloud\" style=\"width:100%;max-width:960px\">",
            png_data_uri(png)
        );
    }
    out.push_str(
        "<div class=\"controls\" id=\"cloud-controls\">Colour by \
         <button type=\"button\" data-colour=\"height\" aria-pressed=\"true\">height</button>\
         <button type=\"button\" data-colour=\"quality\" aria-pressed=\"false\">quality (modulation)</button>\
         <label>point size <input type=\"range\" id=\"cloud-size\" min=\"1\" max=\"8\" step=\"1\" value=\"2\"></label>\
         <button type=\"button\" id=\"cloud-reset\">reset view</button>",
    );
    for (mode, gradient, lo, hi) in &c.legends {
        let _ = write!(
            out,
            "<span class=\"legend\" data-legend=\"{}\"{}>{} <span class=\"bar\" style=\"background:{}\"></span> {}</span>",
            escape(mode),
            if mode == "height" { "" } else { " hidden" },
            escape(lo),
            gradient,
            escape(hi)
        );
    }
    out.push_str("</div>");
    let _ = write!(
        out,
        "<figcaption><h3>{n}. 3-D point cloud <span class=\"eqref\">result</span></h3><div>{cap}</div>\
         <div class=\"src\">{src}</div></figcaption></div>",
        n = c.number,
        cap = escape(&c.caption),
        src = escape(&c.source)
    );
    let _ = writeln!(
        out,
        "<script type=\"application/json\" id=\"cloud-meta\">{}</script>",
        c.meta_json.replace("</", "<\\/")
    );
    let _ = writeln!(
        out,
        "<script type=\"application/octet-stream\" id=\"cloud-data\">{}</script>",
        B64.encode(&c.packed)
    );
}

/// Renders the page.
pub fn page(p: &PageHtml) -> String {
    let mut out = String::with_capacity(1 << 20);
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; img-src data:; style-src 'unsafe-inline'; script-src 'unsafe-inline'\">\
         <title>{}</title><style>{}</style><script>{}</script></head><body>\n",
        escape(&p.title),
        CSS,
        ERROR_TRAP_JS
    );
    let _ = write!(
        out,
        "<header><h1>{}</h1><p>{}</p></header>\n<nav><a href=\"#overview\">Overview</a>",
        escape(&p.title),
        escape(&p.subtitle)
    );
    for (s, _, figs) in &p.sections {
        if !figs.is_empty() {
            let _ = write!(out, "<a href=\"#{}\">{}</a>", s.id(), escape(s.title()));
        }
    }
    out.push_str("<a href=\"#cloud\">3-D view</a></nav>\n<main>\n");

    // Overview.
    out.push_str("<section id=\"overview\"><h2>Overview</h2><div class=\"summary\"><table>");
    for (k, v) in &p.summary {
        let _ = write!(out, "<tr><th>{}</th><td>{}</td></tr>", escape(k), escape(v));
    }
    out.push_str("</table><div><ol class=\"steps\">");
    for (text, eq) in &p.steps {
        let _ = write!(out, "<li>{}", escape(text));
        if !eq.is_empty() {
            let _ = write!(out, " <span class=\"eqref\">{}</span>", escape(eq));
        }
        out.push_str("</li>");
    }
    out.push_str("</ol></div></div>");
    for w in &p.warnings {
        let _ = write!(out, "<div class=\"warn\">Reconstruction warning: {}</div>", escape(w));
    }
    for n in &p.notes {
        let _ = write!(out, "<div class=\"note\">{}</div>", escape(n));
    }
    out.push_str("</section>\n");

    for (s, intro, figs) in &p.sections {
        if figs.is_empty() {
            continue;
        }
        let _ = write!(
            out,
            "<section id=\"{}\"><h2>{}</h2><p class=\"intro\">{}</p><div class=\"grid{}\">",
            s.id(),
            escape(s.title()),
            escape(intro),
            if *s == Section::Frames { " small" } else { "" }
        );
        for f in figs {
            figure(&mut out, f);
        }
        out.push_str("</div></section>\n");
    }

    out.push_str(
        "<section id=\"cloud\"><h2>3-D point cloud</h2><p class=\"intro\">Each valid pixel becomes \
         one point in space where the camera ray and the projector plane of its phase meet. Drag \
         to rotate, scroll to zoom, Shift+drag (or right-drag) to pan, double-click to reset.</p>",
    );
    match &p.cloud {
        Ok(c) => cloud_block(&mut out, c),
        Err(why) => {
            let _ = write!(out, "<div class=\"note\">{}</div>", escape(why));
        }
    }
    out.push_str("</section>\n</main>\n");
    let _ = write!(
        out,
        "<footer>{}</footer><pre id=\"report-status\" hidden></pre>",
        escape(&p.footer)
    );
    if p.cloud.is_ok() {
        let _ = writeln!(out, "<script>{VIEWER_JS}</script>");
    }
    out.push_str("</body></html>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_markup() {
        assert_eq!(escape("<a href=\"x\">&'"), "&lt;a href=&quot;x&quot;&gt;&amp;&#39;");
    }

    #[test]
    fn page_is_self_contained() {
        let fig = FigureHtml {
            number: 1,
            title: "Wrapped <phase>".into(),
            equation: "eq. 10".into(),
            caption: "c".into(),
            source: "s".into(),
            png: vec![1, 2, 3],
        };
        let page = page(&PageHtml {
            title: "T".into(),
            sections: vec![(Section::Wrapped, "intro".into(), vec![fig])],
            cloud: Err("no points.ply".into()),
            ..Default::default()
        });
        assert!(page.contains("data:image/png;base64,AQID"));
        assert!(page.contains("Wrapped &lt;phase&gt;"));
        assert!(page.contains("no points.ply"));
        assert!(!page.contains("http://") && !page.contains("https://"));
        assert!(!page.contains("cloud-canvas"));
    }
}

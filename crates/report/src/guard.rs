//! What a report may read: a bounded number of panels, each a regular file inside the OUT
//! folder of no more bytes than one map of the manifest's size can take. A manifest is input
//! like any other: it must not make the report read any file on the disk (and embed it in the
//! HTML), nor spend unbounded time, memory or disk.

use std::path::{Path, PathBuf};

use fringe_recon::io::safe_read::confined;

use crate::ReportError;
use crate::manifest::Manifest;
use crate::maps::{self, GreyImage, Map, MapError};

/// Most panels a manifest may list; a reconstruction writes about a dozen.
pub const MAX_PANELS: usize = 64;

/// Largest panel file: one `width × height` map of 8-byte samples plus 64 KiB of header (or
/// 512 MiB when the manifest states no size).
pub fn max_panel_bytes(m: &Manifest) -> u64 {
    match (m.width, m.height) {
        (Some(w), Some(h)) => (w as u64).saturating_mul(h as u64).saturating_mul(8) + (64 << 10),
        _ => 512 << 20,
    }
}

/// Refuses a report file `html` that would replace an input: the manifest, a file or panel it
/// lists, or anything inside the capture folder it names.
pub fn check_html_out(html: &Path, out_dir: &Path, m: &Manifest) -> Result<(), ReportError> {
    use fringe_recon::io::out_dir::{resolve_lenient, same_file};
    let listed = m.files.iter().chain(m.panels.iter().map(|p| &p.file));
    let inputs = std::iter::once(out_dir.join(crate::manifest::MANIFEST_FILE))
        .chain(listed.map(|f| out_dir.join(f)));
    let refuse = |input: PathBuf| ReportError::OutputIsInput { path: html.to_owned(), input };
    for input in inputs {
        if same_file(html, &input) {
            return Err(refuse(input));
        }
    }
    if let Some(capture) = m.capture.as_deref().map(Path::new)
        && resolve_lenient(html).starts_with(resolve_lenient(capture))
    {
        return Err(refuse(capture.to_owned()));
    }
    Ok(())
}

/// Refuses a manifest listing more than [`MAX_PANELS`] panels.
pub fn check_panel_count(m: &Manifest, manifest_path: &Path) -> Result<(), ReportError> {
    if m.panels.len() > MAX_PANELS {
        return Err(ReportError::TooManyPanels {
            path: manifest_path.to_owned(),
            count: m.panels.len(),
            max: MAX_PANELS,
        });
    }
    Ok(())
}

/// Reads map `file` of folder `root` (a panel, an output, the spectrum, the truth) when it
/// may be read: inside `root`, a regular file within [`max_panel_bytes`], decoded within that
/// budget; else why not (for the report's notes).
pub fn read_inside(root: &Path, file: &str, m: &Manifest) -> Result<Map, MapError> {
    let path = confined(root, Path::new(file), false)?;
    maps::read_map(&path, max_panel_bytes(m))
}

/// Reads image `file` of folder `root` (a captured frame) as [`read_inside`] does.
pub fn read_image_inside(root: &Path, file: &str, m: &Manifest) -> Result<GreyImage, MapError> {
    let path = confined(root, Path::new(file), false)?;
    let limit = max_panel_bytes(m);
    maps::decode_image(&fringe_recon::io::safe_read::read_bytes(&path, limit)?, limit)
}

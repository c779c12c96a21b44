//! File formats people can open: NumPy `.npy`, binary PLY, and atomic writes.

pub mod image_header;
pub mod npy;
pub mod out_dir;
pub mod ply;
pub mod safe_read;

use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` atomically: to a temporary name in the same folder, then rename.
///
/// A reader never sees a half-written file, and a crash leaves at most a `.tmp` file behind.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = temp_name(path);
    let result = (|| {
        let mut f = std::fs::File::create_new(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// A fresh temporary sibling name, as used by [`atomic_write`]: `.NAME.tmp-PID-N`, unique within
/// the process (and created with `create_new`, so an existing file of that name is never reused).
pub fn temp_name(path: &Path) -> PathBuf {
    out_dir::unique_sibling(path, "tmp")
}

//! The folders the studio may touch, and safe resolution of names the page sends.
//!
//! The page names folders and files by path *relative* to one of the roots. A name is
//! accepted only when it is relative, has no `..`, root or prefix component, and — after
//! following symbolic links — still lies inside its root.

use std::path::{Component, Path, PathBuf};

use crate::error::StudioError;

/// The studio's folders.
#[derive(Debug, Clone)]
pub struct Roots {
    /// Where scans are written (one sub-folder per scan); read and write.
    pub scans: PathBuf,
    /// A capture folder opened with `--open`; read only.
    pub open: Option<PathBuf>,
}

impl Roots {
    /// Creates the scans folder when missing and resolves both roots to absolute paths.
    pub fn new(scans: &Path, open: Option<&Path>) -> Result<Self, StudioError> {
        std::fs::create_dir_all(scans).map_err(|e| StudioError::io(scans, e))?;
        let scans = scans.canonicalize().map_err(|e| StudioError::io(scans, e))?;
        let open = match open {
            Some(p) => Some(p.canonicalize().map_err(|_| StudioError::NotFound(p.to_owned()))?),
            None => None,
        };
        Ok(Self { scans, open })
    }

    /// `rel` inside the scans folder, which must exist.
    pub fn scan_path(&self, rel: &str) -> Result<PathBuf, StudioError> {
        resolve(&self.scans, rel)
    }
}

/// `rel` inside `root`; the target must exist (it is canonicalised to check symbolic links).
pub fn resolve(root: &Path, rel: &str) -> Result<PathBuf, StudioError> {
    let outside = || StudioError::OutsideRoots(rel.to_owned());
    if rel.is_empty() || rel.len() > 1024 || rel.contains('\0') || rel.contains('\\') {
        return Err(outside());
    }
    let p = Path::new(rel);
    if !p.components().all(|c| matches!(c, Component::Normal(_) | Component::CurDir)) {
        return Err(outside());
    }
    let joined = root.join(p);
    let real = joined.canonicalize().map_err(|_| StudioError::NotFound(PathBuf::from(rel)))?;
    if real.starts_with(root) { Ok(real) } else { Err(outside()) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn traversal_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("scans");
        std::fs::create_dir_all(root.join("a")).unwrap();
        std::fs::write(root.join("a/x.ply"), b"ply").unwrap();
        std::fs::write(dir.path().join("secret"), b"s").unwrap();
        let roots = Roots::new(&root, None).unwrap();
        assert!(roots.scan_path("a/x.ply").is_ok());
        for bad in ["../secret", "a/../../secret", "/etc/passwd", "", "a\\..\\..\\secret"] {
            assert!(
                matches!(roots.scan_path(bad), Err(StudioError::OutsideRoots(_))),
                "{bad} accepted"
            );
        }
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(dir.path().join("secret"), root.join("a/link")).unwrap();
            assert!(matches!(roots.scan_path("a/link"), Err(StudioError::OutsideRoots(_))));
        }
        assert!(matches!(roots.scan_path("a/missing"), Err(StudioError::NotFound(_))));
    }
}

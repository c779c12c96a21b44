//! Writing an output folder safely: never over an input, never mixing two runs.
//!
//! Rules, checked before any work is done ([`check_output_dir`]):
//! - the output folder must not be, contain or lie inside an input folder (so no input frame
//!   can be replaced by an output of the same name);
//! - an existing output folder must be empty or a previous output (it holds the `marker` file,
//!   e.g. `reconstruction.json`); any other folder is refused, so a mistyped `--out` never
//!   deletes someone's files;
//! - its parent must be writable (checked by creating the staging folder).
//!
//! The folder is then written as one unit ([`StagedDir`]): every file goes into a temporary
//! sibling `.NAME.tmp-PID-N`, and [`StagedDir::commit`] moves the previous folder aside, renames
//! the new one into place and only then deletes the previous one. A failed run leaves the
//! previous output untouched and removes its staging folder; a reader never sees a mix of old and
//! new files.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::safe_read::io_message;

/// Why an output folder was refused or could not be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputError {
    /// The output folder overlaps an input folder.
    #[error("output folder {} {relation} the input folder {}; choose a folder outside the input", out.display(), input.display())]
    OverlapsInput {
        /// The output folder.
        out: PathBuf,
        /// The input folder.
        input: PathBuf,
        /// "is", "lies inside" or "contains".
        relation: &'static str,
    },
    /// The output folder exists and holds files that are not a previous output.
    #[error("output folder {} is not empty and holds no {marker} of a previous run; refusing to replace it (choose an empty or new folder)", path.display())]
    NotAnOutput {
        /// The folder.
        path: PathBuf,
        /// The marker file a previous output has.
        marker: String,
    },
    /// The output path exists and is not a folder.
    #[error("output {} exists and is not a folder", path.display())]
    NotAFolder {
        /// The path.
        path: PathBuf,
    },
    /// A file write (or the final rename) failed.
    #[error("{}: cannot write: {}", path.display(), io_message(source))]
    Write {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}

/// `path` made absolute with symbolic links resolved as far as it exists (the rest appended).
pub fn resolve_lenient(path: &Path) -> PathBuf {
    let abs = std::path::absolute(path).unwrap_or_else(|_| path.to_owned());
    let mut existing = abs.as_path();
    let mut rest = Vec::new();
    loop {
        if let Ok(real) = std::fs::canonicalize(existing) {
            return rest.iter().rev().fold(real, |p: PathBuf, c| p.join(c));
        }
        match (existing.parent(), existing.file_name()) {
            (Some(parent), Some(name)) => {
                rest.push(name.to_owned());
                existing = parent;
            }
            _ => return abs,
        }
    }
}

/// True when `a` and `b` name one file: the same path once resolved, or (both existing) the
/// same file under two names (a hard link).
pub fn same_file(a: &Path, b: &Path) -> bool {
    if resolve_lenient(a) == resolve_lenient(b) {
        return true;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return (x.dev(), x.ino()) == (y.dev(), y.ino());
        }
    }
    false
}

/// Refuses an output folder that is, contains or lies inside `input`.
pub fn check_not_overlapping(out: &Path, input: &Path) -> Result<(), OutputError> {
    let (o, i) = (resolve_lenient(out), resolve_lenient(input));
    let relation = if o == i {
        "is"
    } else if o.starts_with(&i) {
        "lies inside"
    } else if i.starts_with(&o) {
        "contains"
    } else {
        return Ok(());
    };
    Err(OutputError::OverlapsInput { out: out.to_owned(), input: input.to_owned(), relation })
}

/// All checks of an output folder before work starts (see the module docs): not overlapping any
/// of `inputs`, empty or holding `marker`, parent writable.
pub fn check_output_dir(out: &Path, inputs: &[&Path], marker: &str) -> Result<(), OutputError> {
    for input in inputs {
        check_not_overlapping(out, input)?;
    }
    match std::fs::symlink_metadata(out) {
        Ok(m) if m.is_dir() => {
            let mut entries = std::fs::read_dir(out)
                .map_err(|source| OutputError::Write { path: out.to_owned(), source })?;
            if entries.next().is_some() && !out.join(marker).is_file() {
                return Err(OutputError::NotAnOutput {
                    path: out.to_owned(),
                    marker: marker.into(),
                });
            }
        }
        Ok(_) => return Err(OutputError::NotAFolder { path: out.to_owned() }),
        Err(_) => {}
    }
    // Writable: create (and drop) a staging folder next to it.
    StagedDir::new(out).map(drop)
}

/// A unique name of a temporary sibling of `path`: `.NAME.KIND-PID-N`.
pub fn unique_sibling(path: &Path, kind: &str) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.{kind}-{}-{n}", std::process::id()))
}

/// Buffer of [`StagedDir::write_with`]'s writer: large enough that a file goes to the kernel in
/// few system calls, small beside the data.
const WRITE_BUFFER: usize = 1 << 20;

/// An output folder being written: files go to a staging sibling until [`StagedDir::commit`].
///
/// Dropping it without committing removes the staging folder.
#[derive(Debug)]
pub struct StagedDir {
    target: PathBuf,
    staging: PathBuf,
    committed: bool,
}

impl StagedDir {
    /// Creates the staging folder next to `target` (creating `target`'s parents).
    pub fn new(target: &Path) -> Result<StagedDir, OutputError> {
        let target =
            if target.file_name().is_none() { resolve_lenient(target) } else { target.to_owned() };
        if let Some(parent) = target.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent)
                .map_err(|source| OutputError::Write { path: parent.to_owned(), source })?;
        }
        let staging = unique_sibling(&target, "tmp");
        std::fs::create_dir(&staging)
            .map_err(|source| OutputError::Write { path: target.clone(), source })?;
        Ok(StagedDir { target, staging, committed: false })
    }

    /// The folder files are written into now.
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// Where the folder goes on commit.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Writes `name` (relative, may contain sub-folders) with `bytes`; every error is returned.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<(), OutputError> {
        let path = self.staging.join(name);
        let err = |source| OutputError::Write { path: self.target.join(name), source };
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(err)?;
        }
        let mut f = std::fs::File::create(&path).map_err(err)?;
        std::io::Write::write_all(&mut f, bytes).map_err(err)?;
        f.sync_all().map_err(err)
    }

    /// Writes `name` (relative, may contain sub-folders) through a buffered writer that `fill`
    /// streams the contents into, then flushes and syncs it; every error is returned.
    ///
    /// Files of one folder may be written from several threads at once.
    pub fn write_with(
        &self,
        name: &str,
        fill: impl FnOnce(&mut dyn std::io::Write) -> std::io::Result<()>,
    ) -> Result<(), OutputError> {
        let path = self.staging.join(name);
        let err = |source| OutputError::Write { path: self.target.join(name), source };
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(err)?;
        }
        let f = std::fs::File::create(&path).map_err(err)?;
        let mut w = std::io::BufWriter::with_capacity(WRITE_BUFFER, f);
        fill(&mut w).map_err(err)?;
        let f = w.into_inner().map_err(|e| err(e.into_error()))?;
        f.sync_all().map_err(err)
    }

    /// Puts the folder in place: the previous folder (if any) is moved aside, the new one renamed
    /// to the target, then the previous one deleted.
    pub fn commit(mut self) -> Result<(), OutputError> {
        let err = |source| OutputError::Write { path: self.target.clone(), source };
        let old = unique_sibling(&self.target, "old");
        let had_old = match std::fs::rename(&self.target, &old) {
            Ok(()) => true,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => false,
            Err(e) => return Err(err(e)),
        };
        if let Err(e) = std::fs::rename(&self.staging, &self.target) {
            if had_old {
                let _ = std::fs::rename(&old, &self.target);
            }
            return Err(err(e));
        }
        self.committed = true;
        if had_old {
            std::fs::remove_dir_all(&old)
                .map_err(|source| OutputError::Write { path: old, source })?;
        }
        Ok(())
    }
}

impl Drop for StagedDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.staging);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overlap_in_all_three_relations() {
        let tmp = tempfile::tempdir().unwrap();
        let cap = tmp.path().join("cap");
        std::fs::create_dir(&cap).unwrap();
        for (out, rel) in [
            (cap.clone(), "is"),
            (cap.join("o"), "lies inside"),
            (tmp.path().to_owned(), "contains"),
        ] {
            let e = check_not_overlapping(&out, &cap).unwrap_err().to_string();
            assert!(e.contains(rel), "{e}");
        }
        assert!(check_not_overlapping(&tmp.path().join("other"), &cap).is_ok());
    }

    #[test]
    fn a_foreign_folder_is_refused_and_a_previous_output_replaced_whole() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        std::fs::create_dir(&out).unwrap();
        std::fs::write(out.join("notes.txt"), "mine").unwrap();
        let e = check_output_dir(&out, &[], "m.json").unwrap_err().to_string();
        assert!(e.contains("not empty") && e.contains("m.json"), "{e}");
        std::fs::write(out.join("m.json"), "{}").unwrap();
        check_output_dir(&out, &[], "m.json").unwrap();
        let s = StagedDir::new(&out).unwrap();
        s.write("sub/a.npy", b"a").unwrap();
        s.write("m.json", b"new").unwrap();
        s.commit().unwrap();
        assert!(!out.join("notes.txt").exists(), "stale file of the previous run kept");
        assert_eq!(std::fs::read(out.join("m.json")).unwrap(), b"new");
        let left: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().collect();
        assert_eq!(left.len(), 1, "staging or old folder left behind");
    }

    #[test]
    fn an_uncommitted_folder_leaves_the_previous_one() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        std::fs::create_dir(&out).unwrap();
        std::fs::write(out.join("m.json"), "old").unwrap();
        {
            let s = StagedDir::new(&out).unwrap();
            s.write("m.json", b"new").unwrap();
        }
        assert_eq!(std::fs::read(out.join("m.json")).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 1);
    }
}

//! Reading inputs safely: regular files only, bounded sizes, paths confined to their folder.
//!
//! Every input a command reads goes through these functions, so no input can make a command
//! hang or spend unbounded memory:
//! - only regular files are read (a FIFO, a socket or a device such as `/dev/zero` is refused
//!   before it is opened); a symbolic link is followed to its target, which must be a regular file
//!   and, for files named by a folder's description, must lie inside that folder;
//! - text files (TOML, JSON) are limited to [`TEXT_LIMIT`] bytes and must be UTF-8; a leading
//!   UTF-8 byte-order mark is accepted and dropped;
//! - a file named relative to a folder (an image listed in `capture.toml`, a panel listed in a
//!   manifest) must resolve inside that folder unless the caller explicitly allows otherwise.

use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

/// Largest text file (TOML, JSON, transcripts) read: 16 MiB.
pub const TEXT_LIMIT: u64 = 16 << 20;

/// Why an input file was refused.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum InputError {
    /// The file could not be opened or read.
    #[error("{}: cannot read: {}", path.display(), io_message(source))]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The path names something other than a regular file.
    #[error("{}: not a regular file ({kind}); only regular files are read", path.display())]
    NotRegular {
        /// The file.
        path: PathBuf,
        /// What it is instead (FIFO, device, directory, ...).
        kind: &'static str,
    },
    /// The file is larger than the limit for its kind.
    #[error("{}: {size} bytes is larger than the limit of {limit} bytes for this file", path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its size.
        size: u64,
        /// The limit.
        limit: u64,
    },
    /// A text file is not UTF-8.
    #[error("{}: not UTF-8 text (invalid byte at offset {offset})", path.display())]
    NotUtf8 {
        /// The file.
        path: PathBuf,
        /// Offset of the first invalid byte.
        offset: usize,
    },
    /// A file named inside a folder resolves outside it.
    #[error(
        "{}: lies outside {} (resolves to {}); files must stay inside their folder",
        path.display(), root.display(), resolved.display()
    )]
    Outside {
        /// The path as given.
        path: PathBuf,
        /// The folder it must stay in.
        root: PathBuf,
        /// Where it resolves to.
        resolved: PathBuf,
    },
}

/// The OS error text without Rust's `(os error N)` suffix, so a message never says the same
/// thing twice.
pub fn io_message(e: &std::io::Error) -> String {
    let s = e.to_string();
    match s.find(" (os error ") {
        Some(i) => s[..i].to_owned(),
        None => s,
    }
}

/// What a file type is, for messages.
fn kind_name(ft: std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if ft.is_dir() {
        "a directory"
    } else if ft.is_fifo() {
        "a FIFO"
    } else if ft.is_socket() {
        "a socket"
    } else if ft.is_char_device() {
        "a character device"
    } else if ft.is_block_device() {
        "a block device"
    } else {
        "not a file"
    }
}

/// Opens `path` for reading when it is (or links to) a regular file; returns it with its size.
pub fn open_regular(path: &Path) -> Result<(File, u64), InputError> {
    let io = |source| InputError::Io { path: path.to_owned(), source };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(InputError::NotRegular {
            path: path.to_owned(),
            kind: kind_name(meta.file_type()),
        });
    }
    let file = File::open(path).map_err(io)?;
    // The file may have been swapped between the two calls: check what was opened.
    let meta = file.metadata().map_err(io)?;
    if !meta.is_file() {
        return Err(InputError::NotRegular {
            path: path.to_owned(),
            kind: kind_name(meta.file_type()),
        });
    }
    Ok((file, meta.len()))
}

/// Reads a whole regular file of at most `limit` bytes.
pub fn read_bytes(path: &Path, limit: u64) -> Result<Vec<u8>, InputError> {
    let (file, size) = open_regular(path)?;
    if size > limit {
        return Err(InputError::TooLarge { path: path.to_owned(), size, limit });
    }
    let mut bytes = Vec::with_capacity(size as usize);
    // `take`: a file that grows while it is read still stops at the limit.
    file.take(limit + 1)
        .read_to_end(&mut bytes)
        .map_err(|source| InputError::Io { path: path.to_owned(), source })?;
    if bytes.len() as u64 > limit {
        return Err(InputError::TooLarge {
            path: path.to_owned(),
            size: bytes.len() as u64,
            limit,
        });
    }
    Ok(bytes)
}

/// Reads a UTF-8 text file of at most [`TEXT_LIMIT`] bytes; a leading byte-order mark is dropped.
pub fn read_text(path: &Path) -> Result<String, InputError> {
    let bytes = read_bytes(path, TEXT_LIMIT)?;
    let mut text = String::from_utf8(bytes).map_err(|e| InputError::NotUtf8 {
        path: path.to_owned(),
        offset: e.utf8_error().valid_up_to(),
    })?;
    if text.starts_with('\u{feff}') {
        text.drain(..'\u{feff}'.len_utf8());
    }
    Ok(text)
}

/// Resolves `name` (relative to folder `root`, or absolute) and checks that it stays inside
/// `root` after following `..` and symbolic links. Returns the path to open (`root/name`).
///
/// With `allow_outside` the confinement is skipped and only the joined path is returned.
pub fn confined(root: &Path, name: &Path, allow_outside: bool) -> Result<PathBuf, InputError> {
    let joined = root.join(name);
    if allow_outside {
        return Ok(joined);
    }
    let io = |source| InputError::Io { path: joined.clone(), source };
    let root_real = std::fs::canonicalize(root)
        .map_err(|source| InputError::Io { path: root.to_owned(), source })?;
    let resolved = std::fs::canonicalize(&joined).map_err(io)?;
    if !resolved.starts_with(&root_real) {
        return Err(InputError::Outside { path: name.to_owned(), root: root.to_owned(), resolved });
    }
    Ok(joined)
}

/// A TOML parse error as one line naming the line, the text there (so the field) and what the
/// parser said: `line 5 (steps = "four"): invalid type: string "four", expected u32`.
pub fn toml_message(e: &toml::de::Error, text: &str) -> String {
    let Some(span) = e.span() else { return e.message().to_owned() };
    let start = span.start.min(text.len());
    let line_no = text[..start].matches('\n').count() + 1;
    let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[line_start..].find('\n').map_or(text.len(), |i| line_start + i);
    let line: String = text[line_start..line_end].trim().chars().take(80).collect();
    format!("line {line_no} ({line}): {}", e.message().trim_end())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fifo_and_a_device_are_refused_without_blocking() {
        let err = read_text(Path::new("/dev/zero")).unwrap_err();
        assert!(matches!(err, InputError::NotRegular { kind: "a character device", .. }), "{err}");
        let tmp = tempfile::tempdir().unwrap();
        let fifo = tmp.path().join("f");
        let status = std::process::Command::new("mkfifo").arg(&fifo).status().unwrap();
        assert!(status.success());
        let err = read_text(&fifo).unwrap_err().to_string();
        assert!(err.contains("a FIFO"), "{err}");
    }

    #[test]
    fn size_limit_bom_and_utf8() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("a.toml");
        std::fs::write(&p, b"\xef\xbb\xbfx = 1").unwrap();
        assert_eq!(read_text(&p).unwrap(), "x = 1");
        std::fs::write(&p, b"x = \xff").unwrap();
        assert!(read_text(&p).unwrap_err().to_string().contains("offset 4"));
        let err = read_bytes(&p, 3).unwrap_err().to_string();
        assert!(err.contains("5 bytes") && err.contains("limit of 3"), "{err}");
    }

    #[test]
    fn paths_stay_inside_their_folder() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("cap");
        std::fs::create_dir(&dir).unwrap();
        std::fs::write(dir.join("a.png"), b"x").unwrap();
        std::fs::write(tmp.path().join("b.png"), b"x").unwrap();
        std::os::unix::fs::symlink(tmp.path().join("b.png"), dir.join("l.png")).unwrap();
        assert!(confined(&dir, Path::new("a.png"), false).is_ok());
        for bad in ["../b.png", "l.png", "/etc/passwd"] {
            let e = confined(&dir, Path::new(bad), false).unwrap_err().to_string();
            assert!(e.contains("outside"), "{bad}: {e}");
        }
        assert!(confined(&dir, Path::new("../b.png"), true).is_ok());
    }

    #[test]
    fn os_errors_are_not_doubled() {
        let e = read_text(Path::new("/nonexistent/x")).unwrap_err().to_string();
        assert_eq!(e, "/nonexistent/x: cannot read: No such file or directory");
    }
}

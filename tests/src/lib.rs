//! Shared helpers for the workspace-level integration tests in `tests/tests/`.

#![forbid(unsafe_code)]

use std::path::PathBuf;

/// The project's `shared/` folder (sibling of the checkout), if present.
///
/// Tests that need shared data (transcripts, real captures) call this and skip cleanly when
/// it returns `None`.
pub fn shared_dir() -> Option<PathBuf> {
    let here = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let candidate = here.parent()?.parent()?.join("shared");
    candidate.is_dir().then_some(candidate)
}

/// The folder of real captures `shared/data/real`, if present.
pub fn real_data_dir() -> Option<PathBuf> {
    let dir = shared_dir()?.join("data").join("real");
    dir.is_dir().then_some(dir)
}

/// The fixture folder `tests/` of this package.
pub fn fixtures_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

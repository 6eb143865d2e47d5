//! What the host's integration tests share: the checkout's root, a fresh
//! scratch folder per test.

use std::path::{Path, PathBuf};

/// The repository's root (tests run commands from there).
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// An empty folder for one test's files, named by the test binary, the
/// process and `name`.
pub fn scratch(suite: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("procgen3d-{suite}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

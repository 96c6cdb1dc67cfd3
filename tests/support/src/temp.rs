//! Scratch folders that a test removes when it ends, also when it fails.

use std::path::{Path, PathBuf};

/// A fresh scratch folder `<tmp>/<prefix>-<pid>`, removed with its content when dropped.
pub struct TempDir(PathBuf);

impl TempDir {
    /// Creates the folder, first removing what an earlier run of the same process id left.
    pub fn new(prefix: &str) -> TempDir {
        let dir = std::env::temp_dir().join(format!("{prefix}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("a scratch folder in the temporary folder");
        TempDir(dir)
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.0
    }

    /// A path inside the folder.
    pub fn join(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

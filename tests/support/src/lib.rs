//! Helpers for exoteach's tests only (a dev-dependency of every crate): the counting allocator of
//! the allocation-free tests, temporary folders, the Python rule, and the learner's generators
//! and measures of demonstrations.

#[allow(unsafe_code)]
pub mod alloc;
pub mod learn;
pub mod python;
pub mod temp;

use std::path::{Path, PathBuf};

pub use temp::TempDir;

/// The workspace's top folder (this crate sits at `tests/support`).
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .nth(2)
        .map_or_else(|| PathBuf::from("../.."), Path::to_path_buf)
}

//! What the Python tests of this crate share: where the Python packages are, and the rule for a
//! missing interpreter (skip with the reason, except under CI, where it fails).

use std::path::PathBuf;

/// Whether this runs under CI (`CI` set, and not "false" or "0").
pub fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| !v.is_empty() && v != "false" && v != "0")
}

/// `PYTHONPATH` for the ctypes mirror (`shared-types/python`) and the client (`python`).
pub fn python_path() -> String {
    let here = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    format!(
        "{}:{}",
        here.join("python").display(),
        here.join("../python").display()
    )
}

/// Says why the test does not run and returns; under CI, fails with the reason instead.
pub fn skip(why: &str) {
    assert!(
        !in_ci(),
        "{why}: CI must run this test (it installs tests/python/requirements.txt)"
    );
    eprintln!("SKIPPED: {why}");
}

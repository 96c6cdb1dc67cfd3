//! What the workspace's Python tests share: where the Python packages are, whether python3 can
//! import what a test needs, and the rule for a missing interpreter (skip with the reason, except
//! under CI, where it fails).

use std::process::Command;

/// Whether this runs under CI (`CI` set, and not "false" or "0").
pub fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| !v.is_empty() && v != "false" && v != "0")
}

/// `PYTHONPATH` for the ctypes mirror (`shared-types/python`) and the client (`python`).
pub fn python_path() -> String {
    let root = crate::workspace();
    format!(
        "{}:{}",
        root.join("shared-types/python").display(),
        root.join("python").display()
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

/// Whether python3 can import `modules` (on [`python_path`]); if not, [`skip`]s with the reason.
pub fn python_ready(modules: &[&str]) -> bool {
    let probe = Command::new("python3")
        .args(["-c", &format!("import {}", modules.join(", "))])
        .env("PYTHONPATH", python_path())
        .output();
    let why = match probe {
        Ok(out) if out.status.success() => return true,
        Ok(out) => format!(
            "python3 cannot import {}: {}",
            modules.join(", "),
            String::from_utf8_lossy(&out.stderr).trim()
        ),
        Err(e) => format!("python3 cannot run: {e}"),
    };
    skip(&why);
    false
}

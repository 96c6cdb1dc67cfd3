//! The Python client (`python/exoteach_client` on PyPI's iceoryx2 bindings) against the real
//! daemon and plant in lockstep: its example script uploads the demonstrations, trains, plays and
//! watches the tracking; what it stored is byte for byte what `exoteach upload` stored from the
//! same files, and the skill it trained is the one `exoteach train-skill` trained, except for the
//! provenance lines naming the (random) upload ids.
//!
//! Without `python3` or its `iceoryx2` package the test says why and skips, except under CI
//! (`CI` set), where it fails: CI installs them from tests/python/requirements.txt.

use std::path::{Path, PathBuf};
use std::process::Command;

use exoteach_system_tests::{System, workspace};

use exoteach_test_support::python::{python_path, python_ready};

fn python(system: &System, args: &[&std::ffi::OsStr]) -> String {
    let out = Command::new("python3")
        .args(args)
        .env("PYTHONPATH", python_path())
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .output()
        .expect("run python3");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "python3 {args:?}: {}\n{stdout}\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr),
        system.logs()
    );
    stdout
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A skill file without its provenance lines (`source = "upload <id> of skill <name>"`).
/// What was learned: the skill file without the demonstrations' sources and the training's
/// wall-clock record (when and how long), which differ between two trainings of the same demos.
fn learned(text: &str, file: &str) -> exoteach_learn::skill::Skill {
    let mut skill = exoteach_learn::skill::Skill::from_toml_str(text, file).unwrap();
    assert!(
        skill.training.is_some(),
        "the daemon records the training in {file}"
    );
    skill.training = None;
    for demo in &mut skill.demos {
        demo.source.clear();
    }
    skill
}

#[test]
fn the_python_client_stores_what_the_rust_cli_stores_and_trains_and_plays() {
    if !python_ready(&["iceoryx2", "numpy", "exoteach_client"]) {
        return;
    }
    let mut system = System::new("python-client");
    system.start_daemon();
    let demos: Vec<PathBuf> = system.write_demos();
    let paths: Vec<String> = demos.iter().map(|p| p.display().to_string()).collect();
    let mut args = vec!["upload", "rs"];
    args.extend(paths.iter().map(String::as_str));
    system.cli_ok(&args);
    system.cli_ok(&["train-skill", "rs"]);
    system.start_plant();

    let root = system.settings.root_path().as_os_str().to_owned();
    let script = workspace().join("python/examples/upload_train_play.py");
    let mut args: Vec<&std::ffi::OsStr> = vec![
        script.as_os_str(),
        "--instance".as_ref(),
        system.instance.as_ref(),
        "--root".as_ref(),
        &root,
        "--skill".as_ref(),
        "py".as_ref(),
    ];
    args.extend(demos.iter().map(|p| p.as_os_str()));
    let out = python(&system, &args);
    let lines: Vec<&str> = out.lines().collect();
    assert!(
        lines[0].starts_with("daemon: mode idle, ready True, clock lockstep, 4 joints"),
        "{out}"
    );
    for (i, line) in lines[1..4].iter().enumerate() {
        assert!(
            line.ends_with(&format!("stored as demonstration {} of \"py\"", i + 1)),
            "{out}"
        );
    }
    assert!(
        lines[4].starts_with("trained py: 3 demonstrations"),
        "{out}"
    );
    assert_eq!(lines[5], "play: mode play", "{out}");
    let rms: Vec<f64> = lines[6]
        .strip_prefix("RMS tracking error (rad): ")
        .unwrap_or_else(|| panic!("{out}"))
        .split(' ')
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(rms.len(), 4);
    // The approach and the skill, tracked within about half a degree (0.0087 rad).
    assert!(rms.iter().all(|&e| e < 0.0087), "{out}");
    assert!(lines[7].contains(" samples received, "), "{out}");
    assert_eq!(lines[8], "hold: mode hold", "{out}");

    // What Python stored is what the Rust CLI stored.
    let data = system.dir.join("data");
    for n in 1..=3 {
        let rust = data.join(format!("demos/rs/{n}.csv"));
        let py = data.join(format!("demos/py/{n}.csv"));
        assert_eq!(
            std::fs::read(&py).unwrap(),
            std::fs::read(&rust).unwrap(),
            "{} differs from {}",
            py.display(),
            rust.display()
        );
    }
    let rust_skill = read(&data.join("skills/rs.toml"));
    let py_skill = read(&data.join("skills/py.toml"));
    assert_eq!(
        py_skill
            .lines()
            .filter(|l| l.starts_with("source = "))
            .count(),
        3
    );
    assert_eq!(
        learned(&py_skill, "py.toml"),
        learned(&rust_skill, "rs.toml"),
        "the skills trained from the Python and the Rust uploads differ"
    );

    // The package's own command line reads the status.
    let status = python(
        &system,
        &[
            "-m".as_ref(),
            "exoteach_client".as_ref(),
            "--instance".as_ref(),
            system.instance.as_ref(),
            "--root".as_ref(),
            &root,
            "status".as_ref(),
        ],
    );
    assert!(
        status.starts_with("mode hold ready 1 clock lockstep"),
        "{status}"
    );
    assert_eq!(
        system.signal_daemon(libc::SIGTERM),
        Some(0),
        "{}",
        system.logs()
    );
}

//! What the daemon stores, with real processes: one daemon per data folder, the configured
//! limits, a huge file in the data folder, and the one skill-name rule of the wire and storage.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use exoteach_system_tests::{System, binary, reach_csv};

/// Runs `exoteachd` with `args` until it exits (at most 30 s); its exit code and output.
fn run_daemon_to_exit(args: &[&std::ffi::OsStr]) -> (Option<i32>, String) {
    let mut child = Command::new(binary("exoteachd"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn exoteachd");
    let deadline = Instant::now() + Duration::from_secs(30);
    while child.try_wait().expect("wait").is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            let output = child.wait_with_output().expect("output");
            panic!(
                "the second exoteachd did not refuse to start:\n{}",
                String::from_utf8_lossy(&output.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let output = child.wait_with_output().expect("output");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    (output.status.code(), text)
}

/// Counts the demonstration files of `skill` in `data`.
fn demo_files(data: &Path, skill: &str) -> usize {
    std::fs::read_dir(data.join("demos").join(skill)).map_or(0, |d| {
        d.flatten()
            .filter(|e| e.file_name().to_string_lossy().ends_with(".csv"))
            .count()
    })
}

#[test]
fn a_second_daemon_on_the_same_data_folder_refuses_to_start_and_names_the_first() {
    let mut first = System::new("datalock-first");
    first.start_daemon();
    let pid = first.daemon_pid().expect("running");
    // Another instance (its own services and root path), the same data folder.
    let second = System::new("datalock-second");
    let data = first.data_dir();
    let (code, log) = run_daemon_to_exit(&[
        "--config".as_ref(),
        second.config.as_os_str(),
        "--data".as_ref(),
        data.as_os_str(),
    ]);
    assert_eq!(code, Some(1), "{log}");
    assert!(
        log.contains(&format!("pid {pid}")) && log.contains("in use by another exoteachd"),
        "{log}"
    );
    // The first daemon goes on alone: every upload is a demonstration of its own.
    let demos = first.write_demos();
    for (k, path) in demos.iter().enumerate() {
        let out = first.cli_ok(&["upload", "reach", &path.display().to_string()]);
        assert!(
            out.contains(&format!("stored as demonstration {} ", k + 1)),
            "{out}"
        );
    }
    assert_eq!(demo_files(&data, "reach"), demos.len());
    assert!(first.daemon_alive());
}

#[test]
fn uploads_beyond_the_configured_limit_are_refused_with_limit_reached_and_store_nothing() {
    let mut system = System::new("storage-limits");
    system.configure_daemon(&["storage", "max_demos_per_skill"], toml::Value::Integer(2));
    system.start_daemon();
    let demos = system.write_demos();
    for path in &demos[..2] {
        system.cli_ok(&["upload", "reach", &path.display().to_string()]);
    }
    let output = system.cli(&["upload", "reach", &demos[2].display().to_string()]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("limit_reached") && stderr.contains("storage.max_demos_per_skill"),
        "{stderr}"
    );
    assert_eq!(demo_files(&system.data_dir(), "reach"), 2);
    assert!(system.cli_ok(&["skills"]).contains("reach  demos 2"));
    // Another skill still has room.
    system.cli_ok(&["upload", "lift", &demos[2].display().to_string()]);
}

/// `VmHWM` (peak resident memory) of a process, in kB.
fn peak_resident_kb(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).expect("proc status");
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .expect("VmHWM")
}

#[test]
fn a_4_gib_file_in_the_data_folder_is_moved_aside_unread_and_the_daemon_answers() {
    let mut system = System::new("storage-huge");
    let folder = system.data_dir().join("demos/reach");
    std::fs::create_dir_all(&folder).expect("folder");
    std::fs::write(folder.join("1.csv"), reach_csv(2.0, 0.3)).expect("demo");
    // 4 GiB of zeros that cost no disk: one "line" with no comma and no newline.
    let huge = folder.join("2.csv");
    std::fs::File::create(&huge)
        .and_then(|f| f.set_len(4 << 30))
        .expect("sparse file");
    system.start_daemon();
    let pid = system.daemon_pid().expect("running");
    assert!(system.cli_ok(&["skills"]).contains("reach  demos 1"));
    // Moved whole into rejected/, and never read: the daemon's peak memory is far below 4 GiB.
    assert!(!huge.exists());
    let rejected: Vec<_> = std::fs::read_dir(system.data_dir().join("rejected"))
        .expect("rejected/")
        .flatten()
        .map(|e| e.path())
        .collect();
    assert_eq!(rejected.len(), 1, "{rejected:?}");
    assert_eq!(
        std::fs::metadata(&rejected[0]).expect("size").len(),
        4 << 30
    );
    let peak = peak_resident_kb(pid);
    assert!(peak < 512 * 1024, "peak resident {peak} kB");
    // Logged once, in one short line that names the file.
    let log = std::fs::read_to_string(system.dir.join("daemon.log")).expect("log");
    let lines: Vec<&str> = log.lines().filter(|l| l.contains("2.csv")).collect();
    assert_eq!(lines.len(), 1, "{log}");
    assert!(lines[0].len() < 1000, "{} bytes", lines[0].len());
    assert!(log.len() < 100_000, "{} bytes of log", log.len());
}

#[test]
fn a_skill_name_that_breaks_the_rule_is_refused_before_anything_is_sent() {
    let mut system = System::new("skill-name");
    system.start_daemon();
    let demos = system.write_demos();
    let path = demos[0].display().to_string();
    for bad in ["-x", "_x"] {
        // After `--` (the CLI's own options first), so that the name is not taken for one.
        let output = Command::new(binary("exoteach"))
            .arg("upload")
            .arg("--config")
            .arg(&system.config)
            .arg("--instance")
            .arg(&system.instance)
            .args(["--", bad, &path])
            .output()
            .expect("run exoteach");
        assert!(!output.status.success(), "{bad}");
        let stderr = String::from_utf8_lossy(&output.stderr);
        // The wire's rule, said by the client: not the storage's at the end of the upload.
        assert!(
            stderr.contains("skill names start with a letter or a digit")
                && !stderr.contains("internal_error"),
            "{bad}: {stderr}"
        );
    }
    assert!(!system.data_dir().join("demos/-x").exists());
    assert!(!system.data_dir().join("demos/_x").exists());
    let skills = system.cli_ok(&["skills"]);
    assert!(!skills.contains("x  demos"), "{skills}");
}

#[test]
fn a_corrupt_demonstration_fails_its_training_by_name_and_is_moved_aside() {
    let mut system = System::new("storage-corrupt");
    let folder = system.data_dir().join("demos/reach");
    std::fs::create_dir_all(&folder).expect("folder");
    for (k, path) in system.write_demos().iter().enumerate() {
        std::fs::copy(path, folder.join(format!("{}.csv", k + 1))).expect("demo");
    }
    // A fourth that is CSV with a bad number on its third line.
    let mut bad = reach_csv(2.0, 0.3);
    bad = bad.replacen("\n0.0050,", "\n0.0050x,", 1);
    std::fs::write(folder.join("4.csv"), &bad).expect("bad demo");
    system.start_daemon();
    // Listed unread at start-up, found when training reads it.
    assert!(system.cli_ok(&["skills"]).contains("reach  demos 4"));
    let output = system.cli(&["train-skill", "reach"]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("demonstration 4") && stderr.contains("4.csv"),
        "{stderr}"
    );
    assert!(!folder.join("4.csv").exists());
    let corrupt: Vec<_> = std::fs::read_dir(system.data_dir().join("corrupt"))
        .expect("corrupt/")
        .flatten()
        .map(|e| e.path())
        .collect();
    assert_eq!(corrupt.len(), 1, "{corrupt:?}");
    assert_eq!(std::fs::read_to_string(&corrupt[0]).expect("moved"), bad);
    // Without it the skill trains.
    assert!(system.cli_ok(&["skills"]).contains("reach  demos 3"));
    system.cli_ok(&["train-skill", "reach"]);
    assert!(
        system
            .cli_ok(&["skills"])
            .contains("reach  demos 3  trained")
    );
}

//! Who can command the arm (issue 12, items 1-3), with real processes: a root path or instance
//! files of another user keep the daemon and the plant from starting; a running instance has no
//! file another user can write; a sabotaged segment in /dev/shm blocks no command line past its
//! `--timeout-ms`; and the emergency stop over the daemon's Unix socket stops the arm with the
//! shared memory sabotaged, with every control client taken, but not for another user.
//!
//! The tests run as root (CI and this machine): "another user" is uid [`OTHER`], who owns files
//! given to it with chown and runs `exoteach estop` through `Command::uid`. As another user,
//! they say why and skip.

use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use exoteach_system_tests::{System, binary};
use shared_types::ipc::{Ipc, instance_files};
use shared_types::runtime::{effective_uid, estop_socket};
use shared_types::services::CONTROL_QOS;

/// The uid of the other user (no account needed: only root gives files to it).
const OTHER: u32 = 4242;

fn root_or_skip() -> bool {
    if effective_uid() != 0 {
        eprintln!("SKIPPED: only root can give files to another user or run as one");
        return false;
    }
    true
}

fn chmod(path: &Path, mode: u32) {
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode))
        .unwrap_or_else(|e| panic!("chmod {}: {e}", path.display()));
}

/// Runs `command` and waits at most `guard` for it: returns its output, or panics if it is still
/// running then (a liveness guard far above its own timeout, not a measurement).
fn finishes(mut command: Command, guard: Duration) -> Output {
    let mut child = command
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    let deadline = Instant::now() + guard;
    while child.try_wait().expect("wait").is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("{command:?} did not return within {guard:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    child.wait_with_output().expect("output")
}

/// `exoteach ARGS` on `system`'s instance, with a liveness guard of 20 s.
fn cli(system: &System, args: &[&str], uid: Option<u32>) -> Output {
    let mut command = Command::new(binary("exoteach"));
    command
        .args(args)
        .arg("--config")
        .arg(&system.config)
        .arg("--instance")
        .arg(&system.instance);
    if let Some(uid) = uid {
        command.uid(uid).gid(uid);
    }
    finishes(command, Duration::from_secs(20))
}

fn text(output: &Output) -> String {
    format!(
        "status {:?}\nstdout: {}\nstderr: {}",
        output.status.code(),
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    )
}

/// The instance's global segment in /dev/shm (iceoryx2's node counter).
fn global_segment(system: &System) -> PathBuf {
    instance_files(&system.settings)
        .into_iter()
        .find(|p| p.to_string_lossy().ends_with(".global_mgmt"))
        .expect("the instance's global_mgmt segment")
}

/// A daemon and a plant in hold.
fn holding(name: &str) -> System {
    let mut system = System::new(name);
    system.start_daemon();
    system.start_plant();
    system.wait_mode("idle", Duration::from_secs(20));
    let deadline = Instant::now() + Duration::from_secs(20);
    while system.status()["ready"] != true {
        assert!(Instant::now() < deadline, "no state:\n{}", system.logs());
        std::thread::sleep(Duration::from_millis(20));
    }
    system.cli_ok(&["hold"]);
    system.wait_mode("hold", Duration::from_secs(10));
    system
}

/// Issue 12.1: a root path that belongs to another user, or that others can write, and files of
/// the instance that belong to another user (a squatter's services): neither the daemon nor the
/// plant starts, and the message names the path, the owner and the mode.
#[test]
fn a_squatted_root_path_or_instance_file_keeps_daemon_and_plant_from_starting() {
    if !root_or_skip() {
        return;
    }
    let system = System::new("squat");
    let root = system.settings.root_path().to_path_buf();
    std::fs::create_dir_all(&root).unwrap();
    chmod(&root, 0o700);

    std::os::unix::fs::chown(&root, Some(OTHER), Some(OTHER)).unwrap();
    for plant in [false, true] {
        let (code, log) = system.refused_start(plant);
        assert_ne!(code, Some(0), "{log}");
        let expected = format!("{}: owned by uid {OTHER} (mode 0700)", root.display());
        assert!(log.contains(&expected), "plant={plant}: {log}");
    }
    std::os::unix::fs::chown(&root, Some(0), Some(0)).unwrap();

    chmod(&root, 0o777);
    for plant in [false, true] {
        let (code, log) = system.refused_start(plant);
        assert_ne!(code, Some(0), "{log}");
        let expected = format!("{}: mode 0777 (owner uid 0)", root.display());
        assert!(log.contains(&expected), "plant={plant}: {log}");
    }
    chmod(&root, 0o700);

    // The squatter's services: created, then given to the other user.
    let squatter = Ipc::new(&system.settings, "squatter").unwrap();
    let _command = squatter.create_plant_command().unwrap();
    let _state = squatter.create_plant_state().unwrap();
    let files = instance_files(&system.settings);
    assert!(files.len() > 3, "{files:?}");
    for file in &files {
        std::os::unix::fs::chown(file, Some(OTHER), None).unwrap();
    }
    for plant in [false, true] {
        let (code, log) = system.refused_start(plant);
        assert_ne!(code, Some(0), "{log}");
        assert!(
            log.contains(&format!("owned by uid {OTHER}")) && log.contains(&system.instance),
            "plant={plant}: {log}"
        );
    }
}

/// Issue 12.2: no file of a running instance that another user can write. iceoryx2 0.10 creates
/// the global segment 0666; the daemon and the plant make it 0600 (and own every file).
#[test]
fn a_running_instance_has_no_file_another_user_can_write() {
    let mut system = System::new("modes");
    system.start_daemon();
    system.start_plant();
    system.wait_mode("idle", Duration::from_secs(20));
    let uid = effective_uid();
    let root = system.settings.root_path();
    let mut checked = vec![root.to_path_buf()];
    checked.extend(instance_files(&system.settings));
    assert!(
        checked.iter().any(|p| p.starts_with("/dev/shm")),
        "{checked:?}"
    );
    for path in &checked {
        // A client's node (of wait_mode) may have gone between the listing and now.
        let Ok(meta) = std::fs::symlink_metadata(path) else {
            continue;
        };
        assert_eq!(meta.uid(), uid, "{}", path.display());
        assert_eq!(
            meta.mode() & 0o022,
            0,
            "{}: mode {:o}",
            path.display(),
            meta.mode()
        );
    }
    let segment = std::fs::metadata(global_segment(&system)).unwrap();
    assert_eq!(segment.mode() & 0o777, 0o600);
    let socket = estop_socket(root, &system.instance);
    assert_eq!(std::fs::metadata(socket).unwrap().mode() & 0o777, 0o600);
}

/// Issue 12.2: with the global segment truncated (any user could, while it was 0666), every
/// command line returns by its `--timeout-ms` (here 300 ms, against a 20 s guard), and the
/// emergency stop, which does not use iceoryx2, brings the holding arm to idle.
#[test]
fn with_the_shared_memory_sabotaged_commands_return_and_the_estop_stops() {
    let system = holding("sabotage");
    let tracking = system.tracking();
    let segment = global_segment(&system);
    std::fs::OpenOptions::new()
        .write(true)
        .open(&segment)
        .and_then(|f| f.set_len(0))
        .expect("truncate the global segment");
    for args in [
        &["status", "--timeout-ms", "300"][..],
        &["hold", "--timeout-ms", "300"],
        &["skills", "--timeout-ms", "300"],
    ] {
        let output = cli(&system, args, None);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            output.status.success() || stderr.contains("within --timeout-ms 300"),
            "{args:?}: {}",
            text(&output)
        );
    }
    let output = cli(&system, &["estop", "--timeout-ms", "2000"], None);
    assert!(
        output.status.success(),
        "{}\n{}",
        text(&output),
        system.logs()
    );
    assert_eq!(
        String::from_utf8_lossy(&output.stdout).trim(),
        "emergency stop: stopped fault"
    );
    // The loop itself says so on the tracking stream it had before the sabotage.
    let fault = shared_types::Mode::Fault.as_u32();
    let samples = tracking.collect(Duration::from_secs(10), |s| s.mode == fault);
    assert_eq!(samples.last().map(|s| s.mode), Some(fault));
}

/// Issue 12.3: with every control client the service allows taken, a control request is
/// refused, but the emergency stop still stops.
#[test]
fn no_number_of_control_clients_blocks_the_emergency_stop() {
    let system = holding("fullclients");
    let tracking = system.tracking();
    let node = Ipc::new(&system.settings, "test-clients").unwrap();
    let service = node.open_control().unwrap();
    let clients: Vec<_> = (0..CONTROL_QOS.max_clients)
        .map_while(|_| service.client().ok())
        .collect();
    assert!(!clients.is_empty());
    let refused = cli(&system, &["stop"], None);
    assert!(!refused.status.success(), "{}", text(&refused));
    assert!(
        String::from_utf8_lossy(&refused.stderr).contains("maximum number of clients"),
        "{}",
        text(&refused)
    );
    let hold = shared_types::Mode::Hold.as_u32();
    let before = tracking.collect(Duration::from_secs(10), |_| true);
    assert_eq!(before.last().map(|s| s.mode), Some(hold));
    let output = cli(&system, &["estop"], None);
    assert!(
        output.status.success(),
        "{}\n{}",
        text(&output),
        system.logs()
    );
    assert!(String::from_utf8_lossy(&output.stdout).contains("stopped fault"));
    let fault = shared_types::Mode::Fault.as_u32();
    let after = tracking.collect(Duration::from_secs(10), |s| s.mode == fault);
    assert_eq!(after.last().map(|s| s.mode), Some(fault));
    drop(clients);
    // Latched: a hold after the stop does not move the arm again; only reset leaves the fault.
    system.cli(&["hold"]);
    let status = system.status();
    assert_eq!(status["mode"], "fault");
    assert_eq!(status["fault_rule"], "emergency_stop");
}

/// The emergency stop answers only this user or root (SO_PEERCRED): with the folder and the
/// socket opened to everyone, another user's `exoteach estop` is refused and the arm holds.
#[test]
fn the_emergency_stop_refuses_another_user() {
    if !root_or_skip() {
        return;
    }
    let system = holding("estopuid");
    let root = system.settings.root_path().to_path_buf();
    let socket = estop_socket(&root, &system.instance);
    chmod(&root, 0o711);
    chmod(&socket, 0o666);
    let output = cli(&system, &["estop"], Some(OTHER));
    chmod(&root, 0o700);
    chmod(&socket, 0o600);
    assert!(!output.status.success(), "{}", text(&output));
    assert!(
        String::from_utf8_lossy(&output.stderr).contains(&format!("refused uid {OTHER}")),
        "{}",
        text(&output)
    );
    assert_eq!(system.status()["mode"], "hold");
}

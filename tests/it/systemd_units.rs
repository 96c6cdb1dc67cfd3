//! The systemd units in `deploy/systemd`: the settings the daemon and the plant need (readiness,
//! restart policy, shared memory kept, real-time limits, the data folder, one user for both,
//! every variable defined), checked key by key; and `systemd-analyze verify` on them where it is
//! installed (skipped with the reason otherwise).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from(".."))
}

fn deploy(name: &str) -> PathBuf {
    workspace().join("deploy/systemd").join(name)
}

/// A unit file as `section -> key -> values` (a key may repeat). Comments and blank lines are
/// skipped; a line that is neither a section, a comment nor `key=value` fails the test.
type Unit = BTreeMap<String, BTreeMap<String, Vec<String>>>;

fn parse_unit(path: &Path) -> Unit {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut unit = Unit::new();
    let mut section = String::new();
    for (number, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') || line.starts_with(';') {
            continue;
        }
        if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            section = name.to_owned();
            continue;
        }
        let (key, value) = line
            .split_once('=')
            .unwrap_or_else(|| panic!("{}:{}: not key=value", path.display(), number + 1));
        assert!(
            !section.is_empty(),
            "{}:{}: key outside a section",
            path.display(),
            number + 1
        );
        unit.entry(section.clone())
            .or_default()
            .entry(key.trim().to_owned())
            .or_default()
            .push(value.trim().to_owned());
    }
    unit
}

fn get<'a>(unit: &'a Unit, section: &str, key: &str) -> &'a str {
    unit.get(section)
        .and_then(|s| s.get(key))
        .and_then(|v| v.last())
        .map(String::as_str)
        .unwrap_or_else(|| panic!("[{section}] {key} is missing"))
}

/// `KEY=value` assignments of `Environment=` lines and of the sample environment file.
fn environment(unit: &Unit) -> BTreeMap<String, String> {
    let mut env = BTreeMap::new();
    for line in unit["Service"].get("Environment").into_iter().flatten() {
        for assignment in line.split_whitespace() {
            let (k, v) = assignment.split_once('=').expect("KEY=value");
            env.insert(k.to_owned(), v.to_owned());
        }
    }
    env
}

fn env_file() -> BTreeMap<String, String> {
    let path = deploy("exoteach.env");
    let text = std::fs::read_to_string(&path).expect("sample environment file");
    text.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(|l| {
            let (k, v) = l
                .split_once('=')
                .unwrap_or_else(|| panic!("{}: `{l}` is not KEY=value", path.display()));
            assert!(
                k.chars().all(|c| c.is_ascii_uppercase() || c == '_'),
                "{}: bad variable name {k:?}",
                path.display()
            );
            (k.to_owned(), v.to_owned())
        })
        .collect()
}

/// The `${VAR}` references of a command line.
fn references(command: &str) -> Vec<String> {
    command
        .split("${")
        .skip(1)
        .map(|rest| rest.split('}').next().unwrap_or("").to_owned())
        .collect()
}

fn check_common(unit: &Unit, name: &str) {
    assert_eq!(get(unit, "Service", "Restart"), "on-failure", "{name}");
    assert_eq!(
        get(unit, "Service", "RemoveIPC"),
        "no",
        "{name}: shared memory"
    );
    check_hardening(unit, name);
    // Started within a bound that covers the start-up (the daemon's READY=1, the plant's wait
    // for the daemon's services: connect_timeout 10 s in config/plant.toml).
    let start: f64 = get(unit, "Service", "TimeoutStartSec")
        .parse()
        .expect("seconds");
    assert!(
        (10.0..=60.0).contains(&start),
        "{name}: TimeoutStartSec {start}"
    );
    assert_eq!(get(unit, "Service", "LimitMEMLOCK"), "infinity", "{name}");
    assert_eq!(get(unit, "Service", "KillSignal"), "SIGTERM", "{name}");
    assert_eq!(
        get(unit, "Service", "EnvironmentFile"),
        "-/etc/exoteach/exoteach.env"
    );
    assert!(get(unit, "Service", "RestartSec").parse::<f64>().unwrap() > 0.0);
    let rtprio: u32 = get(unit, "Service", "LimitRTPRIO")
        .parse()
        .expect("a number");
    // The daemon's configuration asks for this FIFO priority; the limit must allow it.
    let config =
        std::fs::read_to_string(workspace().join("config/exoteach.toml")).unwrap_or_default();
    let asked = config
        .lines()
        .filter_map(|l| l.trim().strip_prefix("fifo_priority"))
        .filter_map(|rest| rest.trim().strip_prefix('='))
        .filter_map(|v| v.split('#').next()?.trim().parse::<u32>().ok())
        .next()
        .unwrap_or(80);
    assert!(
        rtprio >= asked,
        "{name}: LimitRTPRIO {rtprio} < fifo_priority {asked}"
    );
    // Every variable of ExecStart is defined by the unit or the sample environment file.
    let mut defined = environment(unit);
    defined.extend(env_file());
    for var in references(get(unit, "Service", "ExecStart")) {
        assert!(
            defined.contains_key(&var),
            "{name}: ExecStart uses ${{{var}}}, defined nowhere"
        );
    }
    assert!(!get(unit, "Install", "WantedBy").is_empty());
}

/// Issue 12.14: only the capabilities realtime needs, the system calls of a service, Unix
/// sockets only, the kernel, devices and other users' files out of reach; realtime allowed.
fn check_hardening(unit: &Unit, name: &str) {
    let mut caps: Vec<&str> = get(unit, "Service", "CapabilityBoundingSet")
        .split_whitespace()
        .collect();
    caps.sort();
    assert_eq!(caps, ["CAP_IPC_LOCK", "CAP_SYS_NICE"], "{name}");
    let filters = &unit["Service"]["SystemCallFilter"];
    assert_eq!(filters[0], "@system-service", "{name}");
    assert!(
        filters[1].starts_with("~@privileged"),
        "{name}: {filters:?}"
    );
    for (key, value) in [
        ("RestrictAddressFamilies", "AF_UNIX"),
        ("PrivateNetwork", "yes"),
        ("PrivateDevices", "yes"),
        ("PrivateTmp", "yes"),
        ("ProtectSystem", "strict"),
        ("ProtectHome", "yes"),
        ("ProtectKernelTunables", "yes"),
        ("ProtectKernelModules", "yes"),
        ("ProtectKernelLogs", "yes"),
        ("ProtectControlGroups", "yes"),
        ("ProtectClock", "yes"),
        ("LockPersonality", "yes"),
        ("MemoryDenyWriteExecute", "yes"),
        ("NoNewPrivileges", "yes"),
        ("RestrictNamespaces", "yes"),
        ("RestrictSUIDSGID", "yes"),
        ("SystemCallArchitectures", "native"),
        // SCHED_FIFO for the control thread.
        ("RestrictRealtime", "no"),
        ("UMask", "0077"),
    ] {
        assert_eq!(get(unit, "Service", key), value, "{name}: {key}");
    }
}

#[test]
fn the_daemon_unit_has_what_exoteachd_needs() {
    let unit = parse_unit(&deploy("exoteachd.service"));
    check_common(&unit, "exoteachd.service");
    assert_eq!(get(&unit, "Service", "Type"), "notify", "readiness");
    assert_eq!(get(&unit, "Service", "NotifyAccess"), "main");
    let state = get(&unit, "Service", "StateDirectory");
    assert_eq!(state, "exoteach");
    let exec = get(&unit, "Service", "ExecStart");
    let words: Vec<&str> = exec.split_whitespace().collect();
    assert!(words[0].ends_with("/exoteachd"), "{exec}");
    let data = words
        .iter()
        .position(|w| *w == "--data")
        .map(|i| words[i + 1]);
    assert_eq!(
        data,
        Some(format!("/var/lib/{state}").as_str()),
        "the data folder is the StateDirectory"
    );
    assert!(words.contains(&"--config") && words.contains(&"--instance"));
    assert_eq!(get(&unit, "Install", "WantedBy"), "multi-user.target");
    // The root path's folder: the service user's alone, kept across a restart.
    assert_eq!(get(&unit, "Service", "RuntimeDirectory"), "exoteach");
    assert_eq!(get(&unit, "Service", "RuntimeDirectoryMode"), "0700");
    assert_eq!(get(&unit, "Service", "RuntimeDirectoryPreserve"), "restart");
    assert_eq!(
        shared_types::runtime::SYSTEM_RUNTIME_DIR,
        "/run/exoteach",
        "the folder RuntimeDirectory=exoteach makes"
    );
}

#[test]
fn the_plant_unit_follows_the_daemon_as_the_same_user() {
    let plant = parse_unit(&deploy("exoteach-plant.service"));
    let daemon = parse_unit(&deploy("exoteachd.service"));
    check_common(&plant, "exoteach-plant.service");
    assert_eq!(get(&plant, "Unit", "BindsTo"), "exoteachd.service");
    assert_eq!(get(&plant, "Unit", "After"), "exoteachd.service");
    // iceoryx2 makes its shared memory readable by its owner only.
    assert_eq!(
        get(&plant, "Service", "User"),
        get(&daemon, "Service", "User")
    );
    assert_eq!(
        get(&plant, "Service", "Group"),
        get(&daemon, "Service", "Group")
    );
    let exec = get(&plant, "Service", "ExecStart");
    assert!(
        exec.split_whitespace()
            .next()
            .unwrap()
            .ends_with("/exoteach-plant")
            && exec.contains(" run --config "),
        "{exec}"
    );
    // The plant writes in the daemon's runtime folder, which it finds as its user's.
    assert_eq!(
        get(&plant, "Service", "ReadWritePaths"),
        shared_types::runtime::SYSTEM_RUNTIME_DIR
    );
    // Both join the same instance.
    assert_eq!(
        environment(&plant)["EXOTEACH_INSTANCE"],
        environment(&daemon)["EXOTEACH_INSTANCE"]
    );
}

#[test]
fn the_sample_environment_file_names_the_shipped_settings() {
    let env = env_file();
    for key in [
        "EXOTEACH_CONFIG",
        "EXOTEACH_PLANT_CONFIG",
        "EXOTEACH_INSTANCE",
    ] {
        assert!(env.contains_key(key), "{key} missing");
    }
    assert!(
        env["EXOTEACH_INSTANCE"]
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_')
    );
    // The log filter under the name the programs read.
    assert_eq!(env[shared_types::log::FILTER_VARIABLE], "info");
}

/// `systemd-analyze verify` on copies of the units whose programs are the built binaries (or
/// `/bin/true` where they are not built), since verify also checks that the programs exist.
#[test]
fn systemd_analyze_verifies_the_units() {
    let probe = Command::new("systemd-analyze").arg("--version").output();
    if probe.is_err() {
        eprintln!(
            "SKIPPED: systemd-analyze is not installed; the units were checked key by key only"
        );
        return;
    }
    let dir = std::env::temp_dir().join(format!("exoteach-units-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let profile = std::env::current_exe()
        .ok()
        .and_then(|exe| Some(exe.parent()?.parent()?.to_path_buf()));
    let built = |name: &str| {
        profile
            .as_ref()
            .map(|p| p.join(name))
            .filter(|p| p.exists())
            .map(|p| p.display().to_string())
            .unwrap_or_else(|| "/bin/true".to_owned())
    };
    let mut paths = Vec::new();
    for name in ["exoteachd.service", "exoteach-plant.service"] {
        let text = std::fs::read_to_string(deploy(name)).unwrap();
        let text = text
            .replace(
                "/usr/local/bin/exoteachd ",
                &format!("{} ", built("exoteachd")),
            )
            .replace(
                "/usr/local/bin/exoteach-plant ",
                &format!("{} ", built("exoteach-plant")),
            );
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        paths.push(path);
    }
    let out = Command::new("systemd-analyze")
        .arg("verify")
        .args(&paths)
        .output()
        .expect("run systemd-analyze");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let _ = std::fs::remove_dir_all(&dir);
    // Only complaints about our units count (a minimal container lacks some system units).
    let ours: Vec<&str> = stderr.lines().filter(|l| l.contains("exoteach")).collect();
    assert!(
        out.status.success() && ours.is_empty(),
        "systemd-analyze verify: {}\n{stderr}",
        out.status
    );
}

/// Issue 12.14: `systemd-analyze security --offline=yes` rates each unit at most 3.0 (the
/// figure is in docs/install.md); skipped with the reason where systemd-analyze is missing.
#[test]
fn systemd_analyze_rates_both_units_at_most_3() {
    if Command::new("systemd-analyze")
        .arg("--version")
        .output()
        .is_err()
    {
        eprintln!("SKIPPED: systemd-analyze is not installed");
        return;
    }
    for name in ["exoteachd.service", "exoteach-plant.service"] {
        let out = Command::new("systemd-analyze")
            .args(["security", "--offline=yes", "--no-pager"])
            .arg(deploy(name))
            .output()
            .expect("run systemd-analyze");
        let text = String::from_utf8_lossy(&out.stdout);
        let level: f64 = text
            .lines()
            .find_map(|l| l.split("Overall exposure level for ").nth(1))
            .and_then(|rest| rest.split(": ").nth(1))
            .and_then(|rest| rest.split_whitespace().next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("{name}: no overall level in:\n{text}"));
        assert!(level <= 3.0, "{name}: exposure {level}\n{text}");
    }
}

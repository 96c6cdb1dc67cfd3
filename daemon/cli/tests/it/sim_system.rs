//! `exoteach sim` end to end: the real plant, daemon and teacher processes over iceoryx2.
//!
//! - lockstep gives the same tracking digest twice (bit-identical runs);
//! - the run meets the accuracy targets and writes every file it promises;
//! - Ctrl-C and a dying child stop everything and leave no process and no shared memory behind.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const EXE: &str = env!("CARGO_BIN_EXE_exoteach");

pub(crate) fn out_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("exoteach-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// The instance and root path `sim` wrote into the daemon's configuration.
fn instance_of(out: &Path) -> (String, PathBuf) {
    let text = std::fs::read_to_string(out.join("config/exoteachd.toml")).expect("daemon config");
    let value = |key: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(&format!("{key} = ")))
            .map(|v| v.trim().trim_matches('"').to_string())
            .expect(key)
    };
    (value("instance"), PathBuf::from(value("root_path")))
}

/// No file of the run's instances is left in /dev/shm or under its root path.
pub(crate) fn assert_clean(out: &Path) {
    let (instance, root) = instance_of(out);
    let left: Vec<String> = std::fs::read_dir("/dev/shm")
        .map(|entries| {
            entries
                .flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|name| name.starts_with(&instance))
                .collect()
        })
        .unwrap_or_default();
    assert!(left.is_empty(), "shared memory left behind: {left:?}");
    assert!(
        !root.exists(),
        "iceoryx2 root path left behind: {}",
        root.display()
    );
}

fn alive(pid: i32) -> bool {
    // SAFETY: signal 0 only asks whether the process exists.
    unsafe { libc::kill(pid, 0) == 0 }
}

fn summary(stdout: &str) -> serde_json::Value {
    let last = stdout.lines().last().expect("output");
    let json = last
        .strip_prefix("SUMMARY ")
        .expect("the last line is the summary");
    serde_json::from_str(json).expect("JSON")
}

fn sim(out: &Path, extra: &[&str]) -> (serde_json::Value, String) {
    sim_seeded(out, "3", extra)
}

/// `sim --demos 2 --seed SEED`, its summary and stderr (it must succeed).
pub(crate) fn sim_seeded(out: &Path, seed: &str, extra: &[&str]) -> (serde_json::Value, String) {
    let output = Command::new(EXE)
        .args(["sim", "--demos", "2", "--seed", seed, "--out"])
        .arg(out)
        .args(extra)
        .output()
        .expect("exoteach runs");
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert!(output.status.success(), "exoteach sim failed: {stderr}");
    (summary(&String::from_utf8_lossy(&output.stdout)), stderr)
}

#[test]
fn lockstep_runs_are_bit_identical_and_clean_up() {
    let (a, b) = (out_dir("det-a"), out_dir("det-b"));
    let (first, stderr) = sim(&a, &[]);
    let (second, _) = sim(&b, &[]);
    assert_eq!(
        first["digest"], second["digest"],
        "two lockstep runs differ"
    );
    assert_eq!(first["tracking_rms_rad"], second["tracking_rms_rad"]);
    assert_eq!(first["demos"], 2);
    assert_eq!(first["overruns"], 0);
    // Progress on stderr, in order.
    let teaching = stderr.find("teaching 2/2").expect("teaching progress");
    let training = stderr.find("training").expect("training progress");
    let playing = stderr.find("playing").expect("playing progress");
    assert!(teaching < training && training < playing, "{stderr}");
    for out in [&a, &b] {
        assert_clean(out);
        for file in [
            "tracking.csv",
            "joints.svg",
            "hand.svg",
            "report.md",
            "data/skills/reach.toml",
            "data/demos/reach/1.csv",
            "data/demos/reach/2.csv",
        ] {
            assert!(
                out.join(file).is_file(),
                "{file} missing in {}",
                out.display()
            );
        }
        // The digest is the SHA-256 of the tracking log as written.
        let log = std::fs::read(out.join("tracking.csv")).unwrap();
        let digest: String =
            sha2::Digest::finalize(<sha2::Sha256 as sha2::Digest>::new_with_prefix(&log))
                .iter()
                .map(|b| format!("{b:02x}"))
                .collect();
        assert_eq!(first["digest"], digest.as_str());
        std::fs::remove_dir_all(out).unwrap();
    }
}

/// A running `sim` with the rest of its stderr.
type Started = (
    Child,
    BufReader<std::process::ChildStderr>,
    Vec<(String, i32)>,
);

/// Starts `sim` and returns it once its stderr shows `marker`, with the pids it announced.
fn start_until(out: &Path, marker: &str) -> Started {
    let mut child = Command::new(EXE)
        .args(["sim", "--demos", "3", "--out"])
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("exoteach runs");
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut lines = Vec::new();
    let mut pids = Vec::new();
    let started = Instant::now();
    loop {
        let mut line = String::new();
        assert!(
            stderr.read_line(&mut line).unwrap() > 0,
            "sim ended early: {lines:?}"
        );
        let line = line.trim_end().to_string();
        // "<time>  INFO exoteach sim: started exoteachd (pid 123)"
        if let Some((_, rest)) = line.split_once("exoteach sim: started ") {
            let (name, pid) = rest.split_once(" (pid ").unwrap();
            pids.push((name.to_string(), pid.trim_end_matches(')').parse().unwrap()));
        }
        let done = line.contains(marker);
        lines.push(line);
        if done {
            break;
        }
        assert!(started.elapsed() < Duration::from_secs(60), "{lines:?}");
    }
    (child, stderr, pids)
}

/// Waits for `sim` to fail and returns the rest of its stderr.
fn rest_of_stderr(child: &mut Child, mut stderr: BufReader<std::process::ChildStderr>) -> String {
    let mut text = String::new();
    std::io::Read::read_to_string(&mut stderr, &mut text).unwrap();
    let status = child.wait().unwrap();
    assert!(!status.success(), "{text}");
    text
}

#[test]
fn ctrl_c_stops_every_process_and_removes_the_shared_memory() {
    let out = out_dir("sigint");
    let (mut child, stderr, pids) = start_until(&out, "teaching 2/3");
    assert_eq!(pids.len(), 2, "{pids:?}");
    // SAFETY: sending SIGINT to our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let rest = rest_of_stderr(&mut child, stderr);
    assert!(rest.contains("interrupted by SIGINT"), "{rest}");
    for (name, pid) in &pids {
        assert!(!alive(*pid), "{name} (pid {pid}) still runs");
    }
    assert_clean(&out);
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn a_dying_child_is_named_and_everything_else_stops() {
    let out = out_dir("child-dies");
    let (mut child, stderr, pids) = start_until(&out, "teaching 1/3");
    let plant = pids
        .iter()
        .find(|(name, _)| name == "exoteach-plant")
        .expect("plant pid")
        .1;
    // SAFETY: killing the plant our child started.
    unsafe { libc::kill(plant, libc::SIGKILL) };
    let rest = rest_of_stderr(&mut child, stderr);
    assert!(
        rest.contains("exoteach-plant was killed by SIGKILL (9)"),
        "{rest}"
    );
    for (name, pid) in &pids {
        assert!(!alive(*pid), "{name} (pid {pid}) still runs");
    }
    assert_clean(&out);
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn bad_arguments_are_refused_with_the_rule_and_change_nothing() {
    let run = |args: &[&str]| {
        let output = Command::new(EXE).arg("sim").args(args).output().unwrap();
        assert!(!output.status.success(), "{args:?} was accepted");
        String::from_utf8_lossy(&output.stderr).into_owned()
    };
    let error = run(&[
        "--robot",
        "exo4",
        "--task",
        "circle",
        "--out",
        "/nonexistent/x",
    ]);
    assert!(
        error.contains("--task circle is not a task of --robot exo4"),
        "{error}"
    );
    assert!(run(&["--demos", "1"]).contains("--demos"));
    // An output folder that holds files is refused and left as it was.
    let out = out_dir("busy");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let error = run(&["--out", out.to_str().unwrap()]);
    assert!(error.contains("exists and is not empty"), "{error}");
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 1);
    std::fs::remove_dir_all(&out).unwrap();
}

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

/// The UR5 of sim-plant's test data, changed by `edit`, written into `dir`.
pub(crate) fn ur5(dir: &Path, edit: impl Fn(&str) -> String) -> PathBuf {
    let published = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../sim-plant/tests/data/robots/ur5/ur5_robot.urdf");
    let text = std::fs::read_to_string(published).expect("the UR5");
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join("ur5_robot.urdf");
    std::fs::write(&path, edit(&text)).unwrap();
    path
}

/// The columns `name` of a CSV file.
fn column(path: &Path, name: &str) -> Vec<f64> {
    let text = std::fs::read_to_string(path).expect("a CSV file");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let i = header.iter().position(|h| *h == name).expect(name);
    lines
        .map(|l| {
            l.split(',')
                .nth(i)
                .expect("a value")
                .parse()
                .expect("a number")
        })
        .collect()
}

/// The UR5 with wrist_3_joint's velocity limit at 0 ("not given").
fn without_wrist_3_velocity(text: &str) -> String {
    // wrist_1, wrist_2 and wrist_3 share this limit; wrist_3_joint's is the last.
    let limit =
        r#"<limit effort="28.0" lower="-6.28318530718" upper="6.28318530718" velocity="3.2"/>"#;
    let at = text.rfind(limit).expect("wrist_3_joint's limit");
    let mut changed = text.to_string();
    changed.replace_range(at..at + limit.len(), &limit.replace("3.2", "0"));
    changed
}

const UR5_JOINTS: [&str; 6] = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
];

#[test]
fn sim_urdf_runs_the_published_ur5_to_the_end_with_finite_tracking() {
    let robots = out_dir("ur5-robot");
    let urdf = ur5(&robots, str::to_string);
    let out = out_dir("ur5");
    let (summary, _) = sim(&out, &["--urdf", urdf.to_str().unwrap()]);
    assert_eq!(summary["robot"], "ur5");
    assert_eq!(summary["task"], "reach");
    assert_eq!(summary["overruns"], 0);
    let figure = |key: &str| summary[key].as_f64().expect(key);
    // The reach is 0.8 rad per joint; a PD of 5 Hz over the exact model's feed-forward tracks it
    // to a small fraction of that, and the skill stays near its two demonstrations.
    for (key, bound) in [
        ("tracking_rms_rad", 0.01),
        ("tracking_max_rad", 0.05),
        ("generated_vs_demos_rms_rad", 0.2),
    ] {
        let value = figure(key);
        assert!(value.is_finite() && value < bound, "{key} = {value}");
    }
    // Every joint reached from the middle of its range (0) by a fifth of it, capped at 0.8 rad,
    // towards the upper limit (the ranges are symmetric), and came back.
    for joint in UR5_JOINTS {
        let q = column(&out.join("data/demos/reach/1.csv"), joint);
        let highest = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert!((highest - 0.8).abs() < 0.05, "{joint} reached {highest}");
        assert!(q[0].abs() < 0.02 && q[q.len() - 1].abs() < 0.02, "{joint}");
        let tracked = column(&out.join("tracking.csv"), &format!("{joint}.q"));
        assert!(tracked.iter().all(|x| x.is_finite()));
    }
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("# exoteach sim: reach on ur5"), "{report}");
    assert!(
        report.contains("gains derived from the mass matrix"),
        "{report}"
    );
    assert!(out.join("joints.svg").is_file() && out.join("hand.svg").is_file());
    assert_clean(&out);
    std::fs::remove_dir_all(&out).unwrap();
    std::fs::remove_dir_all(&robots).unwrap();
}

#[test]
fn sim_urdf_keeps_a_continuous_joint_unwrapped_in_every_csv() {
    // The UR5 with a continuous last wrist joint held at 6.5 rad (past a full turn): the
    // demonstrations the daemon recorded, the skill and the tracking log stay on the unwrapped
    // angle, from 6.5 to 7.5 rad (the continuous reach is 1 rad) and back.
    let robots = out_dir("ur5-continuous-robot");
    let urdf = ur5(&robots, |text| {
        text.replace(
            r#"<joint name="wrist_3_joint" type="revolute">"#,
            r#"<joint name="wrist_3_joint" type="continuous">"#,
        )
    });
    let out = out_dir("ur5-continuous");
    let (summary, _) = sim(
        &out,
        &["--urdf", urdf.to_str().unwrap(), "--q0", "0,0,0,0,0,6.5"],
    );
    let rms = summary["tracking_rms_rad"].as_f64().unwrap();
    assert!(rms.is_finite() && rms < 0.01, "{rms}");
    for (file, name) in [
        ("data/demos/reach/1.csv", "wrist_3_joint"),
        ("data/demos/reach/2.csv", "wrist_3_joint"),
        ("tracking.csv", "wrist_3_joint.q"),
        ("tracking.csv", "wrist_3_joint.q_des"),
    ] {
        let q = column(&out.join(file), name);
        let (lowest, highest) = q
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        assert!(
            lowest > 6.4 && (highest - 7.5).abs() < 0.05,
            "{file} {name}: [{lowest}, {highest}]"
        );
        // No jump between samples (a wrap would be 2 pi).
        let step = q
            .windows(2)
            .map(|w| (w[1] - w[0]).abs())
            .fold(0.0, f64::max);
        assert!(step < 0.01, "{file} {name}: a step of {step}");
    }
    assert_clean(&out);
    std::fs::remove_dir_all(&out).unwrap();
    std::fs::remove_dir_all(&robots).unwrap();
}

#[test]
fn sim_urdf_refuses_a_floating_joint_and_a_missing_limit_by_name_and_writes_nothing() {
    let robots = out_dir("ur5-bad-robots");
    let refuse = |urdf: &Path, extra: &[&str]| {
        let out = out_dir("ur5-bad");
        let output = Command::new(EXE)
            .args(["sim", "--urdf", urdf.to_str().unwrap(), "--out"])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap();
        assert!(!output.status.success());
        assert!(!out.exists(), "{} was written", out.display());
        String::from_utf8_lossy(&output.stderr).into_owned()
    };
    let floating = ur5(&robots.join("floating"), |text| {
        text.replace(
            r#"<joint name="shoulder_pan_joint" type="revolute">"#,
            r#"<joint name="shoulder_pan_joint" type="floating">"#,
        )
    });
    let error = refuse(&floating, &[]);
    assert!(
        error.contains("--urdf: ")
            && error.contains("shoulder_pan_joint")
            && error.contains("floating"),
        "{error}"
    );
    let no_velocity = ur5(&robots.join("velocity"), without_wrist_3_velocity);
    let error = refuse(&no_velocity, &[]);
    assert!(
        error.contains("joint \"wrist_3_joint\" has no velocity limit")
            && error.contains("`velocity` under [limits.wrist_3_joint]")
            && error.contains("--config"),
        "{error}"
    );
    // --q0 of the wrong length, and a task that is not the generic one.
    let published = ur5(&robots.join("published"), str::to_string);
    let error = refuse(&published, &["--q0", "0,0"]);
    assert!(
        error.contains("--q0 gives 2 values, the robot has 6 moving joints"),
        "{error}"
    );
    let error = refuse(&published, &["--task", "circle"]);
    assert!(
        error.contains("--task circle is not a task of --urdf"),
        "{error}"
    );
    std::fs::remove_dir_all(&robots).unwrap();
}

#[test]
fn sim_urdf_takes_gains_and_a_missing_limit_from_config() {
    // The UR5 without wrist_3_joint's velocity limit, completed by a daemon configuration that
    // also gives the gains (the shipped file with six joints' kp and kd).
    let robots = out_dir("ur5-config-robot");
    let urdf = ur5(&robots, without_wrist_3_velocity);
    let shipped = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/exoteach.toml"),
    )
    .unwrap();
    let gains = "kp = [4000.0, 4000.0, 800.0, 250.0, 250.0, 20.0]\nkd = [250.0, 250.0, 50.0, 15.0, 15.0, 1.0]";
    let config = shipped.replace(
        "kp = [400.0, 400.0, 60.0, 150.0]   # N m / rad\nkd = [12.0, 12.0, 1.5, 5.0]        # N m s / rad",
        gains,
    ) + "\n[limits.wrist_3_joint]\nvelocity = 3.2\n";
    assert!(config.contains(gains));
    let config_path = robots.join("exoteach.toml");
    std::fs::write(&config_path, config).unwrap();
    let out = out_dir("ur5-config");
    let (summary, _) = sim(
        &out,
        &[
            "--urdf",
            urdf.to_str().unwrap(),
            "--config",
            config_path.to_str().unwrap(),
        ],
    );
    let rms = summary["tracking_rms_rad"].as_f64().unwrap();
    assert!(rms.is_finite() && rms < 0.01, "{rms}");
    let written = std::fs::read_to_string(out.join("config/exoteachd.toml")).unwrap();
    assert!(
        written.contains("kp = [4000.0, 4000.0, 800.0, 250.0, 250.0, 20.0]"),
        "{written}"
    );
    assert!(written.contains("[limits.wrist_3_joint]"), "{written}");
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(!report.contains("gains derived"), "{report}");
    assert_clean(&out);
    std::fs::remove_dir_all(&out).unwrap();
    std::fs::remove_dir_all(&robots).unwrap();
}

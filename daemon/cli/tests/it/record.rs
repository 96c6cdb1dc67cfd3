//! `exoteach record` as a process against a tracking service this test creates (standing in for
//! the daemon): every published sample reaches the CSV with its values, a gap the publisher left
//! in `seq` is reported on stderr, SIGTERM ends the recording with exit 0 and a complete file,
//! and nothing of the instance is left behind. `exoteach plot` then draws the recording.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use shared_types::ipc::{Ipc, IpcSettings, remove_instance_files};
use shared_types::{Mode, TrackingSample};

struct Instance {
    settings: IpcSettings,
    dir: PathBuf,
    /// A daemon configuration naming the instance, its root path and the exo4 robot.
    config: PathBuf,
}

impl Instance {
    fn new(test: &str) -> Instance {
        let name = format!("rec_{test}_{}", std::process::id());
        let dir = std::env::temp_dir().join(format!("exoteach-test-{name}"));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let settings = IpcSettings::new(&name, dir.join("iox2")).unwrap();
        // The shipped configuration, on this instance, root path and robot.
        let config = dir.join("exoteach.toml");
        let shipped = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config/exoteach.toml");
        let mut table: toml::Table =
            toml::from_str(&std::fs::read_to_string(shipped).unwrap()).unwrap();
        let s = |v: String| toml::Value::String(v);
        table.insert("instance".into(), s(name.clone()));
        table.insert("robot".into(), s(exo4_urdf().display().to_string()));
        table["ipc"].as_table_mut().unwrap().insert(
            "root_path".into(),
            s(settings.root_path().display().to_string()),
        );
        let text = toml::to_string(&table).unwrap();
        std::fs::write(&config, text).unwrap();
        Instance {
            settings,
            dir,
            config,
        }
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        let _ = remove_instance_files(&self.settings);
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn sample(seq: u64) -> TrackingSample {
    let mut s = TrackingSample {
        seq,
        state_seq: seq,
        stamp_ns: 1_000 + seq,
        sim_time_ns: seq * 1_000_000,
        mode: Mode::Play.as_u32(),
        count: 4,
        ..TrackingSample::default()
    };
    for j in 0..4 {
        let x = seq as f64 * 1e-3 + j as f64;
        s.q_des[j] = x.sin();
        s.dq_des[j] = x.cos();
        s.q[j] = x.sin() - 1e-4;
        s.dq[j] = -x;
        s.tau[j] = 10.0 * x;
    }
    s
}

fn exo4_urdf() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/exo4.urdf")
}

#[test]
fn record_writes_every_sample_reports_gaps_and_stops_on_sigterm() {
    let instance = Instance::new("sigterm");
    let ipc = Ipc::new(&instance.settings, "fake-daemon").unwrap();
    let service = ipc.create_tracking().unwrap();
    let publisher = service.publisher().unwrap();
    let out = instance.dir.join("tracking.csv");
    let mut child = Command::new(env!("CARGO_BIN_EXE_exoteach"))
        .args(["record", "--config"])
        .arg(&instance.config)
        .arg("--out")
        .arg(&out)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();

    // Sample 0 goes out until the recorder's subscriber has it (no history: nothing before).
    let deadline = Instant::now() + Duration::from_secs(20);
    while publisher.send(&sample(0)).unwrap() == 0 {
        if let Some(status) = child.try_wait().unwrap() {
            let mut stderr = String::new();
            std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
            panic!("exoteach record exited ({status}): {stderr}");
        }
        assert!(Instant::now() < deadline, "the recorder never subscribed");
        std::thread::sleep(Duration::from_millis(2));
    }
    // 149 more, fewer than the subscriber's buffer, with seq 40..=44 never published.
    let sent: Vec<u64> = (0..150).filter(|s| !(40..45).contains(s)).collect();
    for &seq in &sent[1..] {
        assert_eq!(publisher.send(&sample(seq)).unwrap(), 1);
    }
    // SAFETY: kill(2) on our own child, not yet reaped (its pid cannot be reused).
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
    let status = child.wait().unwrap();
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
    assert!(status.success(), "{status}: {stderr}");
    assert!(
        stderr.contains("145 samples written, 5 missing in 1 gaps (5 from seq 40)"),
        "{stderr}"
    );

    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        &header[..4],
        &["cycle", "t", "mode", "shoulder_flexion.q_des"]
    );
    assert_eq!(header.len(), 3 + 5 * 4 + 2);
    assert_eq!(header[3 + 4 * 4 + 3], "elbow_flexion.tau");
    assert_eq!(&header[23..], &["state_seq", "stamp_ns"]);
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), sent.len());
    for (row, &seq) in rows.iter().zip(&sent) {
        let expected = sample(seq);
        assert_eq!(row[0].parse::<u64>().unwrap(), seq);
        assert_eq!(row[2], "play");
        let t: f64 = row[1].parse().unwrap();
        assert_eq!(t, seq as f64 / 1000.0, "seq {seq}");
        let values: Vec<f64> = row[3..23].iter().map(|v| v.parse().unwrap()).collect();
        let mut wanted = Vec::new();
        for field in [
            expected.q_des,
            expected.q,
            expected.dq_des,
            expected.dq,
            expected.tau,
        ] {
            wanted.extend_from_slice(&field[..4]);
        }
        assert_eq!(values, wanted, "seq {seq}");
        assert_eq!(row[23].parse::<u64>().unwrap(), expected.state_seq);
        assert_eq!(row[24].parse::<u64>().unwrap(), expected.stamp_ns);
    }
    // `exoteach plot` draws it: a chart per joint, and the hand's path for the configured robot.
    let plotted = Command::new(env!("CARGO_BIN_EXE_exoteach"))
        .arg("plot")
        .arg(&out)
        .arg("--config")
        .arg(&instance.config)
        .output()
        .unwrap();
    assert!(
        plotted.status.success(),
        "{}",
        String::from_utf8_lossy(&plotted.stderr)
    );
    let joints_svg = std::fs::read_to_string(instance.dir.join("tracking-joints.svg")).unwrap();
    let doc = roxmltree::Document::parse(&joints_svg).expect("well-formed SVG");
    let texts: Vec<&str> = doc.descendants().filter_map(|n| n.text()).collect();
    for joint in [
        "shoulder_flexion",
        "shoulder_abduction",
        "shoulder_rotation",
        "elbow_flexion",
    ] {
        assert!(texts.contains(&joint), "no chart titled {joint}");
    }
    let lines = doc
        .descendants()
        .filter(|n| n.has_tag_name("polyline"))
        .count();
    assert_eq!(lines, 8, "q* and q for each of 4 joints");
    let hand_svg = std::fs::read_to_string(instance.dir.join("tracking-hand.svg")).unwrap();
    assert!(roxmltree::Document::parse(&hand_svg).is_ok());
    assert!(hand_svg.contains("hand path"), "{hand_svg}");

    // No temporary file is left beside the recording.
    let left: Vec<_> = std::fs::read_dir(&instance.dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".partial"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn record_without_a_daemon_says_so_and_fails() {
    let instance = Instance::new("nodaemon");
    let out = Command::new(env!("CARGO_BIN_EXE_exoteach"))
        .args(["record", "--config"])
        .arg(&instance.config)
        .arg("--seconds")
        .arg("1")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("no exoteachd runs instance") && stderr.contains("tracking service"),
        "{stderr}"
    );
}

#[test]
fn a_duration_beyond_the_clock_is_refused_before_anything_is_opened() {
    let instance = Instance::new("toolong");
    let out_file = instance.dir.join("never.csv");
    for seconds in ["1e300", "inf", "0", "-0.5"] {
        let out = Command::new(env!("CARGO_BIN_EXE_exoteach"))
            .args(["record", "--config"])
            .arg(&instance.config)
            .arg(format!("--seconds={seconds}"))
            .arg("--out")
            .arg(&out_file)
            .output()
            .unwrap();
        assert!(!out.status.success(), "{seconds}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            stderr.contains(&format!("--seconds {:?}", seconds.parse::<f64>().unwrap()))
                && stderr.contains("at most 1e9"),
            "{seconds}: {stderr}"
        );
    }
    let left: Vec<_> = std::fs::read_dir(&instance.dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with("never"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

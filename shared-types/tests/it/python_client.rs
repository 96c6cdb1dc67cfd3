//! The Python client (`python/exoteach_client`, on PyPI's iceoryx2 bindings) against this crate's
//! Rust ipc ports, with this test standing in for the daemon: the client opens services a Rust
//! node created (type names, sizes and alignments agree across languages), its control requests
//! and answers decode on both sides, its CSV upload arrives as exactly the chunks
//! `DemoChunk::split` makes of the same file (checked with `UploadTracker`, the daemon's rules),
//! and it reads status and tracking samples with their values. The real daemon's version of this
//! runs in the workspace's system tests.
//!
//! Without `python3` or its `iceoryx2` package the test says why and skips, except under CI
//! (`CI` set), where it fails: CI installs them from tests/python/requirements.txt.

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use shared_types::codes::{Mode, ResponseCode};
use shared_types::demo::UploadTracker;
use shared_types::ipc::{Ipc, IpcSettings, remove_instance_files};
use shared_types::text::{skill_name, write_text_truncated};
use shared_types::time::monotonic_ns;
use shared_types::*;

use exoteach_test_support::python::{python_path, python_ready};

const SESSION: &str = r#"
import sys
from exoteach_client import Client, Refused, TrackingGaps
instance, root, csv = sys.argv[1:4]
with Client(instance, root, timeout=10.0) as daemon:
    s = daemon.status()
    print("status", s.mode, s.ready, s.clock, s.joints, s.skill_count, s.active_skill)
    print("upload", daemon.upload_csv("reach", csv))
    print("hold", daemon.hold())
    try:
        daemon.play("nope", speed=2.0, follow=True, assist=0.25)
        print("play accepted")
    except Refused as e:
        print("refused", e.reason)
    print("skills", [(k.name, k.demos, k.trained, k.duration_s) for k in daemon.skills()])
    gaps = TrackingGaps()
    values = []
    for m in daemon.tracking(count=300):
        gaps.see(m.seq)
        values.append(m.q[1] - m.seq)
    print("tracking", gaps.received, gaps.missing, max(abs(v) for v in values))
"#;

fn csv_text() -> String {
    let mut text = String::from("t,shoulder_flexion,elbow_flexion\n");
    for i in 0..300 {
        let t = i as f64 * 0.005;
        // Written with few digits, as a person's file would be; parsing must round the same.
        text.push_str(&format!(
            "{t:.3},{:.7},{:e}\n",
            (t * 1.3).sin(),
            0.1 + 1e-17 * i as f64
        ));
    }
    text
}

/// The CSV's values as Rust reads them (`str::parse::<f64>`, as the daemon's reader does).
fn parse(text: &str) -> (Vec<f64>, Vec<Vec<f64>>) {
    let mut t = Vec::new();
    let mut q = Vec::new();
    for line in text.lines().skip(1) {
        let v: Vec<f64> = line.split(',').map(|f| f.trim().parse().unwrap()).collect();
        t.push(v[0]);
        q.push(v[1..].to_vec());
    }
    (t, q)
}

#[test]
fn the_python_client_talks_to_rust_ports() {
    if !python_ready(&["iceoryx2", "exoteach_client"]) {
        return;
    }
    let instance = format!("pyclient_{}", std::process::id());
    let dir = std::env::temp_dir().join(format!("exoteach-test-{instance}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let settings = IpcSettings::new(&instance, dir.join("iox2")).unwrap();
    let csv = dir.join("reach.csv");
    std::fs::write(&csv, csv_text()).unwrap();

    let result = std::panic::catch_unwind(|| serve_one_session(&settings, &csv));
    let _ = remove_instance_files(&settings);
    let _ = std::fs::remove_dir_all(&dir);
    if let Err(panic) = result {
        std::panic::resume_unwind(panic);
    }
}

fn serve_one_session(settings: &IpcSettings, csv: &std::path::Path) {
    let ipc = Ipc::new(settings, "standin-daemon").unwrap();
    let control = ipc.create_control().unwrap().server().unwrap();
    let demos = ipc.create_demos().unwrap().server().unwrap();
    let status_pub = ipc.create_status().unwrap().publisher().unwrap();
    let tracking_pub = ipc.create_tracking().unwrap().publisher().unwrap();

    let mut child = Command::new("python3")
        .args(["-c", SESSION, settings.instance()])
        .arg(settings.root_path())
        .arg(csv)
        .env("PYTHONPATH", python_path())
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();

    let mut mode = Mode::Idle;
    let mut chunks: Vec<DemoChunk> = Vec::new();
    let mut tracker: Option<UploadTracker> = None;
    let mut tracking_seq = 0u64;
    let mut last_status = Instant::now() - Duration::from_secs(1);
    let deadline = Instant::now() + Duration::from_secs(60);
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        assert!(Instant::now() < deadline, "the Python session did not end");
        if last_status.elapsed() > Duration::from_millis(5) {
            let mut s = DaemonStatus {
                seq: tracking_seq,
                stamp_ns: monotonic_ns(),
                mode: mode.as_u32(),
                count: 2,
                ready: 1,
                clock: Clock::Lockstep.as_u32(),
                skill_count: 1,
                ..DaemonStatus::default()
            };
            s.active_skill = skill_name("reach", "active_skill").unwrap();
            status_pub.send(&s).unwrap();
            last_status = Instant::now();
        }
        while let Some(active) = control.receive().unwrap() {
            let request = active.request().expect("the client's request is valid");
            let decoded = request.decode().unwrap();
            if decoded == Request::Hold {
                mode = Mode::Hold;
            }
            let answer = |code: ResponseCode, reason: &str| {
                ControlResponse::new(1, monotonic_ns(), request.seq, code, mode, reason)
            };
            let response = match decoded {
                Request::Hold => answer(ResponseCode::Ok, ""),
                Request::Play { skill, options } => {
                    assert_eq!(
                        (skill, options),
                        ("nope", PlayOptions::following(2.0, 0.25))
                    );
                    answer(ResponseCode::NotFound, "no skill \"nope\"")
                }
                Request::SkillInfo { index: 0 } => {
                    let mut r = answer(ResponseCode::Ok, "");
                    r.skill = skill_name("reach", "skill").unwrap();
                    r.skill_demos = 1;
                    r.skill_trained = 1;
                    r.skill_count = 1;
                    r.value = 1.25;
                    r
                }
                Request::SkillInfo { .. } => answer(ResponseCode::NotFound, "no such index"),
                other => panic!("unexpected request {other:?}"),
            };
            active.respond(&response).unwrap();
        }
        while let Some(active) = demos.receive().unwrap() {
            let chunk = active.request().expect("the client's chunk is valid");
            let accepted = match &mut tracker {
                None => UploadTracker::start(&chunk).map(|(t, done)| {
                    tracker = Some(t);
                    done
                }),
                Some(t) => t.accept(&chunk),
            };
            let done = accepted.expect("the daemon's upload rules accept the Python chunks");
            chunks.push(chunk);
            let received = tracker.as_ref().map_or(0, UploadTracker::received);
            let reason = if done { "stored demos/reach/0.csv" } else { "" };
            let mut ack = DemoAck::new(&chunk, ResponseCode::Ok, received, reason);
            ack.reason = write_text_truncated(reason);
            active.respond(&ack).unwrap();
        }
        // Tracking: a burst of 20 per millisecond or so (the client drains every 2 ms).
        for _ in 0..20 {
            let mut s = TrackingSample {
                seq: tracking_seq,
                stamp_ns: monotonic_ns(),
                count: 2,
                mode: mode.as_u32(),
                ..TrackingSample::default()
            };
            s.q[1] = tracking_seq as f64;
            tracking_pub.send(&s).unwrap();
            tracking_seq += 1;
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    let mut stdout = String::new();
    let mut stderr = String::new();
    child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut stdout)
        .unwrap();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    assert!(status.success(), "python: {status}\n{stdout}\n{stderr}");
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines[0], "status idle True lockstep 2 1 reach", "{stdout}");
    assert_eq!(lines[1], "upload stored demos/reach/0.csv");
    assert_eq!(lines[2], "hold hold");
    assert_eq!(lines[3], "refused no skill \"nope\"");
    assert_eq!(lines[4], "skills [('reach', 1, True, 1.25)]");
    let tracking: Vec<&str> = lines[5].split(' ').collect();
    assert_eq!(&tracking[..2], &["tracking", "300"], "{stdout}");
    assert_eq!(tracking[3], "0.0", "every sample's value arrived with it");

    // The upload is exactly what DemoChunk::split makes of the same file.
    let (t, q) = parse(&csv_text());
    let rows: Vec<&[f64]> = q.iter().map(Vec::as_slice).collect();
    let mut expected = DemoChunk::split(
        chunks[0].upload_id,
        "reach",
        &["shoulder_flexion", "elbow_flexion"],
        &t,
        &rows,
    )
    .unwrap();
    assert_eq!(chunks.len(), expected.len());
    for (i, (got, want)) in chunks.iter().zip(expected.iter_mut()).enumerate() {
        want.seq = got.seq;
        want.stamp_ns = got.stamp_ns;
        assert_eq!(got.seq, i as u64);
        assert!(got == want, "chunk {i} differs from DemoChunk::split");
    }
    assert_eq!(chunks.last().unwrap().last, 1);
}

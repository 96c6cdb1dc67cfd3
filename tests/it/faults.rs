//! Faults with real processes, in lockstep: the plant killed during playback, bad uploads, a
//! flooding client, SIGTERM, and a restarted daemon that still has its skills; in realtime: a plant
//! whose clock runs ahead cannot hide from the watchdog.

use std::time::{Duration, Instant};

use exoteach_system_tests::{EXO4_JOINTS, Q0, System, rms_error_deg};
use shared_types::ipc::Ipc;
use shared_types::time::monotonic_ns;
use shared_types::{
    ControlRequest, DemoAck, DemoChunk, JointState, MAX_JOINTS, Mode, Request, ResponseCode,
};

/// A daemon with the trained skill `reach` (3 demonstrations).
fn trained(name: &str) -> System {
    let mut system = System::new(name);
    system.start_daemon();
    system.train_reach();
    system
}

#[test]
fn killing_the_plant_during_playback_faults_within_cycles_and_reset_recovers() {
    let mut system = trained("kill-plant");
    let tracking = system.tracking();
    system.start_plant();
    system.cli_ok(&["play", "reach"]);
    // Let it play a while, then kill the plant mid-motion.
    let before = tracking.collect(Duration::from_secs(60), |s| {
        s.mode == Mode::Play.as_u32() && s.sim_time_ns > 1_200_000_000
    });
    system.kill_plant();
    let after = tracking.collect(Duration::from_secs(10), |s| s.mode == Mode::Fault.as_u32());
    // The last cycle played on a state from the plant (the kill lands a few cycles after
    // `before` ends: lockstep keeps running meanwhile), then the fault.
    let last_play = before
        .iter()
        .chain(&after)
        .rfind(|s| s.mode == Mode::Play.as_u32())
        .expect("samples")
        .seq;
    let fault = after.last().expect("fault sample");
    // The cycles after the plant's last state: at most the ones it had already answered, plus
    // the one that timed out.
    assert!(
        fault.seq <= last_play + 3,
        "fault at cycle {} after the last play cycle {last_play}",
        fault.seq
    );
    let status = system.status();
    assert_eq!(status["mode"], "fault", "{status}");
    assert_eq!(status["fault_rule"], "state_timeout", "{status}");
    let reason = status["fault"].as_str().expect("a reason");
    assert!(reason.contains("watchdog"), "{reason}");
    assert!(system.daemon_alive());
    // Zero torque on the stale state the fault is raised on (nothing pushes the arm).
    assert!(
        fault.tau[..4]
            .iter()
            .zip(&fault.dq[..4])
            .all(|(t, v)| t * v <= 0.0)
    );
    // Motion requests are refused with the reason; reset is the way out.
    let refused = system.cli(&["hold"]);
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("fault"));
    system.start_plant();
    system.cli_ok(&["reset"]);
    system.wait_mode("idle", Duration::from_secs(5));
    system.cli_ok(&["hold"]);
    let status = system.wait_mode("hold", Duration::from_secs(5));
    assert_eq!(status["fault"], serde_json::Value::Null);
    let cycles = status["cycles"].as_u64().expect("cycles");
    let later = {
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            let c = system.status()["cycles"].as_u64().expect("cycles");
            if c > cycles + 100 || Instant::now() > deadline {
                break c;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    };
    assert!(
        later > cycles + 100,
        "the loop runs again with the new plant"
    );
}

/// Sends raw chunks to the daemon's `demos` service and returns the acks (stops at a refusal).
fn send_chunks(system: &System, chunks: &[DemoChunk]) -> Vec<DemoAck> {
    let ipc = Ipc::new(&system.settings, "test-uploader").expect("node");
    let client = ipc
        .open_demos()
        .and_then(|s| s.client())
        .expect("demos client");
    let mut acks = Vec::new();
    for chunk in chunks {
        let pending = client.send(chunk).expect("send");
        let deadline = Instant::now() + Duration::from_secs(5);
        let ack = loop {
            if let Some(ack) = pending.receive().expect("receive") {
                break ack.expect("valid ack");
            }
            assert!(Instant::now() < deadline, "no ack");
            std::thread::sleep(Duration::from_micros(200));
        };
        let refused = ack.code != ResponseCode::Ok.as_u32();
        acks.push(ack);
        if refused {
            break;
        }
    }
    acks
}

fn reach_chunks(id: u64, joints: &[&str], samples: usize) -> Vec<DemoChunk> {
    let t: Vec<f64> = (0..samples).map(|k| k as f64 * 0.005).collect();
    let rows: Vec<Vec<f64>> = t
        .iter()
        .map(|&t| {
            (0..joints.len())
                .map(|i| 0.3 + 0.2 * (t + i as f64).sin())
                .collect()
        })
        .collect();
    let refs: Vec<&[f64]> = rows.iter().map(Vec::as_slice).collect();
    DemoChunk::split(id, "reach", joints, &t, &refs).expect("split")
}

fn refusal(ack: &DemoAck) -> (ResponseCode, String) {
    (
        ResponseCode::try_from(ack.code).expect("code"),
        ack.reason_text().expect("reason").to_owned(),
    )
}

#[test]
fn bad_uploads_are_refused_with_reasons_and_change_nothing() {
    let system = trained("bad-uploads");
    let skills_before = system.cli_ok(&["skills"]);
    let demos_dir = system.dir.join("data/demos/reach");
    let files_before = std::fs::read_dir(&demos_dir).expect("demos").count();

    // NaN in a sample.
    let mut nan = reach_chunks(1, &EXO4_JOINTS, 50);
    nan[0].q[10][2] = f64::NAN;
    let (code, reason) = refusal(send_chunks(&system, &nan).last().expect("ack"));
    assert_eq!(code, ResponseCode::InvalidRequest);
    assert!(reason.contains("not finite"), "{reason}");

    // Joint names that are not the robot's.
    let wrong = [
        "shoulder_flexion",
        "shoulder_abduction",
        "wrist",
        "elbow_flexion",
    ];
    let (code, reason) = refusal(&send_chunks(&system, &reach_chunks(2, &wrong, 50))[0]);
    assert_eq!(code, ResponseCode::Refused);
    assert!(reason.contains("not the robot's"), "{reason}");

    // Time running backwards (across chunks: the second chunk starts before the first ended).
    let mut backwards = reach_chunks(3, &EXO4_JOINTS, 300);
    for s in 0..backwards[1].n_samples as usize {
        backwards[1].t[s] -= 1.0;
    }
    let acks = send_chunks(&system, &backwards);
    let (code, reason) = refusal(acks.last().expect("ack"));
    assert_ne!(code, ResponseCode::Ok);
    assert!(reason.contains("increase"), "{reason}");

    // Too many joints: more than the robot has, and more than a message can carry.
    let five = ["a", "b", "c", "d", "e"];
    let (code, reason) = refusal(&send_chunks(&system, &reach_chunks(4, &five, 50))[0]);
    assert_eq!(code, ResponseCode::Refused, "{reason}");
    let mut nine = reach_chunks(5, &EXO4_JOINTS, 50);
    nine[0].count = MAX_JOINTS as u32 + 1;
    let (code, reason) = refusal(&send_chunks(&system, &nine)[0]);
    assert_eq!(code, ResponseCode::InvalidRequest);
    assert!(reason.contains("count"), "{reason}");

    // A missing last chunk: every chunk but the last is accepted, nothing becomes visible.
    let parts = reach_chunks(6, &EXO4_JOINTS, 400);
    let acks = send_chunks(&system, &parts[..parts.len() - 1]);
    assert!(acks.iter().all(|a| a.code == ResponseCode::Ok.as_u32()));

    assert_eq!(system.cli_ok(&["skills"]), skills_before);
    assert_eq!(
        std::fs::read_dir(&demos_dir).expect("demos").count(),
        files_before
    );
    // Refused requests exit non-zero with the daemon's reason.
    let output = system.cli(&["play", "nosuch"]);
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("no skill \"nosuch\""));
    let single = system.write_demos().remove(0);
    system.cli_ok(&["upload", "single", &single.display().to_string()]);
    let output = system.cli(&["train-skill", "single"]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("training single failed") && stderr.contains("at least 2"),
        "{stderr}"
    );
    // The client refuses a bad file itself, naming the file and line.
    let bad = system.dir.join("bad.csv");
    std::fs::write(
        &bad,
        format!("t,{}\n0,0,0,0,0\n0.1,0,nan,0,0\n", EXO4_JOINTS.join(",")),
    )
    .expect("write");
    let output = system.cli(&["upload", "reach", &bad.display().to_string()]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("bad.csv"), "{stderr}");
}

#[test]
fn a_flooding_client_does_not_stall_the_loop() {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

    let mut system = trained("flood");
    let tracking = system.tracking();
    system.start_plant();
    let settings = system.settings.clone();
    let stop = Arc::new(AtomicBool::new(false));
    let sent = Arc::new(AtomicU64::new(0));
    let flooder = {
        let (stop, sent) = (Arc::clone(&stop), Arc::clone(&sent));
        std::thread::spawn(move || {
            let ipc = Ipc::new(&settings, "test-flood").expect("node");
            let client = ipc.open_control().and_then(|s| s.client()).expect("client");
            let mut pending = Vec::new();
            while !stop.load(Ordering::Relaxed) {
                let n = sent.load(Ordering::Relaxed);
                let request = ControlRequest::encode(n, 0, &Request::SkillInfo { index: 0 })
                    .expect("request");
                if let Ok(p) = client.send(&request) {
                    pending.push(p);
                    sent.fetch_add(1, Ordering::Relaxed);
                }
                if pending.len() >= 4 {
                    pending.remove(0);
                }
                // As fast as it can, but leaving the CPU to whoever else is runnable.
                std::thread::yield_now();
            }
        })
    };
    // The flood is on before the playback starts, whatever the machine's speed.
    let deadline = Instant::now() + Duration::from_secs(60);
    while sent.load(Ordering::Relaxed) < 1000 {
        assert!(
            Instant::now() < deadline,
            "the flooder could not send 1000 requests"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    let before = sent.load(Ordering::Relaxed);
    system.cli_ok(&["play", "reach"]);
    let mut seen_play = false;
    let samples = tracking.collect(Duration::from_secs(120), |s| {
        seen_play |= s.mode == Mode::Play.as_u32();
        seen_play && s.mode == Mode::Hold.as_u32()
    });
    let during = sent.load(Ordering::Relaxed) - before;
    stop.store(true, Ordering::Relaxed);
    flooder.join().expect("flooder");
    assert!(during > 0, "the flood went on during the playback");
    let play: Vec<_> = samples
        .iter()
        .filter(|s| s.mode == Mode::Play.as_u32())
        .copied()
        .collect();
    let rms = rms_error_deg(&play);
    assert!(rms.iter().all(|e| *e < 0.5), "{rms:?}");
    let status = system.status();
    assert_eq!(status["fault"], serde_json::Value::Null, "{status}");
}

#[test]
fn sigterm_exits_zero_and_a_restarted_daemon_has_its_skills() {
    let mut system = trained("restart");
    system.start_plant();
    system.cli_ok(&["hold"]);
    system.wait_mode("hold", Duration::from_secs(5));
    let skills = system.cli_ok(&["skills"]);
    // A second daemon on the same instance refuses to start, saying why.
    let mut second = std::process::Command::new(exoteach_system_tests::binary("exoteachd"))
        .arg("--config")
        .arg(&system.config)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    let deadline = Instant::now() + Duration::from_secs(10);
    let code = loop {
        if let Some(status) = second.try_wait().expect("wait") {
            break status.code();
        }
        if Instant::now() > deadline {
            let _ = second.kill();
            let _ = second.wait();
            panic!("a second exoteachd kept running");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut second.stderr.take().expect("stderr"), &mut stderr)
        .expect("read");
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("another exoteachd"), "{stderr}");
    assert_eq!(
        system.cli_ok(&["skills"]),
        skills,
        "the first daemon is unharmed"
    );
    assert_eq!(
        system.signal_daemon(libc::SIGTERM),
        Some(0),
        "{}",
        system.logs()
    );
    // With no daemon, a request times out with a clear message.
    let output = system.cli(&["status", "--timeout-ms", "300"]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("no exoteachd"), "{stderr}");
    system.kill_plant();
    // A corrupt skill file found at start is reported by name and moved aside, not loaded.
    let broken = system.dir.join("data/skills/broken.toml");
    std::fs::write(&broken, "this is not a skill").expect("write");
    system.start_daemon();
    assert_eq!(system.cli_ok(&["skills"]), skills);
    assert!(!broken.exists(), "moved aside");
    let logs = system.logs();
    assert!(
        logs.contains("broken.toml") && logs.contains("corrupt"),
        "{logs}"
    );
    let aside = std::fs::read_dir(system.dir.join("data/corrupt")).expect("corrupt folder");
    assert_eq!(aside.count(), 1);
    assert!(skills.contains("reach  demos 3  trained"), "{skills}");
    assert_eq!(
        system.signal_daemon(libc::SIGINT),
        Some(0),
        "{}",
        system.logs()
    );
}

#[test]
fn a_state_stamped_in_the_future_cannot_keep_the_realtime_watchdog_quiet() {
    let mut system = System::with_clock("future-stamp", "realtime");
    system.start_daemon();
    // A plant whose clock runs an hour ahead publishes for a while, then falls silent.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let plant = {
        let (settings, stop) = (system.settings.clone(), stop.clone());
        std::thread::spawn(move || {
            let ipc = Ipc::new(&settings, "test-fast-clock-plant").expect("node");
            let states = ipc
                .open_plant_state()
                .and_then(|s| s.publisher())
                .expect("state publisher");
            let mut state = JointState {
                count: 4,
                ..JointState::default()
            };
            state.q[..4].copy_from_slice(&Q0);
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                state.seq += 1;
                state.sim_time_ns = state.seq * 1_000_000;
                state.stamp_ns = monotonic_ns() + 3_600_000_000_000;
                states.send(&state).expect("send");
                std::thread::sleep(Duration::from_millis(1));
            }
        })
    };
    system.wait_ready(Duration::from_secs(10));
    system.cli_ok(&["hold"]);
    system.wait_mode("hold", Duration::from_secs(10));
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    plant.join().expect("the plant thread");
    // The watchdog (1.5 s in the tests' configuration) counts from the arrival of the last state.
    let status = system.wait_mode("fault", Duration::from_secs(20));
    assert_eq!(status["fault_rule"], "state_timeout", "{status}");
}

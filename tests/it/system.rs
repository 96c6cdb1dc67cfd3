//! The daemon and the plant as separate processes in lockstep: upload demonstrations, train, play;
//! tracking within half a degree RMS; the same run twice gives bit-identical tracking logs.

use std::time::Duration;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use exoteach_system_tests::{System, configure, rms_error_deg};
use shared_types::ipc::{Ipc, IpcSettings, instance_files};
use shared_types::{InteractionTorque, Mode, TrackingSample};

/// A hand in the lockstep loop (the plant waits for its torque at every step): zero torque for
/// every state once `released`, until `done`; holding it back holds the simulation at state 0.
fn hand(
    settings: IpcSettings,
    released: Arc<AtomicBool>,
    done: Arc<AtomicBool>,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let ipc = Ipc::new(&settings, "test-hand").expect("node");
        let states = ipc
            .open_plant_state()
            .and_then(|s| s.subscriber())
            .expect("state subscriber");
        let torques = ipc
            .open_plant_interaction()
            .and_then(|s| s.publisher())
            .expect("interaction publisher");
        let mut waiting = Vec::new();
        while !done.load(Ordering::Relaxed) {
            while let Some(state) = states.receive().expect("receive") {
                waiting.push(state.expect("valid state").seq);
            }
            if released.load(Ordering::Relaxed) {
                for seq in waiting.drain(..) {
                    let zero = InteractionTorque {
                        seq,
                        state_seq: seq,
                        count: 4,
                        ..InteractionTorque::default()
                    };
                    torques.send(&zero).expect("send");
                }
            }
            std::thread::yield_now();
        }
    })
}

/// One whole run: upload, train, play, until the loop holds the skill's end. Returns the
/// samples. Play is requested while a hand in the loop holds the simulation at the plant's first
/// state (motion needs a fresh state), so that every run plays from state 1.
fn reach_run(name: &str) -> Vec<TrackingSample> {
    let mut system = System::new(name);
    configure(
        &system.plant_config,
        &["wait_for_interaction"],
        toml::Value::Boolean(true),
    );
    // The loop waits at state 0 until the play request is in: longer than that takes.
    configure(
        &system.config,
        &["lockstep_timeout_ms"],
        toml::Value::Float(60_000.0),
    );
    system.start_daemon();
    let demos = system.write_demos();
    let mut args = vec!["upload", "reach"];
    let paths: Vec<String> = demos.iter().map(|p| p.display().to_string()).collect();
    args.extend(paths.iter().map(String::as_str));
    let uploaded = system.cli_ok(&args);
    assert_eq!(
        uploaded.matches("stored as demonstration").count(),
        3,
        "{uploaded}"
    );
    let trained = system.cli_ok(&["train-skill", "reach"]);
    assert!(trained.contains("trained"), "{trained}");
    let skills = system.cli_ok(&["skills"]);
    assert!(skills.contains("reach  demos 3  trained"), "{skills}");

    let tracking = system.tracking();
    let (released, done) = (
        Arc::new(AtomicBool::new(false)),
        Arc::new(AtomicBool::new(false)),
    );
    let hand = hand(system.settings.clone(), released.clone(), done.clone());
    system.start_plant();
    let played = system.cli_ok(&["play", "reach"]);
    assert!(played.contains("mode play"), "{played}");
    released.store(true, Ordering::Relaxed);
    let mut seen_play = false;
    let samples = tracking.collect(Duration::from_secs(120), |s| {
        seen_play |= s.mode == Mode::Play.as_u32();
        (seen_play && s.mode == Mode::Hold.as_u32()) || s.mode == Mode::Fault.as_u32()
    });
    let status = system.status();
    assert_ne!(status["mode"], "fault", "{status}\n{}", system.logs());
    assert_eq!(status["mode"], "hold", "{status}");
    assert_eq!(status["fault"], serde_json::Value::Null);
    // Every command of the playback reached the plant's service.
    assert_eq!(status["command_failures"], 0, "{status}");
    // SIGTERM: the daemon's last command is zero torque, it exits 0, and once the plant has
    // stopped too nothing of the instance is left in shared memory or under its root.
    let last_state = {
        let ipc = Ipc::new(&system.settings, "test-state-watch").expect("node");
        let states = ipc
            .open_plant_state()
            .and_then(|s| s.subscriber())
            .expect("state subscriber");
        let code = system.signal_daemon(libc::SIGTERM);
        assert_eq!(code, Some(0), "{}", system.logs());
        std::thread::sleep(Duration::from_millis(200));
        let mut last = None;
        while let Some(state) = states.receive().expect("receive") {
            last = Some(state.expect("valid state"));
        }
        last
    };
    done.store(true, Ordering::Relaxed);
    hand.join().expect("the hand");
    let last = last_state.expect("the plant stepped after the daemon's last command");
    assert!(last.tau_applied[..4].iter().all(|&t| t == 0.0), "{last:?}");
    let code = system.signal_plant(libc::SIGTERM);
    assert_eq!(code, Some(0), "{}", system.logs());
    drop(tracking);
    // (iceoryx2 keeps one management segment per instance until its files are removed.)
    let left: Vec<_> = instance_files(&system.settings)
        .into_iter()
        .filter(|f| !f.to_string_lossy().ends_with("global_mgmt"))
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
    samples
}

#[test]
fn lockstep_reach_tracks_within_half_a_degree_and_repeats_bit_for_bit() {
    let first = reach_run("reach-a");
    let play: Vec<TrackingSample> = first
        .iter()
        .filter(|s| s.mode == Mode::Play.as_u32())
        .copied()
        .collect();
    // Approach (>= 0.5 s) plus the skill (about 2.4 s) at 1 kHz.
    assert!(play.len() > 2500, "{} play cycles", play.len());
    assert_eq!(first[0].seq, 0, "the run starts at the plant's first state");
    let rms = rms_error_deg(&play);
    eprintln!(
        "play cycles {}, RMS tracking error per joint (deg) {rms:?}",
        play.len()
    );
    for (joint, e) in rms.iter().enumerate() {
        assert!(
            *e < 0.5,
            "joint {joint}: RMS tracking error {e:.3} deg ({rms:?})"
        );
    }
    // The trajectory really moves: the shoulder travels most of the 0.9 rad reach.
    let peak = play.iter().map(|s| s.q[0]).fold(f64::MIN, f64::max);
    assert!(peak > 0.7, "peak shoulder flexion {peak}");
    // No wall clock in a lockstep cycle: stamps are the simulated time.
    assert!(first.iter().all(|s| s.stamp_ns == s.sim_time_ns));

    let second = reach_run("reach-b");
    assert_eq!(first.len(), second.len(), "both runs end at the same cycle");
    for (a, b) in first.iter().zip(&second) {
        // TrackingSample is plain data: equal fields, bit for bit (f64 == would let -0.0 pass).
        let bits = |s: &TrackingSample| {
            let mut v = vec![
                s.seq,
                s.stamp_ns,
                s.sim_time_ns,
                s.state_seq,
                u64::from(s.mode),
            ];
            for array in [&s.q_des, &s.dq_des, &s.q, &s.dq, &s.tau] {
                v.extend(array.iter().map(|x| x.to_bits()));
            }
            v
        };
        assert_eq!(bits(a), bits(b), "cycle {} differs", a.seq);
    }
}

#[test]
fn teach_records_what_the_teacher_does_under_gravity_compensation() {
    use shared_types::InteractionTorque;

    let mut system = System::new("teach");
    system.start_daemon();
    system.start_plant();
    system.cli_ok(&["hold"]);
    system.wait_mode("hold", Duration::from_secs(10));
    let taught = system.cli_ok(&["teach", "lift"]);
    assert!(taught.contains("mode teach"), "{taught}");
    // The teacher lifts the arm: a gentle shoulder-flexion torque through the plant's interaction
    // port, until the tracking stream shows 0.05 rad of lift; then lets go.
    {
        let tracking = system.tracking();
        let ipc = Ipc::new(&system.settings, "test-teacher").expect("node");
        let hand = ipc
            .open_plant_interaction()
            .and_then(|s| s.publisher())
            .expect("interaction publisher");
        let push = |seq: u64, tau: f64| InteractionTorque {
            seq,
            stamp_ns: 0,
            state_seq: 0,
            count: 4,
            pad0: 0,
            tau: [tau, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        };
        let mut seq = 0;
        let mut start = None;
        tracking.collect(Duration::from_secs(30), |s| {
            let q0 = *start.get_or_insert(s.q[0]);
            seq += 1;
            let lifted = s.q[0] - q0 > 0.05;
            hand.send(&push(seq, if lifted { 0.0 } else { 1.5 }))
                .expect("send");
            lifted
        });
        hand.send(&push(seq + 1, 0.0)).expect("send");
    }
    let stopped = system.cli_ok(&["teach", "--stop"]);
    assert!(
        stopped.contains("stored demonstration 1 of \"lift\""),
        "{stopped}"
    );
    let skills = system.cli_ok(&["skills"]);
    assert!(skills.contains("lift  demos 1  not trained"), "{skills}");
    let csv = std::fs::read_to_string(system.dir.join("data/demos/lift/1.csv")).expect("demo file");
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("t,shoulder_flexion,shoulder_abduction,shoulder_rotation,elbow_flexion")
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect();
    assert!(rows.len() > 100, "{} samples", rows.len());
    // One sample per control cycle (1 kHz of simulated time).
    assert!((rows[1][0] - rows[0][0] - 0.001).abs() < 1e-9);
    let lift = rows.iter().map(|r| r[1]).fold(f64::MIN, f64::max) - rows[0][1];
    assert!(lift > 0.04, "the recording shows the lift ({lift} rad)");
    assert_eq!(system.status()["mode"], "hold");
}

#[test]
fn exoteachd_tells_systemd_when_it_is_ready_and_when_it_stops() {
    use std::os::unix::net::UnixDatagram;
    let mut system = System::new("notify");
    let socket_path = system.dir.join("notify.sock");
    let socket = UnixDatagram::bind(&socket_path).expect("bind the notify socket");
    socket
        .set_read_timeout(Some(Duration::from_secs(20)))
        .expect("timeout");
    system.start_daemon_with_env(&[("NOTIFY_SOCKET", socket_path.as_os_str())]);
    let mut buf = [0u8; 256];
    let n = socket.recv(&mut buf).expect("READY=1 within 20 s");
    let ready = String::from_utf8_lossy(&buf[..n]).to_string();
    assert!(ready.lines().any(|l| l == "READY=1"), "{ready}");
    // It answers requests by then.
    assert_eq!(system.status()["mode"], "idle");
    assert_eq!(system.signal_daemon(libc::SIGTERM), Some(0));
    let n = socket.recv(&mut buf).expect("STOPPING=1 on SIGTERM");
    assert_eq!(String::from_utf8_lossy(&buf[..n]), "STOPPING=1");
}

//! A daemon killed with SIGKILL while the plant runs: the plant falls back to safe torque and
//! keeps running, and a new daemon on the same instance takes over the live plant (as systemd
//! restarting `exoteachd` on a robot would), in lockstep and in realtime. Nothing is left behind.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use exoteach_system_tests::{System, rms_error_deg};
use shared_types::Mode;
use shared_types::ipc::{Ipc, instance_files};

/// Waits until the daemon's loop has run `more` cycles beyond the current count.
fn wait_cycles(system: &System, more: u64) {
    let start = system.status()["cycles"].as_u64().expect("cycles");
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let now = system.status()["cycles"].as_u64().expect("cycles");
        if now >= start + more {
            return;
        }
        assert!(
            Instant::now() < deadline,
            "the loop ran {} of {more} cycles:\n{}",
            now - start,
            system.logs()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_daemon_killed_during_playback_restarts_on_the_live_plant_in_lockstep() {
    let mut system = System::new("restart-lockstep");
    system.start_daemon();
    system.train_reach();
    let tracking = system.tracking();
    system.start_plant();
    system.cli_ok(&["play", "reach"]);
    let before = tracking.collect(Duration::from_secs(60), |s| {
        s.mode == Mode::Play.as_u32() && s.sim_time_ns > 1_000_000_000
    });
    drop(tracking);
    let last = *before.last().expect("samples");
    assert_eq!(system.signal_daemon(libc::SIGKILL), None, "killed");

    // Lockstep: the plant waits for the command answering its last state. Simulated time stands
    // still, so no torque is integrated at all, however long the daemon stays away.
    let states = system.states();
    let waiting = *states
        .drain(Duration::from_secs(5))
        .last()
        .expect("the plant's last state (history)");
    assert!(waiting.sim_time_ns >= last.sim_time_ns, "{waiting:?}");
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        states.drain(Duration::ZERO).is_empty(),
        "a lockstep plant without daemon does not step"
    );
    assert!(
        system.plant_alive(),
        "the plant survives:\n{}",
        system.logs()
    );

    // A new daemon on the same instance starts (the stale resources of the killed one are
    // cleaned), loads its skills and steps the live plant from the state it waits in.
    system.start_daemon();
    assert!(
        system
            .cli_ok(&["skills"])
            .contains("reach  demos 3  trained"),
        "the skill survives"
    );
    let status = system.status();
    assert_eq!(status["mode"], "idle", "{status}");
    wait_cycles(&system, 100);
    let resumed = states.drain(Duration::from_secs(5));
    // The same plant goes on: its steps and simulated time continue (the state buffer keeps
    // only the newest, so the first ones after the restart may be overwritten).
    assert!(resumed.first().expect("the plant steps again").seq > waiting.seq);
    assert!(resumed.iter().all(|s| s.sim_time_ns == s.seq * 1_000_000));
    system.cli_ok(&["hold"]);
    system.wait_mode("hold", Duration::from_secs(5));

    // And it plays again, tracking as well as before the crash.
    let tracking = system.tracking();
    system.cli_ok(&["play", "reach"]);
    let mut seen_play = false;
    let samples = tracking.collect(Duration::from_secs(120), |s| {
        seen_play |= s.mode == Mode::Play.as_u32();
        seen_play && s.mode == Mode::Hold.as_u32()
    });
    let play: Vec<_> = samples
        .iter()
        .filter(|s| s.mode == Mode::Play.as_u32())
        .copied()
        .collect();
    assert!(play.len() > 1000, "{} play cycles", play.len());
    let rms = rms_error_deg(&play);
    assert!(rms.iter().all(|e| *e < 0.5), "{rms:?}");
    let status = system.status();
    assert_eq!(status["fault"], serde_json::Value::Null, "{status}");

    // Clean stops leave nothing: the killed daemon's files were cleaned by its successor, and
    // the last process of the instance removes iceoryx2's global segment.
    drop(tracking);
    drop(states);
    stop_cleanly(&mut system);
}

#[test]
fn a_killed_daemon_leaves_the_realtime_plant_at_zero_torque_and_a_new_one_takes_its_state() {
    let mut system = System::with_clock("restart-realtime", "realtime");
    system.start_daemon();
    system.start_plant();
    system.cli_ok(&["hold"]);
    system.wait_mode("hold", Duration::from_secs(10));
    let states = system.states();
    let holding = states.drain(Duration::from_secs(5));
    // Holding Q0 against gravity takes torque at the shoulder and the elbow.
    let held = holding.last().expect("states");
    assert!(
        held.tau_applied[..4].iter().any(|t| t.abs() > 0.1),
        "{held:?}"
    );
    assert_eq!(system.signal_daemon(libc::SIGKILL), None, "killed");
    let killed_at = states
        .drain(Duration::from_secs(5))
        .last()
        .expect("states")
        .seq;

    // The plant keeps running on its own clock; once the last command is older than its
    // command timeout (0.05 s) it applies exactly zero torque.
    std::thread::sleep(Duration::from_millis(300));
    let after = states.drain(Duration::from_secs(5));
    let newest = after.last().expect("states");
    assert!(
        newest.seq > killed_at + 100,
        "the plant keeps stepping: {} -> {}",
        killed_at,
        newest.seq
    );
    let timeout_steps = 50;
    let settled: Vec<_> = after
        .iter()
        .filter(|s| s.seq > killed_at + timeout_steps + 20)
        .collect();
    assert!(!settled.is_empty());
    assert!(
        settled.iter().all(|s| s.tau_applied[..4] == [0.0; 4]),
        "zero torque after the timeout"
    );
    assert!(system.plant_alive(), "{}", system.logs());

    // A new daemon starts on the running plant and takes its state. Under zero torque the arm
    // has dropped onto the elbow's stop, outside the soft limit: the daemon latches a
    // position-limit fault (damping only) instead of holding a posture it did not see reached.
    let commands = system.commands();
    system.start_daemon();
    let status = system.wait_mode("fault", Duration::from_secs(5));
    assert_eq!(status["fault_rule"], "position_limit", "{status}");
    assert_eq!(status["fault_joint"], 3, "the elbow: {status}");
    wait_cycles(&system, 200);
    let newest = *states.drain(Duration::from_secs(5)).last().expect("states");
    assert!(
        newest.q[3] < 0.02,
        "the elbow is below its soft limit: {newest:?}"
    );
    // Its commands reach the plant's command service again, answering the plant's states.
    let sent = commands.drain(Duration::from_secs(5));
    let last = sent.last().expect("commands from the new daemon");
    assert!(
        last.state_seq + 50 > newest.seq && last.state_seq <= newest.seq + 50,
        "command for state {} while the plant is at {}",
        last.state_seq,
        newest.seq
    );
    // The operator resets: the elbow is accepted where it is (it may not sink further), and
    // hold pulls it back inside its soft limit (exo4's default margin: 0.02 rad).
    system.cli_ok(&["reset"]);
    system.cli_ok(&["hold"]);
    wait_cycles(&system, 1500);
    let status = system.status();
    assert_eq!(status["mode"], "hold", "{status}");
    let newest = *states.drain(Duration::from_secs(5)).last().expect("states");
    assert!(
        newest.q[3] > 0.015,
        "hold brought the elbow back towards its soft limit: {newest:?}"
    );
    drop(commands);
    drop(states);
    stop_cleanly(&mut system);
}

#[test]
fn clients_and_nodes_leave_nothing_behind() {
    let system = System::new("leave-nothing");
    // iceoryx2 keeps one global segment per instance after its last node is dropped ...
    let node = Ipc::new(&system.settings, "test-node").expect("node");
    drop(node);
    let left = instance_files(&system.settings);
    assert!(
        left.len() == 1 && left[0].to_string_lossy().ends_with("global_mgmt"),
        "{left:?}"
    );
    // ... which closing the last node removes.
    Ipc::new(&system.settings, "test-node")
        .expect("node")
        .close();
    assert_eq!(instance_files(&system.settings), Vec::<PathBuf>::new());
    // A client run with no daemon says so and leaves nothing either.
    let output = system.cli(&["status", "--timeout-ms", "200"]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("no exoteachd"), "{stderr}");
    assert_eq!(instance_files(&system.settings), Vec::<PathBuf>::new());
}

/// SIGTERM to the plant and then the daemon: both exit 0 and leave no file of the instance.
fn stop_cleanly(system: &mut System) {
    assert_eq!(
        system.signal_plant(libc::SIGTERM),
        Some(0),
        "{}",
        system.logs()
    );
    assert_eq!(
        system.signal_daemon(libc::SIGTERM),
        Some(0),
        "{}",
        system.logs()
    );
    let left = instance_files(&system.settings);
    assert!(left.is_empty(), "left behind: {left:?}");
}

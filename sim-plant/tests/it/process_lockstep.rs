//! The plant process in lockstep, driven by this test in the daemon's role over iceoryx2, reproduces
//! the offline `exoteach-plant simulate` result bit for bit while it drops and counts invalid and
//! stale commands. Each test uses its own instance and root path and leaves nothing behind.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use crate::common::process::{DaemonSide, PLANT, Plant, Scratch};
use shared_types::ipc::{Ipc, StateSubscriber};
use shared_types::time::monotonic_ns;
use shared_types::{InteractionTorque, JointCommand, JointState};

const Q0: [f64; 4] = [0.0, 0.2, 0.0, 0.5];
const DT: f64 = 0.001;
const STEPS: u64 = 1000;

fn data(name: &str) -> PathBuf {
    crate::common::data_path(name)
}

/// The lockstep test configuration of exo4 plus the top-level keys `extra`.
fn config(scratch: &Scratch, extra: &str) -> PathBuf {
    scratch.write_config(
        &data("exo4.urdf"),
        &format!(
            "dt = {DT}\nintegrator = \"rk4\"\nfriction = \"full\"\ncommand_timeout = 0.05\n\
             q0 = {Q0:?}\n{extra}"
        ),
    )
}

/// The command torque of step k: a row every 0.1 s, rows at mid-step times (see `tau_csv`).
fn profile_row(m: u64) -> [f64; 4] {
    let m = m as f64;
    [
        6.0 * (m + 0.3).sin(),
        8.0 * (0.7 * m).cos(),
        2.0 * (m + 1.0).sin(),
        3.0 * (1.3 * m).cos(),
    ]
}

/// Row m >= 1 starts at t = 0.1 m + 0.0005 (between two steps), so step k (t = k dt) applies
/// row (k - 1) / 100 with no rounding question.
fn row_of_step(k: u64) -> u64 {
    k.saturating_sub(1) / 100
}

fn tau_csv(path: &Path) {
    let mut text =
        String::from("t,shoulder_flexion,shoulder_abduction,shoulder_rotation,elbow_flexion\n");
    for m in 0..=row_of_step(STEPS - 1) {
        let t = if m == 0 { 0.0 } else { 0.1 * m as f64 + 0.0005 };
        let r = profile_row(m);
        text.push_str(&format!(
            "{t:?},{:?},{:?},{:?},{:?}\n",
            r[0], r[1], r[2], r[3]
        ));
    }
    std::fs::write(path, text).unwrap();
}

fn spawn_plant(config: &Path) -> Plant {
    Plant::spawn(config, Some("lockstep"))
}

/// Waits for the state with seq `k` (earlier ones, e.g. a republished history, are skipped).
fn state(sub: &StateSubscriber, k: u64, plant: &mut Plant) -> JointState {
    let start = Instant::now();
    let mut spins = 0u32;
    loop {
        match sub.receive().unwrap() {
            Some(msg) => {
                let s = msg.expect("the plant publishes valid states");
                assert!(s.seq <= k, "state {} before state {k}", s.seq);
                if s.seq == k {
                    return s;
                }
            }
            None => {
                if let Some(status) = plant.0.try_wait().unwrap() {
                    let err = plant.stderr();
                    panic!("the plant exited ({status}) before state {k}: {err}");
                }
                assert!(start.elapsed() < Duration::from_secs(20), "no state {k}");
                spins += 1;
                if spins > 100 {
                    std::thread::sleep(Duration::from_micros(20));
                }
            }
        }
    }
}

fn command(state_seq: u64, tau: &[f64]) -> JointCommand {
    JointCommand::new(state_seq, monotonic_ns(), state_seq, tau).unwrap()
}

/// Stops the plant with SIGTERM and returns its report line.
fn stop(plant: Plant) -> String {
    plant.stop(libc::SIGTERM)
}

fn report_value(report: &str, key: &str) -> u64 {
    report
        .split_whitespace()
        .find_map(|kv| kv.strip_prefix(&format!("{key}=")))
        .unwrap_or_else(|| panic!("no {key} in {report}"))
        .parse()
        .unwrap()
}

/// Parses STATES.csv: one row per step, `t, q.., dq..`.
fn states_csv(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').skip(1).map(|v| v.parse().unwrap()).collect())
        .collect()
}

#[test]
fn lockstep_plant_reproduces_offline_simulate_bit_for_bit() {
    let scratch = Scratch::new("simulate");
    let daemon = DaemonSide::new(&scratch.settings);
    let (states, commands) = (&daemon.states, &daemon.commands);
    let mut plant = spawn_plant(&config(&scratch, "connect_timeout = 5.0\n"));

    let mut seen = Vec::new();
    let mut previous = [0.0; 4];
    let (mut invalid, mut stale) = (0, 0);
    for k in 0..=STEPS {
        let s = state(states, k, &mut plant);
        assert_eq!(s.count, 4);
        assert_eq!(s.sim_time_ns, k * 1_000_000);
        assert_eq!(
            s.tau_applied[..4],
            previous,
            "tau_applied is the command of the last step"
        );
        seen.push(s);
        if k == STEPS {
            break;
        }
        if k % 100 == 50 {
            // Dropped and counted, never applied: a NaN torque, a wrong joint count, a stale answer.
            let mut nan = command(k, &[1e3; 4]);
            nan.tau[2] = f64::NAN;
            commands.send(&nan).unwrap();
            commands.send(&command(k, &[1e3; 3])).unwrap();
            commands.send(&command(k - 1, &[1e3; 4])).unwrap();
            invalid += 2;
            stale += 1;
        }
        previous = profile_row(row_of_step(k));
        commands.send(&command(k, &previous)).unwrap();
    }
    let report = stop(plant);
    assert_eq!(report_value(&report, "steps"), STEPS, "{report}");
    assert_eq!(report_value(&report, "commands"), STEPS, "{report}");
    assert_eq!(
        report_value(&report, "invalid_commands"),
        invalid,
        "{report}"
    );
    assert_eq!(report_value(&report, "stale_commands"), stale, "{report}");
    assert_eq!(report_value(&report, "command_timeouts"), 0, "{report}");

    // The offline run of the same robot, options and torques.
    let tau = scratch.dir.join("tau.csv");
    let out = scratch.dir.join("states.csv");
    tau_csv(&tau);
    let q0 = Q0.map(|v| format!("{v:?}")).join(",");
    let status = Command::new(PLANT)
        .args(["simulate", "--urdf"])
        .arg(data("exo4.urdf"))
        .arg("--torques")
        .arg(&tau)
        .arg("--out")
        .arg(&out)
        .args([
            "--q0",
            &q0,
            "--dt",
            "0.001",
            "--integrator",
            "rk4",
            "--friction",
            "full",
            "--duration",
            "1.0",
        ])
        .status()
        .unwrap();
    assert!(status.success());
    let offline = states_csv(&out);
    assert_eq!(offline.len(), seen.len());
    let moved = (seen[STEPS as usize].q[0] - Q0[0]).abs();
    assert!(
        moved > 0.05,
        "the profile must move the arm (moved {moved} rad)"
    );
    for (k, (s, row)) in seen.iter().zip(&offline).enumerate() {
        for j in 0..4 {
            assert_eq!(
                s.q[j].to_bits(),
                row[j].to_bits(),
                "q[{j}] at step {k}: {} vs {}",
                s.q[j],
                row[j]
            );
            assert_eq!(
                s.dq[j].to_bits(),
                row[4 + j].to_bits(),
                "dq[{j}] at step {k}"
            );
        }
    }

    drop(daemon);
    let left = scratch.leftover_files();
    assert!(
        left.is_empty(),
        "the plant and the test must leave only iceoryx2's node counter: {left:?}"
    );
}

/// The hand's torque answering state `state_seq`.
fn hand(state_seq: u64, push: &[f64; 4]) -> InteractionTorque {
    InteractionTorque::new(state_seq, monotonic_ns(), state_seq, push).unwrap()
}

/// Checks every state seen against the offline simulation driven by `tau(k)` at step k.
fn assert_offline(seen: &[JointState], tau: impl Fn(usize) -> [f64; 4]) {
    use sim_plant::simulator::{SimOptions, Simulator, State};

    let model = sim_plant::urdf::from_file(&data("exo4.urdf")).unwrap();
    let mut sim = Simulator::new(model, SimOptions::default()).unwrap();
    let mut s = State::at_rest(Q0.to_vec());
    for (k, msg) in seen.iter().enumerate() {
        assert_eq!(msg.q[..4], s.q[..], "q at step {k}");
        assert_eq!(msg.dq[..4], s.dq[..], "dq at step {k}");
        sim.step(&mut s, &tau(k)).unwrap();
    }
}

#[test]
fn lockstep_interaction_torque_adds_to_the_command() {
    let scratch = Scratch::new("interaction");
    let daemon = DaemonSide::new(&scratch.settings);
    let (states, commands) = (&daemon.states, &daemon.commands);
    let human = daemon.interaction.publisher().unwrap();
    let mut plant = spawn_plant(&config(&scratch, "connect_timeout = 5.0\n"));

    let steps = 200u64;
    let cmd = [1.0, 2.0, -0.5, 0.5];
    let push = [0.5, -1.0, 0.25, 0.0];
    let mut seen = Vec::new();
    for k in 0..=steps {
        seen.push(state(states, k, &mut plant));
        if k == steps {
            break;
        }
        if k == 0 {
            // Sent before the command of step 0: the plant takes it with that command, and keeps
            // it for command_timeout = 50 steps of simulated time.
            human.send(&hand(0, &push)).unwrap();
        }
        commands.send(&command(k, &cmd)).unwrap();
    }
    let report = stop(plant);
    assert_eq!(report_value(&report, "interactions"), 1, "{report}");
    // Age in steps at step k is k: the push applies while k <= 50.
    assert_offline(&seen, |k| {
        std::array::from_fn(|j| cmd[j] + if k <= 50 { push[j] } else { 0.0 })
    });
}

#[test]
fn with_the_hand_in_the_loop_each_step_waits_for_the_torque_answering_its_state() {
    let scratch = Scratch::new("handloop");
    let daemon = DaemonSide::new(&scratch.settings);
    let (states, commands) = (&daemon.states, &daemon.commands);
    let human = daemon.interaction.publisher().unwrap();
    let mut plant = spawn_plant(&config(
        &scratch,
        "connect_timeout = 5.0\nwait_for_interaction = true\n",
    ));
    // A different push every step: only the torque answering state k may drive step k.
    let push = |k: u64| [0.01 * k as f64, -0.02, 0.005 * (k % 7) as f64, 0.0];
    let steps = 120u64;
    let cmd = [1.0, 2.0, -0.5, 0.5];
    let mut seen = Vec::new();
    for k in 0..=steps {
        seen.push(state(states, k, &mut plant));
        if k == steps {
            break;
        }
        commands.send(&command(k, &cmd)).unwrap();
        if k == 30 {
            // The command alone does not move the world on.
            std::thread::sleep(Duration::from_millis(50));
            assert!(
                !states.has_samples().unwrap(),
                "the plant stepped without the hand's torque"
            );
            // A torque answering the previous state is stale, not taken.
            human.send(&hand(k - 1, &[5.0; 4])).unwrap();
        }
        human.send(&hand(k, &push(k))).unwrap();
    }
    let report = stop(plant);
    assert_eq!(report_value(&report, "interactions"), steps, "{report}");
    assert_eq!(report_value(&report, "stale_interactions"), 1, "{report}");
    assert_offline(&seen, |k| {
        let p = push(k as u64);
        std::array::from_fn(|j| cmd[j] + p[j])
    });
}

#[test]
fn plant_without_daemon_gives_up_naming_the_service() {
    let scratch = Scratch::new("nodaemon");
    let config = config(&scratch, "connect_timeout = 0.2\n");
    let out = Command::new(PLANT)
        .args(["run", "--config"])
        .arg(&config)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("/plant/state") && err.contains("connect_timeout"),
        "{err}"
    );
}

#[test]
fn a_daemon_that_subscribes_late_still_gets_the_waiting_state() {
    let scratch = Scratch::new("late");
    let ipc = Ipc::new(&scratch.settings, "test-daemon").unwrap();
    let state_service = ipc.create_plant_state().unwrap();
    let command_service = ipc.create_plant_command().unwrap();
    let _interaction = ipc.create_plant_interaction().unwrap();
    let commands = command_service.publisher().unwrap();
    let mut plant = spawn_plant(&config(&scratch, "connect_timeout = 5.0\n"));
    // The plant publishes state 0 to nobody and waits; a subscriber that appears afterwards gets
    // it from the history once the plant refreshes its connections (every 10 ms while waiting).
    std::thread::sleep(Duration::from_millis(300));
    let states = state_service.subscriber().unwrap();
    let first = state(&states, 0, &mut plant);
    assert_eq!(first.q[..4], Q0);
    commands.send(&command(0, &[0.0; 4])).unwrap();
    assert_eq!(state(&states, 1, &mut plant).seq, 1);
    let report = stop(plant);
    assert_eq!(report_value(&report, "steps"), 1, "{report}");
}

#[test]
fn a_second_plant_on_the_same_instance_is_refused_clearly() {
    let scratch = Scratch::new("second");
    let daemon = DaemonSide::new(&scratch.settings);
    let config = config(&scratch, "connect_timeout = 5.0\n");
    let mut first = spawn_plant(&config);
    state(&daemon.states, 0, &mut first);
    let second = Command::new(PLANT)
        .args(["run", "--config"])
        .arg(&config)
        .args(["--clock", "lockstep"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&second.stderr);
    assert!(!second.status.success());
    assert!(
        err.contains("/plant/state") && err.contains("maximum number of publishers"),
        "{err}"
    );
    stop(first);
}

/// Drives a lockstep plant with config `extra` for `steps` steps of constant torque `tau`; returns
/// every state.
fn drive(test: &str, extra: &str, steps: u64, tau: &[f64]) -> Vec<JointState> {
    let scratch = Scratch::new(test);
    let daemon = DaemonSide::new(&scratch.settings);
    let (states, commands) = (&daemon.states, &daemon.commands);
    let mut plant = spawn_plant(&config(
        &scratch,
        &format!("connect_timeout = 5.0\n{extra}"),
    ));
    let mut seen = Vec::new();
    for k in 0..=steps {
        seen.push(state(states, k, &mut plant));
        if k < steps {
            commands.send(&command(k, tau)).unwrap();
        }
    }
    stop(plant);
    seen
}

#[test]
fn noisy_quantised_sensors_are_reproducible_and_leave_the_dynamics_exact() {
    let res = 2.0 * std::f64::consts::PI / 4096.0;
    let sensors = format!(
        "[noise]\nseed = 42\nposition_std = [0.001, 0.001, 0.0, 0.0]\nvelocity_std = [0.01, 0.0, 0.01, 0.0]\n\
         [encoder]\nresolution = [{res:?}, 0.0, {res:?}, 0.0]\n"
    );
    let tau = [2.0, 1.0, 0.5, 0.2];
    let a = drive("noise_a", &sensors, 100, &tau);
    let b = drive("noise_b", &sensors, 100, &tau);
    let exact = drive("noise_exact", "", 100, &tau);
    for k in 0..a.len() {
        for j in 0..4 {
            assert_eq!(
                a[k].q[j].to_bits(),
                b[k].q[j].to_bits(),
                "same seed, same q[{j}] at step {k}"
            );
            assert_eq!(
                a[k].dq[j].to_bits(),
                b[k].dq[j].to_bits(),
                "same seed, same dq[{j}] at step {k}"
            );
        }
        // Quantised joints are whole counts within noise + half a count of the exact value.
        for j in [0, 2] {
            let counts = a[k].q[j] / res;
            assert!(
                (counts - counts.round()).abs() < 1e-6,
                "q[{j}] at step {k} is not whole counts"
            );
        }
        assert!(
            (a[k].q[0] - exact[k].q[0]).abs() < 6.0 * 0.001 + res,
            "step {k}"
        );
        // Joints without noise or quantisation read exactly the simulated value: the noise never
        // feeds back into the dynamics.
        assert_eq!(
            a[k].q[3].to_bits(),
            exact[k].q[3].to_bits(),
            "q[3] at step {k}"
        );
        assert_eq!(
            a[k].dq[3].to_bits(),
            exact[k].dq[3].to_bits(),
            "dq[3] at step {k}"
        );
    }
    assert!(
        (0..a.len()).any(|k| a[k].dq[0] != exact[k].dq[0]),
        "the noise is there"
    );
}

#[test]
fn sigterm_while_waiting_for_the_daemon_exits_cleanly() {
    let scratch = Scratch::new("early_term");
    let plant = spawn_plant(&config(&scratch, "connect_timeout = 30.0\n"));
    std::thread::sleep(Duration::from_millis(200));
    let start = Instant::now();
    stop(plant);
    assert!(
        start.elapsed() < Duration::from_secs(5),
        "the connect wait must notice SIGTERM"
    );
}

//! The plant process on its realtime clock steps on its own, applies a command only while it is
//! younger than `command_timeout` (then zero torque) and stops cleanly on SIGINT; timing only with
//! wide margins (the exact results are the lockstep tests' job).

use std::time::{Duration, Instant};

use crate::common::process::{DaemonSide, Plant, Scratch};
use shared_types::JointCommand;
use shared_types::plant::joint_array;
use shared_types::time::monotonic_ns;

#[test]
fn realtime_plant_applies_a_command_until_it_times_out_and_stops_on_sigint() {
    let scratch = Scratch::new("realtime");
    let config = scratch.write_config(
        &crate::common::data_path("exo4.urdf"),
        "command_timeout = 0.05\nconnect_timeout = 5.0\nq0 = [0.0, 0.2, 0.0, 0.5]",
    );
    let daemon = DaemonSide::new(&scratch.settings);
    let (states, commands) = (&daemon.states, &daemon.commands);
    let plant = Plant::spawn(&config, None);

    // Wait for the first state, then send one command and watch for 400 ms.
    let start = Instant::now();
    let mut last_seq = None;
    let (mut with_command, mut zero_after_timeout) = (0, 0);
    let mut sent_at = None;
    let tau = [3.0, -3.0, 1.0, -1.0];
    while start.elapsed() < Duration::from_secs(10) {
        let Some(msg) = states.receive().unwrap() else {
            std::thread::sleep(Duration::from_micros(200));
            if sent_at.is_some_and(|t: Instant| t.elapsed() > Duration::from_millis(400)) {
                break;
            }
            continue;
        };
        let s = msg.unwrap();
        assert_eq!(s.sim_time_ns, s.seq * 1_000_000);
        if let Some(prev) = last_seq {
            assert!(s.seq > prev, "states in order");
        }
        last_seq = Some(s.seq);
        match sent_at {
            None => {
                let (t, count) = joint_array(&tau).unwrap();
                let stamp_ns = monotonic_ns();
                commands
                    .send(&JointCommand {
                        seq: 1,
                        stamp_ns,
                        state_seq: s.seq,
                        count,
                        pad0: 0,
                        tau: t,
                    })
                    .unwrap();
                sent_at = Some(Instant::now());
            }
            Some(at) => {
                if s.tau_applied[..4] == tau {
                    with_command += 1;
                } else if at.elapsed() > Duration::from_millis(150) {
                    assert_eq!(
                        s.tau_applied[..4],
                        [0.0; 4],
                        "after the timeout: zero torque"
                    );
                    zero_after_timeout += 1;
                }
            }
        }
    }
    assert!(with_command >= 1, "the command was applied");
    assert!(
        with_command <= 60,
        "applied for about 50 steps, not {with_command}"
    );
    assert!(zero_after_timeout >= 1, "and then replaced by zero torque");

    let report = plant.stop(libc::SIGINT);
    assert!(
        report.contains("commands=1 ") && report.contains("overruns="),
        "{report}"
    );

    drop(daemon);
    let left = scratch.leftover_files();
    assert!(left.is_empty(), "{left:?}");
}

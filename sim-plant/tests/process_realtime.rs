//! The plant process on its realtime clock: it steps on its own (1 kHz deadlines), applies a
//! command only while it is younger than `command_timeout` (then zero torque, like a drive), and
//! stops cleanly on SIGINT. Timing is checked only with wide margins (no timed assertions); the
//! exact results are the lockstep tests' job.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use shared_types::JointCommand;
use shared_types::ipc::{self, Ipc, IpcSettings};
use shared_types::plant::joint_array;
use shared_types::time::monotonic_ns;

/// The plant child process; killed and reaped if the test fails before stopping it.
struct Plant(std::process::Child);

impl Drop for Plant {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

#[test]
fn realtime_plant_applies_a_command_until_it_times_out_and_stops_on_sigint() {
    let instance = format!("plant_realtime_{}", std::process::id());
    let dir = std::env::temp_dir().join(format!("exoteach-test-{instance}"));
    std::fs::create_dir_all(&dir).unwrap();
    let settings = IpcSettings::new(&instance, dir.join("iceoryx2")).unwrap();
    let urdf: PathBuf = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/exo4.urdf");
    let config = dir.join("plant.toml");
    std::fs::write(
        &config,
        format!(
            "instance = {instance:?}\nurdf = {:?}\ncommand_timeout = 0.05\nconnect_timeout = 5.0\n\
             q0 = [0.0, 0.2, 0.0, 0.5]\n[ipc]\nroot_path = {:?}\n",
            urdf.display().to_string(),
            settings.root_path().display().to_string()
        ),
    )
    .unwrap();

    let ipc = Ipc::new(&settings, "test-daemon").unwrap();
    let state_service = ipc.create_plant_state().unwrap();
    let command_service = ipc.create_plant_command().unwrap();
    let _interaction = ipc.create_plant_interaction().unwrap();
    let states = state_service.subscriber().unwrap();
    let commands = command_service.publisher().unwrap();
    let mut plant = Plant(
        Command::new(env!("CARGO_BIN_EXE_exoteach-plant"))
            .args(["run", "--config"])
            .arg(&config)
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );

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

    let plant = &mut plant.0;
    // SAFETY: kill(2) with a pid we spawned and have not reaped yet.
    assert_eq!(
        unsafe { libc::kill(plant.id() as libc::pid_t, libc::SIGINT) },
        0
    );
    let status = plant.wait().unwrap();
    let mut report = String::new();
    plant
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut report)
        .unwrap();
    assert!(status.success(), "{status}: {report}");
    eprintln!("{report}");
    assert!(
        report.contains("commands=1 ") && report.contains("overruns="),
        "{report}"
    );

    drop((
        states,
        commands,
        state_service,
        command_service,
        _interaction,
        ipc,
    ));
    let left: Vec<_> = ipc::instance_files(&settings)
        .into_iter()
        .filter(|p| !p.to_string_lossy().ends_with(".global_mgmt"))
        .collect();
    ipc::remove_instance_files(&settings).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(left.is_empty(), "{left:?}");
}

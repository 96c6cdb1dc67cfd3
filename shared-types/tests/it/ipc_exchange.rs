//! Two nodes on two threads exchange every message type over real iceoryx2 shared memory under a
//! unique instance prefix and root path; afterwards nothing of the instance is left in /dev/shm or
//! under the root path. A crashed process's files are removed by the dead-node cleanup.

use std::path::PathBuf;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use shared_types::ipc::{self, Ipc, IpcError, IpcSettings};
use shared_types::plant::joint_array;
use shared_types::text::write_text_truncated;
use shared_types::time::monotonic_ns;
use shared_types::*;

/// A test's own instance: its settings, and its files removed when dropped, also when the test
/// fails before its own clean-up.
struct Instance(IpcSettings);

impl std::ops::Deref for Instance {
    type Target = IpcSettings;

    fn deref(&self) -> &IpcSettings {
        &self.0
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        let _ = ipc::remove_instance_files(&self.0);
    }
}

/// Unique settings per test and process, so tests run in parallel and never meet.
fn settings(test: &str) -> Instance {
    let instance = format!("wire_{test}_{}", std::process::id());
    let root: PathBuf = std::env::temp_dir().join(format!("exoteach-test-{instance}"));
    Instance(IpcSettings::new(&instance, root).unwrap())
}

/// Files left once every node is gone: only iceoryx2's persistent node counter.
fn assert_only_global_mgmt(left: &[PathBuf]) {
    let others: Vec<_> = left
        .iter()
        .filter(|p| !p.to_string_lossy().ends_with(".global_mgmt"))
        .collect();
    assert!(others.is_empty(), "files left behind: {others:?}");
}

/// Polls `f` every 100 us until it yields, for at most 5 s.
fn poll<T>(what: &str, mut f: impl FnMut() -> Option<T>) -> T {
    let start = Instant::now();
    loop {
        if let Some(v) = f() {
            return v;
        }
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "timed out waiting for {what}"
        );
        std::thread::sleep(Duration::from_micros(100));
    }
}

fn state_msg() -> JointState {
    let (q, count) = joint_array(&[0.1, -0.2, 0.3, 1.5]).unwrap();
    let (dq, _) = joint_array(&[1.0, 2.0, -3.0, 0.0]).unwrap();
    JointState {
        seq: 7,
        stamp_ns: monotonic_ns(),
        sim_time_ns: 7_000_000,
        count,
        overruns: 0,
        q,
        dq,
        tau_applied: [0.0; MAX_JOINTS],
    }
}

/// The daemon's side: creates every service, answers each message, waits for `done`.
fn daemon(settings: IpcSettings, ready: mpsc::Sender<usize>, done: mpsc::Receiver<()>) {
    let ipc = Ipc::new(&settings, "test-daemon").unwrap();
    let state = ipc.create_plant_state().unwrap();
    let command = ipc.create_plant_command().unwrap();
    let interaction = ipc.create_plant_interaction().unwrap();
    let control = ipc.create_control().unwrap();
    let demos = ipc.create_demos().unwrap();
    let status = ipc.create_status().unwrap();
    let tracking = ipc.create_tracking().unwrap();
    // A second daemon on the same instance is told clearly.
    assert!(matches!(
        ipc.create_status(),
        Err(IpcError::AlreadyExists { .. })
    ));

    let state_sub = state.subscriber().unwrap();
    let interaction_sub = interaction.subscriber().unwrap();
    let command_pub = command.publisher().unwrap();
    let status_pub = status.publisher().unwrap();
    let tracking_pub = tracking.publisher().unwrap();
    let control_server = control.server().unwrap();
    let demos_server = demos.server().unwrap();
    ready.send(ipc::instance_files(&settings).len()).unwrap();

    // Joint state in, command answering it out, plus status and tracking.
    let s = poll("state", || state_sub.receive().unwrap()).unwrap();
    assert_eq!(s, state_msg_with_stamp(s.stamp_ns));
    let (tau, count) = joint_array(&[0.5, -0.5, 0.25, -0.25]).unwrap();
    let cmd = JointCommand {
        seq: 1,
        stamp_ns: monotonic_ns(),
        state_seq: s.seq,
        count,
        pad0: 0,
        tau,
    };
    command_pub.send(&cmd).unwrap();
    let mut st = DaemonStatus {
        seq: 3,
        count: 4,
        skill_count: 2,
        ..DaemonStatus::default()
    };
    st.fault_reason = write_text_truncated("all good");
    status_pub.send(&st).unwrap();
    let tr = TrackingSample {
        seq: 11,
        state_seq: s.seq,
        count: 4,
        q: s.q,
        tau,
        ..TrackingSample::default()
    };
    tracking_pub.send(&tr).unwrap();

    // An invalid interaction message is reported as invalid, the valid one after it is intact.
    let bad = poll("interaction 1", || interaction_sub.receive().unwrap());
    assert_eq!(
        bad,
        Err(ValidationError::OutOfRange {
            field: "count",
            value: 0,
            min: 1,
            max: 8
        })
    );
    let h = poll("interaction 2", || interaction_sub.receive().unwrap()).unwrap();
    assert_eq!(h.tau[..2], [1.5, -2.5]);

    // Control: answer a play request.
    let active = poll("control request", || control_server.receive().unwrap());
    let req = active.request().unwrap();
    assert_eq!(
        req.decode(),
        Ok(Request::Play {
            skill: "reach",
            options: PlayOptions::fixed(0.5)
        })
    );
    let mut resp =
        ControlResponse::new(1, monotonic_ns(), req.seq, ResponseCode::Ok, Mode::Play, "");
    resp.skill = req.skill;
    active.respond(&resp).unwrap();
    drop(active);

    // Demos: ack every chunk, commit on the last.
    let mut tracker: Option<demo::UploadTracker> = None;
    loop {
        let active = poll("demo chunk", || demos_server.receive().unwrap());
        let chunk = active.request().unwrap();
        let result = match tracker.as_mut() {
            None => demo::UploadTracker::start(&chunk).map(|(t, done)| {
                tracker = Some(t);
                done
            }),
            Some(t) => t.accept(&chunk),
        };
        let received = tracker.as_ref().map_or(0, |t| t.received());
        let committed = result == Ok(true);
        let ack = match result {
            Ok(_) => DemoAck::new(
                &chunk,
                ResponseCode::Ok,
                received,
                if committed { "stored" } else { "" },
            ),
            Err(rejection) => DemoAck::new(&chunk, rejection.code, received, rejection.reason),
        };
        active.respond(&ack).unwrap();
        if committed {
            break;
        }
    }
    done.recv().unwrap();
}

fn state_msg_with_stamp(stamp_ns: u64) -> JointState {
    JointState {
        stamp_ns,
        ..state_msg()
    }
}

/// The plant's and a client's side: opens every service with minimal requirements.
fn client(settings: IpcSettings) {
    let ipc = Ipc::new(&settings, "test-client").unwrap();
    let state_pub = ipc.open_plant_state().unwrap().publisher().unwrap();
    let command_sub = ipc.open_plant_command().unwrap().subscriber().unwrap();
    let interaction_pub = ipc.open_plant_interaction().unwrap().publisher().unwrap();
    let status_sub = ipc.open_status().unwrap().subscriber().unwrap();
    let tracking_sub = ipc.open_tracking().unwrap().subscriber().unwrap();
    let control_client = ipc.open_control().unwrap().client().unwrap();
    let demos_client = ipc.open_demos().unwrap().client().unwrap();
    assert_eq!(ipc.open_tracking().unwrap().qos(), services::TRACKING_QOS);

    let s = state_msg();
    assert_eq!(state_pub.send(&s).unwrap(), 1);
    let cmd = poll("command", || command_sub.receive().unwrap()).unwrap();
    assert_eq!(cmd.state_seq, s.seq);
    assert_eq!(cmd.tau[..4], [0.5, -0.5, 0.25, -0.25]);
    let st = poll("status", || status_sub.receive().unwrap()).unwrap();
    assert_eq!(
        (st.seq, st.skill_count, st.fault_reason_text()),
        (3, 2, Ok("all good"))
    );
    let tr = poll("tracking", || tracking_sub.receive().unwrap()).unwrap();
    assert_eq!((tr.seq, tr.state_seq, tr.q), (11, s.seq, s.q));

    interaction_pub.send(&InteractionTorque::default()).unwrap();
    let (tau, count) = joint_array(&[1.5, -2.5]).unwrap();
    interaction_pub
        .send(&InteractionTorque {
            seq: 2,
            stamp_ns: monotonic_ns(),
            state_seq: s.seq,
            count,
            pad0: 0,
            tau,
        })
        .unwrap();

    let req = ControlRequest::encode(
        5,
        monotonic_ns(),
        &Request::Play {
            skill: "reach",
            options: PlayOptions::fixed(0.5),
        },
    )
    .unwrap();
    let pending = control_client.send(&req).unwrap();
    let resp = poll("control response", || pending.receive().unwrap()).unwrap();
    assert_eq!(resp.request_seq, 5);
    assert_eq!(resp.response_code(), Ok(ResponseCode::Ok));
    assert_eq!(resp.mode_code(), Ok(Mode::Play));
    assert_eq!(resp.skill_name(), Ok("reach"));

    // A 300-sample demonstration in 3 chunks, stop and wait.
    let t: Vec<f64> = (0..300).map(|i| i as f64 * 0.01).collect();
    let q: Vec<[f64; 3]> = t.iter().map(|&t| [t.sin(), t.cos(), t]).collect();
    let rows: Vec<&[f64]> = q.iter().map(|r| &r[..]).collect();
    let chunks = DemoChunk::split(99, "reach", &["a", "b", "c"], &t, &rows).unwrap();
    assert_eq!(chunks.len(), 3);
    for (i, chunk) in chunks.iter().enumerate() {
        let pending = demos_client.send(chunk).unwrap();
        let ack = poll("demo ack", || pending.receive().unwrap()).unwrap();
        assert_eq!((ack.upload_id, ack.chunk_index), (99, i as u32));
        assert_eq!(
            ack.response_code(),
            Ok(ResponseCode::Ok),
            "{:?}",
            ack.reason_text()
        );
        if i == 2 {
            assert_eq!(
                (ack.samples_received, ack.reason_text()),
                (300, Ok("stored"))
            );
        }
    }
}

#[test]
fn two_nodes_exchange_every_message_and_leave_nothing_behind() {
    let settings = settings("exchange");
    assert!(
        ipc::instance_files(&settings).is_empty(),
        "a previous run left files"
    );
    let (ready_tx, ready_rx) = mpsc::channel();
    let (done_tx, done_rx) = mpsc::channel();
    let daemon_settings = settings.clone();
    let daemon = std::thread::spawn(move || daemon(daemon_settings, ready_tx, done_rx));
    let files_while_running = ready_rx.recv_timeout(Duration::from_secs(10)).unwrap();
    // The prefix really finds the instance's files (else "nothing left" below would prove nothing).
    assert!(
        files_while_running >= 7,
        "found only {files_while_running} files of the instance"
    );

    let client_settings = settings.clone();
    let client = std::thread::spawn(move || client(client_settings));
    let client_result = client.join();
    done_tx.send(()).ok();
    let daemon_result = daemon.join();
    let left = ipc::instance_files(&settings);
    ipc::remove_instance_files(&settings).unwrap();
    client_result.unwrap();
    daemon_result.unwrap();
    // iceoryx2 removed every service and node file itself; only its persistent per-instance
    // node counter (`*.global_mgmt`, never removed by design) remains for remove_instance_files.
    assert_only_global_mgmt(&left);
    assert!(ipc::instance_files(&settings).is_empty());
    assert!(!settings.root_path().exists(), "root path left behind");
}

#[test]
fn open_before_create_says_the_service_does_not_exist() {
    let settings = settings("missing");
    {
        let ipc = Ipc::new(&settings, "lonely").unwrap();
        match ipc.open_plant_command() {
            Err(IpcError::DoesNotExist { service }) => assert!(service.ends_with("/plant/command")),
            other => panic!("expected DoesNotExist, got {other:?}"),
        }
    }
    ipc::remove_instance_files(&settings).unwrap();
    assert!(ipc::instance_files(&settings).is_empty());
}

#[test]
fn instances_are_isolated() {
    let a = settings("iso_a");
    let b = settings("iso_b");
    let ipc_a = Ipc::new(&a, "a").unwrap();
    let _service = ipc_a.create_status().unwrap();
    // One status publisher and one control server per instance: a second is told clearly.
    let _publisher = _service.publisher().unwrap();
    assert!(matches!(
        _service.publisher(),
        Err(IpcError::PortLimit {
            port: "publisher",
            ..
        })
    ));
    let control = ipc_a.create_control().unwrap();
    let _server = control.server().unwrap();
    assert!(matches!(
        control.server(),
        Err(IpcError::PortLimit { port: "server", .. })
    ));
    drop((_server, control, _publisher));
    let ipc_b = Ipc::new(&b, "b").unwrap();
    assert!(matches!(
        ipc_b.open_status(),
        Err(IpcError::DoesNotExist { .. })
    ));
    assert!(
        ipc_b.create_status().is_ok(),
        "the same name in another instance is another service"
    );
    drop((ipc_a, _service, ipc_b));
    ipc::remove_instance_files(&a).unwrap();
    ipc::remove_instance_files(&b).unwrap();
}

/// Child half of the crash test: creates services and aborts without any cleanup (as kill -9).
#[test]
fn crash_child() {
    let Ok(instance) = std::env::var("EXOTEACH_CRASH_CHILD") else {
        return; // only runs as the child of the test below
    };
    let root = std::env::var("EXOTEACH_CRASH_ROOT").unwrap();
    let settings = IpcSettings::new(&instance, root).unwrap();
    let ipc = Ipc::new(&settings, "doomed").unwrap();
    let state = ipc.create_plant_state().unwrap();
    let _publisher = state.publisher().unwrap();
    std::process::abort();
}

#[test]
fn dead_nodes_resources_are_cleaned_up() {
    let settings = settings("crash");
    let status = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "ipc_exchange::crash_child",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("EXOTEACH_CRASH_CHILD", settings.instance())
        .env("EXOTEACH_CRASH_ROOT", settings.root_path())
        .stderr(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(!status.success(), "the child must have aborted");
    assert!(
        !ipc::instance_files(&settings).is_empty(),
        "the crash must leave files behind"
    );
    {
        let ipc = Ipc::new(&settings, "survivor").unwrap();
        // Creating the node already cleaned the dead one (iceoryx2's default); a second call finds
        // nothing more to do, and the service is gone so it can be created again.
        let cleanup = ipc.cleanup_dead_nodes();
        assert_eq!(cleanup.failed, 0);
        assert!(
            ipc.create_plant_state().is_ok(),
            "the dead node's service must be gone"
        );
    }
    let left = ipc::instance_files(&settings);
    ipc::remove_instance_files(&settings).unwrap();
    assert_only_global_mgmt(&left);
    assert!(ipc::instance_files(&settings).is_empty());
}

/// Issue 12.1: a squatter creates the plant's command service before the daemon, with room for
/// sixteen publishers (iceoryx2 takes the QoS asked on open as a minimum, so the daemon's
/// open_or_create accepted it and the squatter could publish torque beside the daemon). Now
/// the daemon's open_or_create and the plant's open with the daemon's QoS both refuse it,
/// naming the service and both QoS.
#[test]
fn a_command_service_with_room_for_a_second_publisher_is_refused() {
    use iceoryx2::prelude::{NodeBuilder, ServiceName, SignalHandlingMode};
    let settings = settings("squat_qos");
    shared_types::runtime::prepare_private_dir(settings.root_path()).unwrap();
    let squatter = NodeBuilder::new()
        .config(&settings.config().unwrap())
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .unwrap();
    let name = ServiceName::new(&settings.names().plant_command()).unwrap();
    // Everything as the daemon asks (so iceoryx2 lets the daemon open it), but 16 publishers.
    let qos = services::PLANT_COMMAND_QOS;
    let _squatted = squatter
        .service_builder(&name)
        .publish_subscribe::<JointCommand>()
        .history_size(qos.history)
        .subscriber_max_buffer_size(qos.subscriber_buffer)
        .max_subscribers(qos.max_subscribers)
        .max_nodes(qos.max_nodes)
        .enable_safe_overflow(qos.safe_overflow)
        .max_publishers(16)
        .create()
        .unwrap();
    let daemon = Ipc::new_checked(&settings, "daemon").unwrap();
    let error = daemon.open_or_create_plant_command().unwrap_err();
    assert!(matches!(error, IpcError::Foreign { .. }), "{error}");
    let text = error.to_string();
    assert!(
        text.contains("plant/command") && text.contains("max_publishers: 16"),
        "{text}"
    );
    let plant = daemon.open_plant_command().unwrap();
    assert_eq!(plant.qos().max_publishers, 16);
    let refused = plant.require_qos(services::PLANT_COMMAND_QOS).unwrap_err();
    assert_eq!(refused, error);
    drop(plant);
    drop(daemon);
    drop(_squatted);
    drop(squatter);
}

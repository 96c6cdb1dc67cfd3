//! The control thread without shared memory: a fake plant port, on the loop's own thread, answers
//! every command with the next state in lockstep, sends scripted requests and stops the loop.
//! What the loop sent is checked against the lockstep protocol, the mode table's answers and the
//! controller's law (gravity from the robot model, the shipped gains).

use std::cell::RefCell;
use std::convert::Infallible;
use std::path::Path;
use std::rc::Rc;
use std::sync::Arc;
use std::sync::atomic::Ordering;

use exoteach_control::control_loop::{Command, Fault};
use exoteach_control::recording::Recording;
use exoteachd::config::{DaemonConfig, Overrides, RealtimeConfig};
use exoteachd::daemon::build_loop;
use exoteachd::loop_thread::{Envelope, LoopOptions, LoopShared, Reply, run};
use exoteachd::ports::{PlantPort, TrackingPort};
use exoteachd::requests::{RequestQueues, connect};
use shared_types::ipc::Checked;
use shared_types::{
    Clock, FaultRule, JointCommand, JointState, MAX_JOINTS, Mode, TrackingSample, Validate,
};
use sim_plant::data::Data;

/// The plant's posture.
const Q0: [f64; 4] = [0.0, 0.2, 0.0, 0.5];
/// How far the plant is pushed off the held posture on joint 0, rad.
const PUSH: f64 = 0.01;
/// Every this many command sends fail.
const FAIL_EVERY: usize = 7;

/// What happens when the plant publishes the state of this number.
#[derive(Clone, Copy)]
enum Step {
    /// The operator asks for hold (request id = state number).
    Hold,
    /// The plant is pushed by [`PUSH`] on joint 0 from here on.
    Push,
    /// The state carries a NaN position.
    NonFinite,
    /// The state carries three joints.
    WrongCount,
    /// The operator asks for reset.
    Reset,
    /// The plant stays silent after the command answering this state, until the loop runs again.
    Silence,
    /// The daemon stops.
    Stop,
    /// The emergency stop is pressed.
    EmergencyStop,
    /// The state carries the previous state's number again.
    RepeatSeq,
    /// The elbow is 1 rad from where it was (inside its limits) in this state only.
    Jump,
    /// The operator asks for teach, with no recording buffer lent.
    Teach,
    /// The request thread lends a recording buffer of [`LENT_SAMPLES`], then asks for teach.
    LendAndTeach,
    /// The operator asks for teach-stop.
    TeachStop,
}

/// Samples of the recording buffer the bench lends.
const LENT_SAMPLES: usize = 1000;

const SCRIPT: [(u64, Step); 9] = [
    (10, Step::Hold),
    (15, Step::Push),
    (25, Step::NonFinite),
    (30, Step::Reset),
    (35, Step::WrongCount),
    (40, Step::Reset),
    (45, Step::Silence),
    (50, Step::Reset),
    (60, Step::Stop),
];

/// Motion before any state, the emergency stop, implausible states and a silence.
const SAFETY_SCRIPT: [(u64, Step); 10] = [
    (0, Step::Hold),
    (5, Step::Hold),
    (10, Step::EmergencyStop),
    (15, Step::Reset),
    (20, Step::RepeatSeq),
    (25, Step::Reset),
    (30, Step::Jump),
    (35, Step::Reset),
    (40, Step::Silence),
    (50, Step::Stop),
];

/// The loop starts without a recording buffer: the request thread lends one with a teach.
const TEACH_SCRIPT: [(u64, Step); 5] = [
    (5, Step::Hold),
    (10, Step::Teach),
    (15, Step::LendAndTeach),
    (25, Step::TeachStop),
    (30, Step::Stop),
];

/// The plant and the operator, and what the loop sent them.
struct Bench {
    script: &'static [(u64, Step)],
    shared: Arc<LoopShared>,
    requests: RequestQueues,
    /// The state published and not read yet.
    waiting: Option<JointState>,
    /// States published.
    published: u64,
    pushed: bool,
    silent: bool,
    commands: Vec<JointCommand>,
    samples: Vec<TrackingSample>,
    replies: Vec<Reply>,
    faults: Vec<Fault>,
}

impl Bench {
    fn new(
        shared: Arc<LoopShared>,
        requests: RequestQueues,
        script: &'static [(u64, Step)],
    ) -> Bench {
        let mut bench = Bench {
            script,
            shared,
            requests,
            waiting: None,
            published: 0,
            pushed: false,
            silent: false,
            commands: Vec::new(),
            samples: Vec::new(),
            replies: Vec::new(),
            faults: Vec::new(),
        };
        bench.publish();
        bench
    }

    /// Publishes the next state, doing what the script says at its number.
    fn publish(&mut self) {
        let seq = self.published;
        self.published += 1;
        let mut state = JointState {
            seq,
            stamp_ns: 0,
            sim_time_ns: seq * 1_000_000,
            count: 4,
            ..JointState::default()
        };
        state.q[..4].copy_from_slice(&Q0);
        let step = self
            .script
            .iter()
            .find(|(at, _)| *at == seq)
            .map(|(_, step)| *step);
        let request = |command| Envelope { id: seq, command };
        match step {
            Some(Step::Hold) => {
                assert!(self.requests.commands.offer(request(Command::Hold)).is_ok())
            }
            Some(Step::Reset) => {
                assert!(
                    self.requests
                        .commands
                        .offer(request(Command::Reset))
                        .is_ok()
                )
            }
            Some(Step::Push) => self.pushed = true,
            Some(Step::NonFinite) => state.q[1] = f64::NAN,
            Some(Step::WrongCount) => state.count = 3,
            Some(Step::Silence) => self.silent = true,
            Some(Step::Stop) => self.shared.stop.store(true, Ordering::SeqCst),
            Some(Step::EmergencyStop) => self.shared.estop.store(true, Ordering::SeqCst),
            Some(Step::RepeatSeq) => state.seq -= 1,
            Some(Step::Jump) => state.q[3] += 1.0,
            Some(Step::Teach) => {
                assert!(
                    self.requests
                        .commands
                        .offer(request(Command::Teach))
                        .is_ok()
                )
            }
            Some(Step::LendAndTeach) => {
                let buffer = Box::new(Recording::with_capacity(LENT_SAMPLES));
                assert!(self.requests.buffers.offer(buffer).is_ok());
                assert!(
                    self.requests
                        .commands
                        .offer(request(Command::Teach))
                        .is_ok()
                )
            }
            Some(Step::TeachStop) => {
                assert!(
                    self.requests
                        .commands
                        .offer(request(Command::TeachStop))
                        .is_ok()
                )
            }
            None => {}
        }
        if self.pushed {
            state.q[0] += PUSH;
        }
        self.waiting = Some(state);
    }
}

/// The bench as the loop's plant port.
struct FakePlant(Rc<RefCell<Bench>>);

/// The bench as the loop's tracking port.
struct FakeTracking(Rc<RefCell<Bench>>);

impl PlantPort for FakePlant {
    type Error = &'static str;

    fn receive_state(&mut self) -> Result<Option<Checked<JointState>>, &'static str> {
        let state = self.0.borrow_mut().waiting.take();
        Ok(state.map(|state| state.validate().map(|()| state)))
    }

    fn send_command(&mut self, command: &JointCommand) -> Result<(), &'static str> {
        let mut bench = self.0.borrow_mut();
        bench.commands.push(*command);
        while let Some(reply) = bench.requests.replies.take() {
            bench.replies.push(reply);
        }
        while let Some(fault) = bench.requests.faults.take() {
            bench.faults.push(fault);
        }
        // After a silence, the next command (the loop's cycle after its timeout) gets the state.
        if !std::mem::take(&mut bench.silent) {
            bench.publish();
        }
        if bench.commands.len().is_multiple_of(FAIL_EVERY) {
            Err("lost")
        } else {
            Ok(())
        }
    }
}

impl TrackingPort for FakeTracking {
    type Error = Infallible;

    fn send_tracking(&mut self, sample: &TrackingSample) -> Result<(), Infallible> {
        self.0.borrow_mut().samples.push(*sample);
        Ok(())
    }
}

fn shipped() -> DaemonConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/exoteach.toml");
    DaemonConfig::load(&path, &Overrides::default()).expect("shipped configuration")
}

/// Runs `script` once on the loop thread (this one); returns the bench and the loop's counters.
fn run_script(script: &'static [(u64, Step)]) -> (Bench, Arc<LoopShared>) {
    let config = shipped();
    let (core, _) = build_loop(&config).expect("loop");
    let (queues, requests) = connect();
    let shared = Arc::new(LoopShared::default());
    let bench = Rc::new(RefCell::new(Bench::new(
        Arc::clone(&shared),
        requests,
        script,
    )));
    let options = LoopOptions {
        clock: Clock::Lockstep,
        period_ns: 1_000_000,
        // Longer than the watchdog (20 ms): the silent cycle faults.
        lockstep_timeout_ns: 30_000_000,
        realtime: RealtimeConfig {
            fifo_priority: 0,
            mlockall: false,
            cpu: None,
            spin_us: 0,
        },
    };
    let ports = (
        FakePlant(Rc::clone(&bench)),
        FakeTracking(Rc::clone(&bench)),
    );
    let ran = run(
        core,
        queues,
        Arc::clone(&shared),
        options,
        move || Ok::<_, Infallible>(ports),
        |_| {},
    );
    assert!(ran.is_ok());
    let bench = Rc::try_unwrap(bench)
        .ok()
        .expect("the loop let go of its ports");
    (bench.into_inner(), shared)
}

/// The sample of the cycle that answered state `seq` (the first, if several did).
fn answering(bench: &Bench, seq: u64) -> TrackingSample {
    *bench
        .samples
        .iter()
        .find(|s| s.state_seq == seq)
        .unwrap_or_else(|| panic!("no cycle answered state {seq}"))
}

#[test]
fn the_loop_thread_keeps_lockstep_applies_requests_and_faults_on_a_fake_plant() {
    let (bench, shared) = run_script(&SCRIPT);
    let config = shipped();
    let model = sim_plant::urdf::from_file(&config.robot).expect("model");
    let mut data = Data::new(&model);
    let gravity = sim_plant::rnea::gravity(&model, &mut data, &Q0).to_vec();

    // Lockstep: one command per cycle, numbered from 0, stamped with the simulated time of the
    // state it answers; the last one, at shutdown, is zero torque answering the newest state.
    let (last, cycles) = bench.commands.split_last().expect("commands");
    assert_eq!(cycles.len(), bench.samples.len());
    for (k, (command, sample)) in cycles.iter().zip(&bench.samples).enumerate() {
        assert_eq!((command.seq, sample.seq), (k as u64, k as u64));
        assert_eq!(command.state_seq, sample.state_seq);
        assert_eq!(command.stamp_ns, command.state_seq * 1_000_000);
        assert_eq!(command.tau, sample.tau);
    }
    assert_eq!(last.tau, [0.0; MAX_JOINTS]);
    assert_eq!(last.seq, cycles.len() as u64);
    assert_eq!(
        last.state_seq, 60,
        "the zero torque answers the state at the stop"
    );
    // Every valid state is answered once; the invalid ones never (the loop runs on the last
    // good state instead), the one before the silence twice (once more after the timeout).
    for seq in 0..=59 {
        let answers = cycles.iter().filter(|c| c.state_seq == seq).count();
        let expected = match seq {
            25 | 35 => 0,
            24 | 34 | 45 => 2,
            _ => 1,
        };
        assert_eq!(answers, expected, "state {seq}");
    }

    // Idle commands the model's gravity; hold pushed off its posture adds -Kp * push.
    for seq in [0, 9] {
        let tau = answering(&bench, seq).tau;
        assert_eq!(answering(&bench, seq).mode, Mode::Idle.as_u32());
        for i in 0..4 {
            assert!((tau[i] - gravity[i]).abs() < 1e-9, "state {seq}: {tau:?}");
        }
    }
    assert_eq!(answering(&bench, 12).mode, Mode::Hold.as_u32());
    let pushed = answering(&bench, 20);
    let kp = config.file.control.kp[0];
    assert!(
        (pushed.tau[0] - (gravity[0] - kp * PUSH)).abs() < 1e-9,
        "{:?}",
        pushed.tau
    );

    // The requests were answered by id as the mode table says, and the faults handed out.
    let answers: Vec<(u64, Option<Mode>)> = bench
        .replies
        .iter()
        .map(|r| (r.id, r.result.ok()))
        .collect();
    assert_eq!(
        answers,
        [
            (10, Some(Mode::Hold)),
            (30, Some(Mode::Idle)),
            (40, Some(Mode::Idle)),
            (50, Some(Mode::Idle)),
        ]
    );
    let rules: Vec<FaultRule> = bench.faults.iter().map(Fault::rule).collect();
    assert_eq!(
        rules,
        [
            FaultRule::NonFinite,
            FaultRule::InvalidMessage,
            FaultRule::StateTimeout
        ]
    );
    assert_eq!(answering(&bench, 26).mode, Mode::Fault.as_u32());
    assert_eq!(answering(&bench, 31).mode, Mode::Idle.as_u32());
    assert_eq!(answering(&bench, 36).mode, Mode::Fault.as_u32());
    assert_eq!(answering(&bench, 55).mode, Mode::Idle.as_u32());

    // The counters: one lockstep timeout, every failed send, the cycles run.
    // States 0 to 59: the two invalid ones unanswered, three answered twice; then the last.
    assert_eq!(bench.commands.len(), 62);
    let failed = 62 / FAIL_EVERY;
    assert_eq!(
        shared.command_failures.load(Ordering::Relaxed),
        failed as u64
    );
    assert_eq!(shared.overruns.load(Ordering::Relaxed), 1);
    assert_eq!(shared.cycles.load(Ordering::Relaxed), cycles.len() as u64);
    assert_eq!(shared.mode.load(Ordering::Relaxed), Mode::Idle.as_u32());
}

#[test]
fn a_lockstep_run_on_the_fake_plant_sends_the_same_commands_every_time() {
    let (first, _) = run_script(&SCRIPT);
    let (second, _) = run_script(&SCRIPT);
    // All but the last command, stamped with the wall clock at shutdown.
    let n = first.commands.len() - 1;
    assert_eq!(n, second.commands.len() - 1);
    assert_eq!(first.commands[..n], second.commands[..n]);
    assert_eq!(first.samples, second.samples);
}

#[test]
fn motion_waits_for_a_state_estop_and_implausible_states_fault_and_stale_ones_get_zero() {
    let (bench, shared) = run_script(&SAFETY_SCRIPT);
    let config = shipped();
    let model = sim_plant::urdf::from_file(&config.robot).expect("model");
    let mut data = Data::new(&model);
    let gravity = sim_plant::rnea::gravity(&model, &mut data, &Q0).to_vec();
    let answers: Vec<(u64, Result<Mode, &str>)> = bench
        .replies
        .iter()
        .map(|r| (r.id, r.result.map_err(|refusal| refusal.reason)))
        .collect();
    // Hold before the loop ran on any state is refused; every reset comes with a fresh state.
    let no_state = "no fresh joint state from the plant; wait until it runs";
    assert_eq!(
        answers,
        [
            (0, Err(no_state)),
            (5, Ok(Mode::Hold)),
            (15, Ok(Mode::Idle)),
            (25, Ok(Mode::Idle)),
            (35, Ok(Mode::Idle)),
        ]
    );
    assert_eq!(answering(&bench, 0).mode, Mode::Idle.as_u32());
    let rules: Vec<FaultRule> = bench.faults.iter().map(Fault::rule).collect();
    assert_eq!(
        rules,
        [
            FaultRule::EmergencyStop,
            FaultRule::SequenceRepeat,
            FaultRule::PositionJump,
            FaultRule::StateTimeout,
        ]
    );
    // The emergency stop acts at the cycle after it was pressed (with state 10), in hold: the
    // fault torque holds the arm up (gravity of the measured posture, at rest: no damping).
    assert_eq!(answering(&bench, 9).mode, Mode::Hold.as_u32());
    let stopped = answering(&bench, 10);
    assert_eq!(stopped.mode, Mode::Fault.as_u32());
    for (tau, g) in stopped.tau.iter().zip(&gravity) {
        assert!((tau - g).abs() < 1e-9, "{:?}", stopped.tau);
    }
    // The repeated number (state 20 numbered 19) and the jump fault at once, with zero torque:
    // nothing is computed from a state that cannot be trusted.
    let repeated: Vec<&TrackingSample> =
        bench.samples.iter().filter(|s| s.state_seq == 19).collect();
    assert_eq!(repeated.len(), 2);
    assert_eq!(repeated[0].mode, Mode::Idle.as_u32());
    assert_eq!(repeated[1].mode, Mode::Fault.as_u32());
    assert_eq!(repeated[1].tau, [0.0; MAX_JOINTS]);
    let jumped = answering(&bench, 30);
    assert_eq!(jumped.mode, Mode::Fault.as_u32());
    assert_eq!(jumped.tau, [0.0; MAX_JOINTS]);
    let fault = bench.faults[2];
    assert_eq!(fault.joint_code(), 3, "{fault}");
    // The cycle on the stale state (after the silence) commands zero, not the fault torque.
    let stale: Vec<&TrackingSample> = bench.samples.iter().filter(|s| s.state_seq == 40).collect();
    assert_eq!(stale.len(), 2);
    assert_eq!(stale[1].mode, Mode::Fault.as_u32());
    assert_eq!(stale[1].tau, [0.0; MAX_JOINTS]);
    // After the plant speaks again the loop stays in fault, its torque holds the arm up.
    let after = answering(&bench, 45);
    assert_eq!(after.mode, Mode::Fault.as_u32());
    assert!((after.tau[3] - gravity[3]).abs() < 1e-9);
    assert!(!shared.estop.load(Ordering::Relaxed), "taken once");
}

#[test]
fn a_teach_records_into_the_buffer_lent_with_it_and_hands_it_back() {
    let (mut bench, _) = run_script(&TEACH_SCRIPT);
    let reply = |id: u64| {
        bench
            .replies
            .iter()
            .find(|r| r.id == id)
            .unwrap_or_else(|| panic!("no reply to request {id}"))
            .result
    };
    assert_eq!(reply(5).map_err(|r| r.mode), Ok(Mode::Hold));
    // Without a buffer the loop refuses and stays in hold; nothing is allocated on the loop.
    let refused = reply(10).expect_err("teach without a buffer");
    assert_eq!(refused.mode, Mode::Hold);
    assert_eq!(reply(15).map_err(|r| r.mode), Ok(Mode::Teach));
    assert_eq!(reply(25).map_err(|r| r.mode), Ok(Mode::Hold));
    // The cycles on states 16..=25 recorded (one each), into the lent buffer, handed back whole.
    let recording = bench
        .requests
        .finished
        .take()
        .expect("the finished recording");
    assert_eq!((recording.len(), recording.joints()), (10, 4));
    let times = recording.times();
    assert!(
        times.windows(2).all(|w| (w[1] - w[0] - 1e-3).abs() < 1e-12),
        "{times:?}"
    );
    assert!(
        recording.joint_angles().all(|q| q == Q0),
        "the plant held still"
    );
    assert!(bench.requests.finished.take().is_none(), "one recording");
}

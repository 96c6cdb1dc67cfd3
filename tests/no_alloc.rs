//! The control loop allocates nothing: a counting allocator watches
//! - the loop's step on this thread while it runs idle, hold, teach (recording into its
//!   preallocated buffer), play (approach, track, hold the end) and fault for many cycles, and
//!   a following playback that follows, waits for the wearer, yields and ends;
//! - the whole control thread (`loop_thread::run`: iceoryx2 ports, hand-offs, the step) in
//!   lockstep against a plant played by the test, through idle, hold, teach and play, with the
//!   daemon's allocator: iceoryx2's own small allocations (one per published message) come from
//!   its static pool, and nothing reaches the system allocator.

use std::sync::Arc;
use std::sync::atomic::Ordering;

use exoteach_control::Motion;
use exoteach_control::control_loop::{Command, ControlLoop, Sensed, SharedReference};
use exoteach_control::recording::Recording;
use exoteach_control::safety::StateStamp;
use exoteach_learn::trajectory::Trajectory;
use exoteach_system_tests::{Q0, reach_skill, shipped_config};
use exoteach_test_support::alloc::{self, Counting, allocations};
use exoteachd::daemon::build_loop;
use exoteachd::rt_alloc::{self, RtAllocator};
use exoteachd::skills::Playable;
use shared_types::Mode;

/// The daemon's allocator (its pool in front), counting what reaches the system allocator.
#[global_allocator]
static GLOBAL: RtAllocator<Counting> = RtAllocator::new(Counting);

/// The loop as the shipped configuration sets it up, and a skill trained on three reaches.
fn exo4() -> (ControlLoop, SharedReference) {
    let config = shipped_config();
    let (mut core, robot) = build_loop(&config).expect("loop");
    // The recording buffer the request thread lends at a teach.
    let buffer = Box::new(Recording::with_capacity(config.teach_capacity()));
    assert!(
        core.give_buffer(buffer).is_none(),
        "the loop starts without one"
    );
    let skill = reach_skill();
    let trajectory: SharedReference = Arc::new(
        Playable::new(
            Trajectory::from_skill(&skill, None).expect("trajectory"),
            skill.phase.as_ref(),
            exoteach_control::FollowConfig::default().spread_floor_rad,
            &robot.limits.velocity()[..robot.joints.len()],
        )
        .expect("phase model"),
    );
    (core, trajectory)
}

#[test]
fn the_loop_step_allocates_nothing_in_any_mode() {
    // The counter sees this thread's allocations (so a zero below means something).
    let probe = allocations();
    drop(std::hint::black_box(Box::new(1u64)));
    assert_eq!(allocations(), probe + 2, "one allocation and one free");
    let (mut core, trajectory) = exo4();
    let dt = 0.001;
    let mut t = 0.0;
    let mut q = Q0;
    // Everything the loop is handed is built before counting; dropping it happens after.
    let play = Command::Play {
        reference: Arc::clone(&trajectory),
        options: shared_types::PlayOptions::fixed(1.0),
    };
    let mut retired = Vec::with_capacity(4);
    let before = allocations();
    let mut seq = 0;
    let step = |core: &mut ControlLoop, t: &mut f64, seq: &mut u64, motion: &Motion| {
        *t += dt;
        *seq += 1;
        let sensed = Sensed {
            motion: *motion,
            age_ns: 0,
            // Every state a new one: the plausibility checks run too.
            stamp: Some(StateStamp {
                seq: *seq,
                sim_time_ns: *seq * 1_000_000,
            }),
        };
        core.update(*t, dt, &sensed);
    };
    for _ in 0..1000 {
        step(&mut core, &mut t, &mut seq, &Motion::at_rest(&q));
    }
    assert_eq!(
        core.apply(Command::Teach).map(|_| core.mode()),
        Ok(Mode::Teach)
    );
    for k in 0..20_000 {
        // A teacher moving the shoulder smoothly: 0.3 sin(t) from the posture.
        let phase = k as f64 * 1e-3;
        q[0] = Q0[0] + 0.3 * phase.sin();
        let mut moving = Motion::at_rest(&q);
        moving.dq[0] = 0.3 * phase.cos();
        step(&mut core, &mut t, &mut seq, &moving);
    }
    assert_eq!(core.apply(Command::TeachStop), Ok(Mode::Hold));
    let recording = core.take_finished();
    for _ in 0..1000 {
        step(&mut core, &mut t, &mut seq, &Motion::at_rest(&q));
    }
    assert_eq!(core.apply(play), Ok(Mode::Play));
    let mut cycles = 0;
    while core.mode() == Mode::Play && cycles < 20_000 {
        // Follow the reference exactly, as a perfect plant would.
        let desired = *core.desired();
        q.copy_from_slice(&desired.q[..4]);
        step(&mut core, &mut t, &mut seq, &desired);
        cycles += 1;
    }
    if let Some(old) = core.take_retired() {
        retired.push(old);
    }
    assert_eq!(core.mode(), Mode::Hold, "the skill played to its end");
    q[3] = 3.0; // beyond the elbow's limit
    step(&mut core, &mut t, &mut seq, &Motion::at_rest(&q));
    assert_eq!(core.mode(), Mode::Fault);
    for _ in 0..1000 {
        step(&mut core, &mut t, &mut seq, &Motion::at_rest(&q));
    }
    let counted = allocations() - before;
    assert!(cycles > 2000, "{cycles} play cycles");
    assert_eq!(recording.map(|r| r.len()), Some(20_000));
    assert_eq!(retired.len(), 1);
    assert_eq!(counted, 0, "the loop allocated or freed {counted} times");
}

#[test]
fn the_follow_step_allocates_nothing_following_waiting_and_yielding() {
    let probe = allocations();
    drop(std::hint::black_box(Box::new(1u64)));
    assert_eq!(allocations(), probe + 2, "one allocation and one free");
    let (mut core, trajectory) = exo4();
    assert!(
        trajectory.phase_model().is_some(),
        "a skill trained now can be followed"
    );
    let dt = 0.001;
    let duration = trajectory.duration();
    let (mut t, mut seq) = (0.0, 0);
    let play = Command::Play {
        reference: Arc::clone(&trajectory),
        options: shared_types::PlayOptions::following(1.0, 0.8),
    };
    let mut seen = Vec::with_capacity(16);
    let before = allocations();
    let mut step = |core: &mut ControlLoop, motion: &Motion| {
        t += dt;
        seq += 1;
        let sensed = Sensed {
            motion: *motion,
            age_ns: 0,
            stamp: Some(StateStamp {
                seq,
                sim_time_ns: seq * 1_000_000,
            }),
        };
        core.update(t, dt, &sensed);
        let state = core.follow_state();
        if seen.last() != Some(&state) && seen.len() < seen.capacity() {
            seen.push(state);
        }
    };
    // The wearer on the skill at phase `s`, moving at `rate` (1/s), plus `offset` on joint 2.
    let on_skill = |s: f64, rate: f64, offset: f64, offset_rate: f64| {
        let mut m = Motion::ZERO;
        let mut ddq = [0.0; 4];
        trajectory.evaluate(s * duration, &mut m.q[..4], &mut m.dq[..4], &mut ddq);
        for v in &mut m.dq[..4] {
            *v *= rate * duration;
        }
        m.q[2] += offset;
        m.dq[2] += offset_rate;
        m
    };
    for _ in 0..200 {
        step(&mut core, &Motion::at_rest(&Q0));
    }
    assert_eq!(core.apply(Command::Hold), Ok(Mode::Hold));
    for _ in 0..200 {
        step(&mut core, &Motion::at_rest(&Q0));
    }
    assert_eq!(core.apply(play), Ok(Mode::Play));
    // The approach: the arm goes where it is led.
    while core.phase() == 0.0 && core.mode() == Mode::Play {
        let desired = *core.desired();
        step(&mut core, &desired);
    }
    let rate = 0.8 / duration;
    let mut s = 0.0;
    while s < 0.3 {
        s += rate * dt;
        step(&mut core, &on_skill(s, rate, 0.0, 0.0));
    }
    // The wearer stands still for 1 s.
    for _ in 0..1000 {
        step(&mut core, &on_skill(s, 0.0, 0.0, 0.0));
    }
    // Then turns the shoulder 0.5 rad off the skill and holds it there: the loop yields.
    let mut offset = 0.0;
    for _ in 0..500 {
        offset += dt;
        step(&mut core, &on_skill(s, 0.0, offset, 1.0));
    }
    for _ in 0..800 {
        step(&mut core, &on_skill(s, 0.0, offset, 0.0));
    }
    for _ in 0..500 {
        offset -= dt;
        step(&mut core, &on_skill(s, 0.0, offset, -1.0));
    }
    // And moves on to the end.
    let mut cycles = 0;
    while core.mode() == Mode::Play && cycles < 20_000 {
        s = (s + rate * dt).min(1.0);
        let moving = if s < 1.0 { rate } else { 0.0 };
        step(&mut core, &on_skill(s, moving, 0.0, 0.0));
        cycles += 1;
    }
    let retired = core.take_retired();
    let counted = allocations() - before;
    drop(retired);
    use exoteach_control::FollowState;
    assert_eq!(
        core.mode(),
        Mode::Hold,
        "the skill played to its end: {seen:?}"
    );
    assert!(seen.contains(&Some(FollowState::Following)), "{seen:?}");
    assert!(seen.contains(&Some(FollowState::Waiting)), "{seen:?}");
    assert!(
        seen.iter()
            .any(|s| matches!(s, Some(FollowState::Yielded(_)))),
        "{seen:?}"
    );
    assert_eq!(
        counted, 0,
        "the follow step allocated or freed {counted} times"
    );
}

/// The test's side of the lockstep: it plays the plant (a perfect one that moves to wherever the
/// loop asked last) and the request thread.
struct Plant {
    states: shared_types::ipc::StatePublisher,
    commands: shared_types::ipc::CommandSubscriber,
    tracking: shared_types::ipc::TrackingSubscriber,
    seq: u64,
    q: [f64; 4],
    dq: [f64; 4],
    last_mode: u32,
}

impl Plant {
    /// Publishes state `seq` and waits for the loop's command and tracking sample for it.
    fn cycle(&mut self) {
        let mut state = shared_types::JointState {
            seq: self.seq,
            stamp_ns: shared_types::time::monotonic_ns(),
            sim_time_ns: self.seq * 1_000_000,
            count: 4,
            ..shared_types::JointState::default()
        };
        state.q[..4].copy_from_slice(&self.q);
        state.dq[..4].copy_from_slice(&self.dq);
        self.states.send(&state).expect("send state");
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
        let mut answered = false;
        let mut sampled = false;
        while !(answered && sampled) {
            if let Some(c) = self.commands.receive().expect("receive") {
                answered |= c.expect("valid command").state_seq == self.seq;
            }
            if let Some(t) = self.tracking.receive().expect("receive") {
                let t = t.expect("valid sample");
                if t.state_seq == self.seq {
                    sampled = true;
                    self.q.copy_from_slice(&t.q_des[..4]);
                    self.dq.copy_from_slice(&t.dq_des[..4]);
                    self.last_mode = t.mode;
                }
            }
            assert!(
                std::time::Instant::now() < deadline,
                "no answer to state {}",
                self.seq
            );
            // A subscriber that connected after the send gets the state (history) here.
            self.states.update_connections().expect("connections");
            std::thread::yield_now();
        }
        self.seq += 1;
    }
}

#[test]
fn the_whole_control_thread_allocates_nothing_once_running() {
    use exoteachd::config::RealtimeConfig;
    use exoteachd::loop_thread::{Envelope, LoopOptions, LoopShared, run};
    use exoteachd::ports::open_ipc;
    use exoteachd::requests::connect;
    use shared_types::Clock;
    use shared_types::Mode;
    use shared_types::ipc::{Ipc, IpcSettings, remove_instance_files};

    let (core, trajectory) = exo4();
    let name = format!("noalloc-{}", std::process::id());
    let root = std::env::temp_dir().join(format!("exoteach-{name}"));
    let settings = IpcSettings::new(&name, &root).expect("settings");
    /// Removes the instance's files also when an assertion fails.
    struct Cleanup(IpcSettings);
    impl Drop for Cleanup {
        fn drop(&mut self) {
            let _ = remove_instance_files(&self.0);
            let _ = std::fs::remove_dir_all(self.0.root_path());
        }
    }
    let _cleanup = Cleanup(settings.clone());
    let ipc = Ipc::new(&settings, "test-plant").expect("node");
    let services = (
        ipc.create_plant_state().expect("state service"),
        ipc.create_plant_command().expect("command service"),
        ipc.create_tracking().expect("tracking service"),
    );
    let mut plant = Plant {
        states: services.0.publisher().expect("publisher"),
        commands: services.1.subscriber().expect("subscriber"),
        tracking: services.2.subscriber().expect("subscriber"),
        seq: 0,
        q: Q0,
        dq: [0.0; 4],
        last_mode: 0,
    };
    let (queues, requests) = connect();
    let (mut commands_out, mut replies_in) = (requests.commands, requests.replies);
    let (mut finished_in, mut retired_in) = (requests.finished, requests.retired);
    let shared = Arc::new(LoopShared::default());
    let options = LoopOptions {
        clock: Clock::Lockstep,
        period_ns: 1_000_000,
        lockstep_timeout_ns: 60_000_000_000,
        realtime: RealtimeConfig {
            fifo_priority: 0,
            mlockall: false,
            cpu: None,
            spin_us: 0,
        },
    };
    let loop_shared = Arc::clone(&shared);
    let loop_settings = settings.clone();
    let control = std::thread::spawn(move || {
        alloc::watch_this_thread();
        let open = || open_ipc(&loop_settings);
        run(core, queues, loop_shared, options, open, |_| {})
    });
    let mut request = |id: u64, command: Command, plant: &mut Plant| {
        assert!(commands_out.offer(Envelope { id, command }).is_ok());
        // The loop applies it at its next cycle.
        plant.cycle();
        let reply = replies_in.take().expect("a reply");
        assert_eq!(reply.id, id);
        reply.result.expect("accepted")
    };
    // Start-up (the node, the ports, the first connections) may allocate.
    for _ in 0..500 {
        plant.cycle();
    }
    let before = alloc::watched();
    assert!(
        before > 0,
        "the watch sees the control thread (its start-up allocates)"
    );
    let misses = rt_alloc::misses();
    assert_eq!(request(1, Command::Hold, &mut plant), Mode::Hold);
    for _ in 0..1000 {
        plant.cycle();
    }
    assert_eq!(request(2, Command::Teach, &mut plant), Mode::Teach);
    for k in 0..3000 {
        // A teacher moving the shoulder smoothly: 0.3 sin(t) from the posture.
        let phase = k as f64 * 1e-3;
        plant.q[0] = Q0[0] + 0.3 * phase.sin();
        plant.dq[0] = 0.3 * phase.cos();
        plant.cycle();
    }
    assert_eq!(request(3, Command::TeachStop, &mut plant), Mode::Hold);
    let play = Command::Play {
        reference: Arc::clone(&trajectory),
        options: shared_types::PlayOptions::fixed(1.0),
    };
    assert_eq!(request(4, play, &mut plant), Mode::Play);
    let mut played = 0;
    while plant.last_mode == Mode::Play.as_u32() && played < 20_000 {
        plant.cycle();
        played += 1;
    }
    let ended = plant.last_mode;
    for _ in 0..500 {
        plant.cycle();
    }
    // The emergency stop's reaction in the loop allocates nothing either.
    shared.estop.store(true, Ordering::SeqCst);
    for _ in 0..500 {
        plant.cycle();
    }
    assert_eq!(
        plant.last_mode,
        Mode::Fault.as_u32(),
        "the emergency stop faults"
    );
    let counted = alloc::watched() - before;
    let cycles = plant.seq - 500;
    assert!(played > 2000, "{played} play cycles");
    assert_eq!(ended, Mode::Hold.as_u32(), "the skill played to its end");
    // The cycle that applied Teach recorded too.
    assert_eq!(finished_in.take().map(|r| r.len()), Some(3001));
    assert!(
        retired_in.take().is_some(),
        "the played trajectory was handed back"
    );
    // iceoryx2 0.10 allocates one small shared state per loaned sample inside
    // `Publisher::send_copy` (an `Rc` in `ChunkMutSharedState::new`) and frees it when the sample
    // is sent: two of each a cycle (command and tracking sample). The daemon's allocator serves
    // them from its pool, so nothing reaches the system allocator.
    assert_eq!(
        counted, 0,
        "the control thread called the system allocator {counted} times in {cycles} cycles"
    );
    assert_eq!(
        rt_alloc::misses(),
        misses,
        "the pool served every allocation"
    );

    shared.stop.store(true, Ordering::SeqCst);
    control.join().expect("the control thread").expect("it ran");
    drop(plant);
    drop(services);
    ipc.close();
}

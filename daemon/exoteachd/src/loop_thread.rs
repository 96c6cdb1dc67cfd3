//! The control thread: waits for the next cycle (its clock strategy: absolute deadlines in
//! realtime, the plant's next state in lockstep), runs [`ControlLoop::update`], sends the command
//! through its [`PlantPort`] and the tracking sample through its [`TrackingPort`], and exchanges
//! requests, recordings and trajectories with the request thread through preallocated queues. It
//! takes no lock and allocates nothing once it runs.

mod cycle_clock;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicI32, AtomicU32, AtomicU64, Ordering};

use shared_types::time::{monotonic_ns, sleep_until_ns};
use shared_types::{
    Clock, FaultRule, JointCommand, JointState, MAX_JOINTS, Mode, TrackingSample, ValidationError,
};

use super::clock::Lateness;
use super::config::RealtimeConfig;
use super::handoff::{Inbox, Outbox};
use super::ports::{PlantPort, TrackingPort};
use cycle_clock::{CycleClock, Lockstep, Realtime, Wake};
use exoteach_control::Motion;
use exoteach_control::control_loop::{Command, ControlLoop, Fault, Sensed, SharedReference};
use exoteach_control::modes::Refusal;
use exoteach_control::recording::Recording;
use exoteach_control::safety::StateStamp;
use shared_types::rt::{RtReport, apply_to_current_thread};

/// Requests queued to the loop at most (more are refused as busy).
pub const COMMAND_QUEUE: usize = 16;

/// What the loop publishes for the other threads: single-writer atomics, read without locks.
#[derive(Debug)]
pub struct LoopShared {
    /// The [`Mode`] of the current mode.
    pub mode: AtomicU32,
    /// The fault's joint, -1 for none.
    pub fault_joint: AtomicI32,
    /// The fault's [`FaultRule`].
    pub fault_rule: AtomicU32,
    /// Cycles run.
    pub cycles: AtomicU64,
    /// Deadlines missed (realtime) or plant timeouts (lockstep).
    pub overruns: AtomicU64,
    /// Torque commands the plant port failed to send.
    pub command_failures: AtomicU64,
    /// Age of the newest state at the last cycle, ns.
    pub state_age_ns: AtomicU64,
    /// Simulated time of the newest state, ns.
    pub sim_time_ns: AtomicU64,
    /// 1 while the last cycle ran on a fresh, valid joint state (motion and reset need one).
    pub ready: AtomicU32,
    /// 1 when the control thread obtained SCHED_FIFO.
    pub fifo: AtomicU32,
    /// The real-time set-up's bits ([`RtReport::bits`]).
    pub rt_bits: AtomicU32,
    /// Samples recorded by the teaching in progress.
    pub recorded: AtomicU64,
    /// The [`shared_types::FollowStatus`] of the last cycle.
    pub follow: AtomicU32,
    /// Wake-up lateness (realtime).
    pub lateness: Lateness,
    /// Set by the daemon to stop the loop.
    pub stop: AtomicBool,
    /// Set by the emergency stop; the loop faults with EmergencyStop at its next cycle.
    pub estop: AtomicBool,
}

impl Default for LoopShared {
    fn default() -> Self {
        LoopShared {
            mode: AtomicU32::new(Mode::Idle.as_u32()),
            fault_joint: AtomicI32::new(-1),
            fault_rule: AtomicU32::new(FaultRule::None.as_u32()),
            cycles: AtomicU64::new(0),
            overruns: AtomicU64::new(0),
            command_failures: AtomicU64::new(0),
            state_age_ns: AtomicU64::new(0),
            sim_time_ns: AtomicU64::new(0),
            ready: AtomicU32::new(0),
            fifo: AtomicU32::new(0),
            rt_bits: AtomicU32::new(0),
            recorded: AtomicU64::new(0),
            follow: AtomicU32::new(shared_types::FollowStatus::Off.as_u32()),
            lateness: Lateness::default(),
            stop: AtomicBool::new(false),
            estop: AtomicBool::new(false),
        }
    }
}

/// A request to the loop with the id its answer carries.
pub struct Envelope {
    /// Chosen by the request thread.
    pub id: u64,
    /// The request.
    pub command: Command,
}

/// The loop's answer to an [`Envelope`].
#[derive(Debug, Clone, Copy)]
pub struct Reply {
    /// The envelope's id.
    pub id: u64,
    /// The new mode, or why not.
    pub result: Result<Mode, Refusal>,
}

/// The loop's ends of the queues to and from the request thread.
pub struct LoopQueues {
    /// Requests in.
    pub commands: Inbox<Envelope>,
    /// Answers out.
    pub replies: Outbox<Reply>,
    /// Faults out (for the reason text).
    pub faults: Outbox<Fault>,
    /// Finished demonstrations out.
    pub finished: Outbox<Box<Recording>>,
    /// Empty recording buffers in.
    pub buffers: Inbox<Box<Recording>>,
    /// Trajectories no longer played, out (dropped by the request thread).
    pub retired: Outbox<SharedReference>,
}

/// How the thread runs.
#[derive(Debug, Clone)]
pub struct LoopOptions {
    /// Clock.
    pub clock: Clock,
    /// Period, ns.
    pub period_ns: u64,
    /// Lockstep: longest wait for the next state before the loop faults, ns.
    pub lockstep_timeout_ns: u64,
    /// Real-time set-up.
    pub realtime: RealtimeConfig,
}

/// Runs the control thread until `shared.stop` is set; the last command sent is zero torque.
/// Sets up the thread for real time and reports it through `on_rt`, then opens its ports with
/// `open` (on this thread) and runs; an error of `open` ends it.
pub fn run<P: PlantPort, T: TrackingPort, E>(
    core: ControlLoop,
    queues: LoopQueues,
    shared: Arc<LoopShared>,
    options: LoopOptions,
    open: impl FnOnce() -> Result<(P, T), E>,
    on_rt: impl FnOnce(RtReport),
) -> Result<(), E> {
    // Small allocations of this thread (iceoryx2's, one per published sample) come from the
    // daemon's static pool from now on (see rt_alloc).
    super::rt_alloc::pool_this_thread();
    let report = apply_to_current_thread(&options.realtime.request(), "the control loop");
    shared.fifo.store(u32::from(report.fifo), Ordering::Relaxed);
    shared
        .rt_bits
        .store(u32::from(report.bits()), Ordering::Relaxed);
    let spin_ns = if report.fifo {
        u64::from(options.realtime.spin_us) * 1000
    } else {
        0
    };
    on_rt(report);
    let (port, tracking) = open()?;
    let start_ns = monotonic_ns();
    let thread = LoopThread {
        plant: Plant {
            joints: core.joints(),
            port,
            last: JointState::default(),
            have_state: false,
            arrived_ns: start_ns,
        },
        core,
        tracking,
        queues,
        shared,
        period_s: options.period_ns as f64 * 1e-9,
    };
    match options.clock {
        Clock::Realtime => thread.cycle(Realtime::new(start_ns, options.period_ns, spin_ns)),
        Clock::Lockstep => thread.cycle(Lockstep::new(
            options.lockstep_timeout_ns,
            options.period_ns,
        )),
    }
    Ok(())
}

/// The loop's view of the plant: its port and the newest valid state read through it.
struct Plant<P> {
    port: P,
    joints: usize,
    /// The newest valid state.
    last: JointState,
    /// A valid state was read since the start (or since the plant fell silent).
    have_state: bool,
    /// When `last` arrived, monotonic ns.
    arrived_ns: u64,
}

/// What one or more reads of the plant found.
#[derive(Debug, Clone, Copy, Default)]
struct Arrival {
    /// A valid state arrived.
    fresh: bool,
    /// The last state that broke a rule.
    invalid: Option<ValidationError>,
}

impl<P: PlantPort> Plant<P> {
    /// Reads every state waiting: keeps the newest valid one, notes the last invalid one.
    fn drain(&mut self, arrival: &mut Arrival) {
        while let Ok(Some(received)) = self.port.receive_state() {
            match received {
                Ok(state) if state.count as usize == self.joints => {
                    self.last = state;
                    arrival.fresh = true;
                }
                Ok(_) => {
                    arrival.invalid = Some(ValidationError::Inconsistent {
                        field: "count",
                        rule: "must be the robot's number of joints",
                    })
                }
                Err(error) => arrival.invalid = Some(error),
            }
        }
    }

    /// Waits briefly (100 ms at most) for the plant's next valid state.
    fn wait_for_state(&mut self) {
        let deadline = monotonic_ns() + 100_000_000;
        let mut arrival = Arrival::default();
        while !arrival.fresh && monotonic_ns() < deadline {
            self.drain(&mut arrival);
            sleep_until_ns(monotonic_ns() + 20_000);
        }
    }
}

/// The control thread's state once its ports are open.
struct LoopThread<P, T> {
    core: ControlLoop,
    plant: Plant<P>,
    tracking: T,
    queues: LoopQueues,
    shared: Arc<LoopShared>,
    period_s: f64,
}

impl<P: PlantPort, T: TrackingPort> LoopThread<P, T> {
    /// Runs cycles paced by `clock` until the stop flag, then sends zero torque.
    fn cycle(mut self, mut clock: impl CycleClock) {
        let n = self.core.joints();
        let shared = Arc::clone(&self.shared);
        let mut cycle: u64 = 0;
        let mut answered = None;
        let mut sample = TrackingSample {
            count: n as u32,
            ..TrackingSample::default()
        };
        let mut command = JointCommand {
            count: n as u32,
            ..JointCommand::default()
        };
        while !shared.stop.load(Ordering::Relaxed) {
            let mut arrival = Arrival::default();
            let have_state = self.plant.have_state;
            let wake = clock.wait(&shared, have_state, || {
                self.plant.drain(&mut arrival);
                serve(&mut self.core, &mut self.queues, &shared);
                arrival.fresh || arrival.invalid.is_some()
            });
            let silent = match wake {
                Wake::Stop => break,
                Wake::Silent => true,
                Wake::Cycle => false,
            };
            let now = monotonic_ns();
            let plant = &mut self.plant;
            if arrival.fresh {
                plant.have_state = true;
                plant.arrived_ns = now;
            }
            if let Some(error) = arrival.invalid {
                self.core.reject(error);
            }
            // Taken once: a reset after it is possible.
            if shared.estop.swap(false, Ordering::Relaxed) {
                self.core.emergency_stop();
            }
            if !plant.have_state {
                // Nothing to control yet: publish nothing until the plant speaks.
                continue;
            }
            let state = plant.last;
            let step = clock.step_time(&state, arrival.fresh, plant.arrived_ns, now);
            let motion = if arrival.invalid.is_some() {
                self.core.last_sensed().unwrap_or(Motion::ZERO)
            } else {
                Motion {
                    q: state.q,
                    dq: state.dq,
                }
            };
            let sensed = Sensed {
                motion,
                age_ns: step.age_ns,
                // Compared with the previous state only when it is a new, valid one.
                stamp: (arrival.fresh && arrival.invalid.is_none()).then_some(StateStamp {
                    seq: state.seq,
                    sim_time_ns: state.sim_time_ns,
                }),
            };
            let tau = *self.core.update(step.time_s, self.period_s, &sensed);
            let stamp_ns = clock.stamp_ns(&state);
            command.seq = cycle;
            command.stamp_ns = stamp_ns;
            command.state_seq = state.seq;
            command.tau = tau;
            if plant.port.send_command(&command).is_err() {
                shared.command_failures.fetch_add(1, Ordering::Relaxed);
            }
            answered = Some(state.seq);
            let desired = self.core.desired();
            sample.seq = cycle;
            sample.stamp_ns = stamp_ns;
            sample.sim_time_ns = state.sim_time_ns;
            sample.state_seq = state.seq;
            sample.mode = self.core.mode().as_u32();
            sample.q_des = desired.q;
            sample.dq_des = desired.dq;
            sample.q = motion.q;
            sample.dq = motion.dq;
            sample.tau = tau;
            sample.phase = self.core.phase();
            sample.phase_estimate = self.core.phase_estimate();
            let _ = self.tracking.send_tracking(&sample);
            cycle += 1;
            serve(&mut self.core, &mut self.queues, &shared);
            shared.cycles.store(cycle, Ordering::Relaxed);
            shared.state_age_ns.store(step.age_ns, Ordering::Relaxed);
            shared
                .sim_time_ns
                .store(state.sim_time_ns, Ordering::Relaxed);
            if silent {
                // The plant stopped answering: this cycle faulted on the watchdog; from now on
                // the loop waits for the plant's next state (a restarted plant) without timing
                // out again, so a reset before the plant is back is not undone by a timeout.
                self.plant.have_state = false;
            }
            let ready = self.plant.have_state && self.core.fresh();
            shared.ready.store(u32::from(ready), Ordering::Relaxed);
            let follow = exoteach_control::FollowState::status(self.core.follow_state());
            shared.follow.store(follow.as_u32(), Ordering::Relaxed);
        }
        // Shutdown: zero torque for the plant's next step.
        clock.before_last_command(&mut self.plant, answered);
        command.seq = cycle;
        command.stamp_ns = monotonic_ns();
        command.state_seq = self.plant.last.seq;
        command.tau = [0.0; MAX_JOINTS];
        if self.plant.port.send_command(&command).is_err() {
            shared.command_failures.fetch_add(1, Ordering::Relaxed);
        }
        clock.after_last_command(&mut self.plant);
    }
}

/// Applies queued requests, hands out finished recordings, retired trajectories and new faults,
/// takes back empty buffers, and publishes the mode.
fn serve(core: &mut ControlLoop, queues: &mut LoopQueues, shared: &LoopShared) {
    while let Some(envelope) = queues.commands.take() {
        let result = core.apply(envelope.command);
        let _ = queues.replies.offer(Reply {
            id: envelope.id,
            result,
        });
    }
    if let Some(buffer) = queues.buffers.take() {
        // Only one recording buffer exists: the request thread returns the one it was handed.
        let _ = core.give_buffer(buffer);
    }
    if let Some(recording) = core.take_finished() {
        let _ = queues.finished.offer(recording);
    }
    while let Some(old) = core.take_retired() {
        // The queue holds far more than the loop ever retires between two drains; if it were
        // full, dropping here only decrements a count (the request thread holds a reference).
        let _ = queues.retired.offer(old);
    }
    if let Some(fault) = core.take_new_fault() {
        let _ = queues.faults.offer(fault);
    }
    let mode = core.mode();
    shared.mode.store(mode.as_u32(), Ordering::Relaxed);
    let (joint, rule) = core
        .fault()
        .map_or((-1, FaultRule::None), |f| (f.joint_code(), f.rule()));
    shared.fault_joint.store(joint, Ordering::Relaxed);
    shared.fault_rule.store(rule.as_u32(), Ordering::Relaxed);
    shared
        .recorded
        .store(core.recorded() as u64, Ordering::Relaxed);
}

//! The control thread: waits for the next cycle (absolute deadlines in realtime, the plant's next
//! state in lockstep), runs [`ControlLoop::update`], publishes the command and the tracking sample,
//! and exchanges requests, recordings and trajectories with the request thread through
//! preallocated queues. It takes no lock and allocates nothing once it runs.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicI32, AtomicU32, AtomicU64, Ordering};

use shared_types::ipc::{Ipc, IpcSettings};
use shared_types::time::Backoff;
use shared_types::{FaultRule, JointCommand, JointState, MAX_JOINTS, Mode, TrackingSample};

use super::clock::{Lateness, Ticker};
use super::config::RealtimeConfig;
use super::handoff::{Inbox, Outbox};
use super::rt::{RtReport, apply_to_current_thread};
use exoteach_control::Motion;
use exoteach_control::control_loop::{Command, ControlLoop, Fault, Sensed, SharedReference};
use exoteach_control::modes::Refusal;
use exoteach_control::recording::Recording;
use shared_types::Clock;
use shared_types::time::{monotonic_ns, sleep_until_ns};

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
    /// Age of the newest state at the last cycle, ns.
    pub state_age_ns: AtomicU64,
    /// Simulated time of the newest state, ns.
    pub sim_time_ns: AtomicU64,
    /// 1 once a valid joint state was read.
    pub ready: AtomicU32,
    /// 1 when the control thread obtained SCHED_FIFO.
    pub fifo: AtomicU32,
    /// The real-time set-up's bits ([`RtReport::bits`]).
    pub rt_bits: AtomicU32,
    /// Samples recorded by the teaching in progress.
    pub recorded: AtomicU64,
    /// Wake-up lateness (realtime).
    pub lateness: Lateness,
    /// Set by the daemon to stop the loop.
    pub stop: AtomicBool,
}

impl Default for LoopShared {
    fn default() -> Self {
        LoopShared {
            mode: AtomicU32::new(Mode::Idle.as_u32()),
            fault_joint: AtomicI32::new(-1),
            fault_rule: AtomicU32::new(FaultRule::None.as_u32()),
            cycles: AtomicU64::new(0),
            overruns: AtomicU64::new(0),
            state_age_ns: AtomicU64::new(0),
            sim_time_ns: AtomicU64::new(0),
            ready: AtomicU32::new(0),
            fifo: AtomicU32::new(0),
            rt_bits: AtomicU32::new(0),
            recorded: AtomicU64::new(0),
            lateness: Lateness::default(),
            stop: AtomicBool::new(false),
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
pub struct LoopPorts {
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
pub struct LoopOptions {
    /// Shared-memory instance.
    pub ipc: IpcSettings,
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
/// Returns the real-time report (once set up) through `on_rt`, then runs.
pub fn run(
    mut core: ControlLoop,
    ports: LoopPorts,
    shared: Arc<LoopShared>,
    options: LoopOptions,
    on_rt: impl FnOnce(RtReport),
) -> Result<(), String> {
    // Small allocations of this thread (iceoryx2's, one per published sample) come from the
    // daemon's static pool from now on (see rt_alloc).
    super::rt_alloc::pool_this_thread();
    let report = apply_to_current_thread(&options.realtime);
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
    let ipc = Ipc::new(&options.ipc, "exoteachd-loop").map_err(|e| e.to_string())?;
    let states = ipc
        .open_plant_state()
        .and_then(|s| s.subscriber())
        .map_err(|e| e.to_string())?;
    let commands = ipc
        .open_plant_command()
        .and_then(|s| s.publisher())
        .map_err(|e| e.to_string())?;
    let tracking = ipc
        .open_tracking()
        .and_then(|s| s.publisher())
        .map_err(|e| e.to_string())?;
    let n = core.joints();
    let period_s = options.period_ns as f64 * 1e-9;
    let start_ns = monotonic_ns();
    let mut ticker = Ticker::new(start_ns, options.period_ns, spin_ns);
    let mut cycle: u64 = 0;
    let mut last_state = JointState::default();
    let mut have_state = false;
    let mut answered = None;
    let mut last_state_ns = start_ns;
    let mut tracking_sample = TrackingSample {
        count: n as u32,
        ..TrackingSample::default()
    };
    let mut command = JointCommand {
        count: n as u32,
        ..JointCommand::default()
    };
    while !shared.stop.load(Ordering::Relaxed) {
        // Wait for this cycle's state.
        let mut fresh = false;
        let mut invalid = None;
        let mut silent = false;
        match options.clock {
            Clock::Realtime => {
                let tick = ticker.wait();
                shared.lateness.record(tick.lateness_ns);
                if tick.missed > 0 {
                    shared.overruns.fetch_add(tick.missed, Ordering::Relaxed);
                }
                drain_states(&states, n, &mut last_state, &mut fresh, &mut invalid);
                serve(&mut core, &ports, &shared);
            }
            Clock::Lockstep => {
                let wait_start = monotonic_ns();
                let mut backoff = Backoff::new();
                loop {
                    drain_states(&states, n, &mut last_state, &mut fresh, &mut invalid);
                    serve(&mut core, &ports, &shared);
                    if fresh || invalid.is_some() || shared.stop.load(Ordering::Relaxed) {
                        break;
                    }
                    let now = monotonic_ns();
                    if have_state && now - wait_start > options.lockstep_timeout_ns {
                        shared.overruns.fetch_add(1, Ordering::Relaxed);
                        silent = true;
                        break;
                    }
                    // The plant answers within microseconds while it runs: yield (no spinning:
                    // the plant may share this CPU), then sleep ever longer (1 ms once it has
                    // been silent for 5 ms: no plant yet, a dead one, or a paused simulation).
                    backoff.wait();
                }
                if shared.stop.load(Ordering::Relaxed) {
                    break;
                }
                if !have_state && !fresh && invalid.is_none() {
                    continue;
                }
            }
        }
        let now = monotonic_ns();
        if fresh {
            have_state = true;
            last_state_ns = now;
        }
        if let Some(error) = invalid {
            core.reject(error);
        }
        if !have_state {
            // Nothing to control yet: publish nothing until the plant speaks.
            continue;
        }
        let (time, age_ns) = match options.clock {
            // Lockstep: simulated time; a state is either this cycle's (age 0) or the plant fell
            // silent for longer than the timeout (the watchdog sees that time).
            Clock::Lockstep => (
                last_state.sim_time_ns as f64 * 1e-9,
                if fresh { 0 } else { now - last_state_ns },
            ),
            // Realtime: from the plant's stamp (which includes the hand-off), but never younger
            // than the moment the state arrived: a stamp in the future (a wrong clock, a bug, any
            // local process) must not switch the watchdog off.
            Clock::Realtime => (
                (now - start_ns) as f64 * 1e-9,
                now.saturating_sub(last_state.stamp_ns.min(last_state_ns)),
            ),
        };
        let motion = if invalid.is_some() {
            core.last_sensed().unwrap_or(Motion::ZERO)
        } else {
            Motion {
                q: last_state.q,
                dq: last_state.dq,
            }
        };
        let sensed = Sensed { motion, age_ns };
        let tau = *core.update(time, period_s, &sensed);
        let stamp_ns = match options.clock {
            Clock::Lockstep => last_state.sim_time_ns,
            Clock::Realtime => monotonic_ns(),
        };
        command.seq = cycle;
        command.stamp_ns = stamp_ns;
        command.state_seq = last_state.seq;
        command.tau = tau;
        let _ = commands.send(&command);
        answered = Some(last_state.seq);
        let desired = core.desired();
        tracking_sample.seq = cycle;
        tracking_sample.stamp_ns = stamp_ns;
        tracking_sample.sim_time_ns = last_state.sim_time_ns;
        tracking_sample.state_seq = last_state.seq;
        tracking_sample.mode = core.mode().as_u32();
        tracking_sample.q_des = desired.q;
        tracking_sample.dq_des = desired.dq;
        tracking_sample.q = motion.q;
        tracking_sample.dq = motion.dq;
        tracking_sample.tau = tau;
        let _ = tracking.send(&tracking_sample);
        cycle += 1;
        serve(&mut core, &ports, &shared);
        shared.cycles.store(cycle, Ordering::Relaxed);
        shared.state_age_ns.store(age_ns, Ordering::Relaxed);
        shared
            .sim_time_ns
            .store(last_state.sim_time_ns, Ordering::Relaxed);
        if silent {
            // The plant stopped answering: this cycle faulted on the watchdog; from now on the
            // loop waits for the plant's next state (a restarted plant) without timing out again,
            // so a reset before the plant is back is not undone by another timeout.
            have_state = false;
        }
        shared.ready.store(u32::from(have_state), Ordering::Relaxed);
    }
    // Shutdown: zero torque for the plant's next step. In lockstep it must answer the plant's
    // newest state, which may still be on its way: wait for it (briefly), then answer it and wait
    // for the state after it, so that the command is read before this publisher goes away.
    let wait_for_state = |last: &mut JointState| {
        let deadline = monotonic_ns() + 100_000_000;
        let (mut fresh, mut invalid) = (false, None);
        while !fresh && monotonic_ns() < deadline {
            drain_states(&states, n, last, &mut fresh, &mut invalid);
            sleep_until_ns(monotonic_ns() + 20_000);
        }
    };
    if options.clock == Clock::Lockstep && have_state && answered == Some(last_state.seq) {
        wait_for_state(&mut last_state);
    }
    command.seq = cycle;
    command.stamp_ns = monotonic_ns();
    command.state_seq = last_state.seq;
    command.tau = [0.0; MAX_JOINTS];
    let _ = commands.send(&command);
    match options.clock {
        Clock::Lockstep if have_state => wait_for_state(&mut last_state),
        _ => sleep_until_ns(monotonic_ns() + 2 * options.period_ns),
    }
    Ok(())
}

/// Keeps the newest valid state of the subscriber's queue; notes an invalid one.
fn drain_states(
    states: &shared_types::ipc::StateSubscriber,
    n: usize,
    last: &mut JointState,
    fresh: &mut bool,
    invalid: &mut Option<shared_types::ValidationError>,
) {
    while let Ok(Some(received)) = states.receive() {
        match received {
            Ok(state) if state.count as usize == n => {
                *last = state;
                *fresh = true;
            }
            Ok(_) => {
                *invalid = Some(shared_types::ValidationError::Inconsistent {
                    field: "count",
                    rule: "must be the robot's number of joints",
                })
            }
            Err(error) => *invalid = Some(error),
        }
    }
}

/// Applies queued requests, hands out finished recordings, retired trajectories and new faults,
/// takes back empty buffers, and publishes the mode.
fn serve(core: &mut ControlLoop, ports: &LoopPorts, shared: &LoopShared) {
    while let Some(envelope) = ports.commands.take() {
        let result = core.apply(envelope.command);
        let _ = ports.replies.offer(Reply {
            id: envelope.id,
            result,
        });
    }
    if let Some(buffer) = ports.buffers.take() {
        // Only one recording buffer exists: the request thread returns the one it was handed.
        let _ = core.give_buffer(buffer);
    }
    if let Some(recording) = core.take_finished() {
        let _ = ports.finished.offer(recording);
    }
    while let Some(old) = core.take_retired() {
        // The queue holds far more than the loop ever retires between two drains; if it were
        // full, dropping here only decrements a count (the request thread holds a reference).
        let _ = ports.retired.offer(old);
    }
    if let Some(fault) = core.take_new_fault() {
        let _ = ports.faults.offer(fault);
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

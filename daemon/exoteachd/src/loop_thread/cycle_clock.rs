//! How the control thread is paced: on absolute deadlines of the wall clock ([`Realtime`]), or
//! on the plant's states, one cycle per state, in simulated time ([`Lockstep`]).

use std::sync::atomic::Ordering;

use shared_types::JointState;
use shared_types::ticker::Ticker;
use shared_types::time::{Backoff, monotonic_ns, sleep_until_ns};

use super::{LoopShared, Plant};
use crate::ports::PlantPort;

/// How a wait for the next cycle ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Wake {
    /// Run the cycle.
    Cycle,
    /// Run the cycle on the old state: the plant kept silent past the lockstep timeout.
    Silent,
    /// Stop the loop.
    Stop,
}

/// The time a cycle runs at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct StepTime {
    /// Loop time, s.
    pub(super) time_s: f64,
    /// Age of the state the cycle runs on, ns (what the watchdog checks).
    pub(super) age_ns: u64,
}

/// A clock strategy of the control thread.
pub(super) trait CycleClock {
    /// Waits until the next cycle may run. `poll` reads the plant and serves the request queues;
    /// it says whether a state (valid or not) arrived. `have_state`: the loop has one to run on.
    fn wait(&mut self, shared: &LoopShared, have_state: bool, poll: impl FnMut() -> bool) -> Wake;

    /// The time of a cycle at `now_ns` on `state`, which arrived at `arrived_ns` (this cycle if
    /// `fresh`).
    fn step_time(&self, state: &JointState, fresh: bool, arrived_ns: u64, now_ns: u64) -> StepTime;

    /// The stamp of the command and the tracking sample answering `state`.
    fn stamp_ns(&self, state: &JointState) -> u64;

    /// Before the last command (zero torque) at shutdown.
    fn before_last_command<P: PlantPort>(&self, plant: &mut Plant<P>, answered: Option<u64>);

    /// After the last command, so that the plant reads it before the port goes away.
    fn after_last_command<P: PlantPort>(&self, plant: &mut Plant<P>);
}

/// Absolute deadlines `start + k * period` of the monotonic clock; the loop runs on the newest
/// state it has, whose age is the wall time since it was stamped.
#[derive(Debug)]
pub(super) struct Realtime {
    ticker: Ticker,
    start_ns: u64,
    period_ns: u64,
}

impl Realtime {
    /// Deadlines every `period_ns` from `start_ns`, spinning the last `spin_ns` of each.
    pub(super) fn new(start_ns: u64, period_ns: u64, spin_ns: u64) -> Realtime {
        Realtime {
            ticker: Ticker::new(start_ns, period_ns, spin_ns),
            start_ns,
            period_ns,
        }
    }
}

impl CycleClock for Realtime {
    fn wait(
        &mut self,
        shared: &LoopShared,
        _have_state: bool,
        mut poll: impl FnMut() -> bool,
    ) -> Wake {
        let tick = self.ticker.wait();
        shared.lateness.record(tick.lateness_ns);
        if tick.missed > 0 {
            shared.overruns.fetch_add(tick.missed, Ordering::Relaxed);
        }
        poll();
        Wake::Cycle
    }

    fn step_time(
        &self,
        state: &JointState,
        _fresh: bool,
        arrived_ns: u64,
        now_ns: u64,
    ) -> StepTime {
        StepTime {
            time_s: (now_ns - self.start_ns) as f64 * 1e-9,
            // From the plant's stamp (which includes the hand-off), but never younger than the
            // moment the state arrived: a stamp in the future (a wrong clock, a bug, any local
            // process) must not switch the watchdog off.
            age_ns: now_ns.saturating_sub(state.stamp_ns.min(arrived_ns)),
        }
    }

    fn stamp_ns(&self, _state: &JointState) -> u64 {
        monotonic_ns()
    }

    fn before_last_command<P: PlantPort>(&self, _plant: &mut Plant<P>, _answered: Option<u64>) {}

    fn after_last_command<P: PlantPort>(&self, _plant: &mut Plant<P>) {
        sleep_until_ns(monotonic_ns() + 2 * self.period_ns);
    }
}

/// One cycle per state of the plant, at the state's simulated time; a plant silent for longer
/// than the timeout gets one cycle on its old state (the watchdog sees that age).
#[derive(Debug)]
pub(super) struct Lockstep {
    timeout_ns: u64,
    period_ns: u64,
}

impl Lockstep {
    /// Waits of at most `timeout_ns` for a state once the loop has one.
    pub(super) fn new(timeout_ns: u64, period_ns: u64) -> Lockstep {
        Lockstep {
            timeout_ns,
            period_ns,
        }
    }
}

impl CycleClock for Lockstep {
    fn wait(
        &mut self,
        shared: &LoopShared,
        have_state: bool,
        mut poll: impl FnMut() -> bool,
    ) -> Wake {
        let wait_start = monotonic_ns();
        let mut backoff = Backoff::new();
        let mut wake = Wake::Cycle;
        // The emergency stop wakes the loop even when no plant speaks.
        while !poll()
            && !shared.stop.load(Ordering::Relaxed)
            && !shared.estop.load(Ordering::Relaxed)
        {
            if have_state && monotonic_ns() - wait_start > self.timeout_ns {
                shared.overruns.fetch_add(1, Ordering::Relaxed);
                wake = Wake::Silent;
                break;
            }
            // The plant answers within microseconds while it runs: yield (no spinning: the
            // plant may share this CPU), then sleep ever longer (1 ms once it has been silent
            // for 5 ms: no plant yet, a dead one, or a paused simulation).
            backoff.wait();
        }
        if shared.stop.load(Ordering::Relaxed) {
            Wake::Stop
        } else {
            wake
        }
    }

    fn step_time(&self, state: &JointState, fresh: bool, arrived_ns: u64, now_ns: u64) -> StepTime {
        StepTime {
            time_s: state.sim_time_ns as f64 * 1e-9,
            age_ns: if fresh {
                0
            } else {
                now_ns.saturating_sub(arrived_ns)
            },
        }
    }

    fn stamp_ns(&self, state: &JointState) -> u64 {
        // Simulated time: a lockstep run is bit-identical on any machine.
        state.sim_time_ns
    }

    fn before_last_command<P: PlantPort>(&self, plant: &mut Plant<P>, answered: Option<u64>) {
        // The last command must answer the plant's newest state, which may still be on its way.
        if plant.have_state && answered == Some(plant.last.seq) {
            plant.wait_for_state();
        }
    }

    fn after_last_command<P: PlantPort>(&self, plant: &mut Plant<P>) {
        if plant.have_state {
            plant.wait_for_state();
        } else {
            sleep_until_ns(monotonic_ns() + 2 * self.period_ns);
        }
    }
}

//! The plant's drive, like a real motor drive: the newest valid command and interaction torque,
//! invalid ones dropped and counted, anything older than the timeout replaced by zero torque, the
//! torques saturated at the effort limits (ages per clock: sim-plant/README.md).

use shared_types::ipc::Checked;
use shared_types::{InteractionTorque, JointCommand, MAX_JOINTS};

/// A stamp further than this in the future is invalid (all processes share CLOCK_MONOTONIC).
const MAX_FUTURE_NS: u64 = 1_000_000;

/// Why a message was not taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// It broke a validation rule (including a joint count other than the robot's).
    Invalid,
    /// It answers an older state (lockstep: any; realtime: older than the allowed lag).
    Stale,
}

/// Counts of what the drive saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DriveCounters {
    /// Commands taken.
    pub commands: u64,
    /// Commands dropped as invalid.
    pub invalid_commands: u64,
    /// Commands dropped as answering an older state (lockstep) or one too old (realtime).
    pub stale_commands: u64,
    /// Steps run with zero command torque because there was no command younger than the timeout.
    pub command_timeouts: u64,
    /// Interaction torques taken.
    pub interactions: u64,
    /// Interaction torques dropped as invalid.
    pub invalid_interactions: u64,
    /// Interaction torques dropped as answering an older state (lockstep, hand in the loop).
    pub stale_interactions: u64,
}

#[derive(Debug, Clone, Copy)]
struct Held {
    tau: [f64; MAX_JOINTS],
    at: u64,
}

/// The torque selection of the plant.
#[derive(Debug, Clone)]
pub struct Drive {
    n: usize,
    effort: [f64; MAX_JOINTS],
    timeout: u64,
    realtime: bool,
    max_state_lag: u64,
    hand_in_loop: bool,
    command: Option<Held>,
    interaction: Option<Held>,
    /// What the drive saw.
    pub counters: DriveCounters,
}

impl Drive {
    /// A drive for `effort.len()` joints (effort limits in N m; 0 or non-finite: no saturation)
    /// with `timeout` in ns (realtime) or steps (lockstep).
    pub fn new(effort: &[f64], timeout: u64, realtime: bool) -> Self {
        let mut limits = [f64::INFINITY; MAX_JOINTS];
        for (l, &e) in limits.iter_mut().zip(effort) {
            if e.is_finite() && e > 0.0 {
                *l = e;
            }
        }
        Drive {
            n: effort.len(),
            effort: limits,
            timeout,
            realtime,
            max_state_lag: u64::MAX,
            hand_in_loop: false,
            command: None,
            interaction: None,
            counters: DriveCounters::default(),
        }
    }

    /// Lockstep: the interaction torque must answer the current state, as a command does (the
    /// plant waits for both before it integrates a step). No effect in realtime.
    pub fn with_hand_in_loop(mut self) -> Self {
        self.hand_in_loop = !self.realtime;
        self
    }

    /// Realtime: refuses commands answering a state more than `steps` behind the newest one
    /// (lockstep always wants the current state).
    pub fn with_max_state_lag(mut self, steps: u64) -> Self {
        self.max_state_lag = steps;
        self
    }

    /// Whether interaction torques must answer the current state (see [`Drive::with_hand_in_loop`]).
    pub fn hand_in_loop(&self) -> bool {
        self.hand_in_loop
    }

    fn usable(&self, count: u32, stamp_ns: u64, now: u64) -> bool {
        count as usize == self.n && !(self.realtime && stamp_ns > now.saturating_add(MAX_FUTURE_NS))
    }

    /// Checks a command read at `now` (ns; unused in lockstep) while the newest state is `step`:
    /// it answers no future state, in lockstep state `step` itself, in realtime one at most the
    /// allowed lag behind; a usable command becomes the newest, anything else is counted and
    /// dropped.
    pub fn offer_command(
        &mut self,
        msg: Checked<JointCommand>,
        now: u64,
        step: u64,
    ) -> Result<(), Rejection> {
        let command = match msg {
            Ok(c) if self.usable(c.count, c.stamp_ns, now) && c.state_seq <= step => c,
            _ => {
                self.counters.invalid_commands += 1;
                return Err(Rejection::Invalid);
            }
        };
        let lag = step - command.state_seq;
        if (!self.realtime && lag > 0) || lag > self.max_state_lag {
            self.counters.stale_commands += 1;
            return Err(Rejection::Stale);
        }
        let mut tau = [0.0; MAX_JOINTS];
        for i in 0..self.n {
            tau[i] = command.tau[i].clamp(-self.effort[i], self.effort[i]);
        }
        let at = if self.realtime {
            command.stamp_ns
        } else {
            command.state_seq
        };
        self.command = Some(Held { tau, at });
        self.counters.commands += 1;
        Ok(())
    }

    /// Checks an interaction torque read at `now` (ns, or the step in lockstep); a usable one
    /// becomes the newest.
    pub fn offer_interaction(
        &mut self,
        msg: Checked<InteractionTorque>,
        now: u64,
    ) -> Result<(), Rejection> {
        match msg {
            Ok(h) if self.hand_in_loop && h.state_seq < now && h.count as usize == self.n => {
                self.counters.stale_interactions += 1;
                Err(Rejection::Stale)
            }
            Ok(h)
                if self.usable(h.count, h.stamp_ns, now)
                    && !(self.hand_in_loop && h.state_seq > now) =>
            {
                let at = if self.realtime { h.stamp_ns } else { now };
                // Any local process can write this port: bound the push to the joint's effort
                // limit, so that a wild value cannot blow the integration up.
                let mut tau = [0.0; MAX_JOINTS];
                for i in 0..self.n {
                    tau[i] = h.tau[i].clamp(-self.effort[i], self.effort[i]);
                }
                self.interaction = Some(Held { tau, at });
                self.counters.interactions += 1;
                Ok(())
            }
            _ => {
                self.counters.invalid_interactions += 1;
                Err(Rejection::Invalid)
            }
        }
    }

    fn fresh(&self, held: &Option<Held>, now: u64) -> Option<[f64; MAX_JOINTS]> {
        held.filter(|h| now.saturating_sub(h.at) <= self.timeout)
            .map(|h| h.tau)
    }

    /// The torques for the step starting at `now` (ns, or the step in lockstep): `command` gets the
    /// (saturated) command torque, `total` the command plus the interaction torque.
    pub fn torques(&mut self, now: u64, command: &mut [f64], total: &mut [f64]) {
        let cmd = self.fresh(&self.command, now);
        if cmd.is_none() {
            self.counters.command_timeouts += 1;
        }
        let cmd = cmd.unwrap_or([0.0; MAX_JOINTS]);
        let human = self
            .fresh(&self.interaction, now)
            .unwrap_or([0.0; MAX_JOINTS]);
        for i in 0..self.n {
            command[i] = cmd[i];
            total[i] = cmd[i] + human[i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::Validate;
    use shared_types::plant::joint_array;

    fn cmd(tau: &[f64], stamp_ns: u64, state_seq: u64) -> Checked<JointCommand> {
        Ok(JointCommand::new(0, stamp_ns, state_seq, tau).unwrap())
    }

    fn torques(d: &mut Drive, now: u64) -> (Vec<f64>, Vec<f64>) {
        let (mut c, mut t) = (vec![0.0; d.n], vec![0.0; d.n]);
        d.torques(now, &mut c, &mut t);
        (c, t)
    }

    #[test]
    fn realtime_command_times_out_to_zero_torque() {
        let mut d = Drive::new(&[10.0, 10.0], 50_000_000, true);
        assert_eq!(torques(&mut d, 1_000).0, [0.0, 0.0], "no command yet: zero");
        d.offer_command(cmd(&[1.0, -2.0], 1_000_000_000, 0), 1_000_000_000, 0)
            .unwrap();
        assert_eq!(
            torques(&mut d, 1_050_000_000).0,
            [1.0, -2.0],
            "exactly at the timeout: kept"
        );
        assert_eq!(torques(&mut d, 1_050_000_001).0, [0.0, 0.0], "older: zero");
        assert_eq!(d.counters.command_timeouts, 2);
    }

    #[test]
    fn invalid_commands_are_dropped_and_counted_never_applied() {
        let mut d = Drive::new(&[10.0, 10.0], 50, false);
        d.offer_command(cmd(&[1.0, 1.0], 0, 3), 0, 3).unwrap();
        let mut nan = cmd(&[1.0, 1.0], 0, 3).unwrap();
        nan.tau[1] = f64::NAN;
        let bad = [
            nan.validate().map(|()| nan),
            cmd(&[5.0], 0, 3),      // wrong joint count
            cmd(&[5.0, 5.0], 0, 4), // answers a future state
        ];
        for msg in bad {
            assert_eq!(d.offer_command(msg, 0, 3), Err(Rejection::Invalid));
        }
        assert_eq!(
            d.offer_command(cmd(&[7.0, 7.0], 0, 2), 0, 3),
            Err(Rejection::Stale)
        );
        assert_eq!(torques(&mut d, 3).0, [1.0, 1.0]);
        assert_eq!(
            (
                d.counters.invalid_commands,
                d.counters.stale_commands,
                d.counters.commands
            ),
            (3, 1, 1)
        );

        // Realtime: a stamp from the future is invalid.
        let mut d = Drive::new(&[10.0], 50, true);
        assert_eq!(
            d.offer_command(cmd(&[1.0], 10_000_000, 0), 0, 0),
            Err(Rejection::Invalid)
        );
    }

    #[test]
    fn realtime_commands_answering_a_state_older_than_the_lag_are_refused() {
        let mut d = Drive::new(&[10.0], 50_000_000, true).with_max_state_lag(5);
        let now = 1_000_000_000;
        // The newest state is 100: a command for 95 is taken, one for 94 is stale however fresh
        // its stamp, one for 101 (not yet published) is invalid.
        assert_eq!(d.offer_command(cmd(&[1.0], now, 95), now, 100), Ok(()));
        assert_eq!(
            d.offer_command(cmd(&[2.0], now, 94), now, 100),
            Err(Rejection::Stale)
        );
        assert_eq!(
            d.offer_command(cmd(&[3.0], now, 101), now, 100),
            Err(Rejection::Invalid)
        );
        assert_eq!(torques(&mut d, now).0, [1.0]);
        assert_eq!(
            (
                d.counters.commands,
                d.counters.stale_commands,
                d.counters.invalid_commands
            ),
            (1, 1, 1)
        );
        // The commands a daemon keeps sending for its last state (stale data) are all refused:
        // the one taken times out to zero.
        for k in 0..100 {
            let at = now + k * 1_000_000;
            let _ = d.offer_command(cmd(&[4.0], at, 95), at, 101 + k);
        }
        assert_eq!(d.counters.stale_commands, 101);
        assert_eq!(torques(&mut d, now + 51_000_000).0, [0.0]);
    }

    #[test]
    fn commands_and_interaction_saturate_at_the_effort_limit_and_add() {
        let mut d = Drive::new(&[2.0, 0.0], 10, false);
        d.offer_command(cmd(&[5.0, 100.0], 0, 0), 0, 0).unwrap();
        let (tau, count) = joint_array(&[0.5, -0.5]).unwrap();
        d.offer_interaction(
            Ok(InteractionTorque {
                count,
                tau,
                ..InteractionTorque::default()
            }),
            0,
        )
        .unwrap();
        let (c, t) = torques(&mut d, 0);
        assert_eq!(c, [2.0, 100.0], "effort 0 means no limit");
        assert_eq!(t, [2.5, 99.5]);
        // A wild push from another process is bounded by the effort limit too.
        let (tau, count) = joint_array(&[50.0, -1.0e12]).unwrap();
        d.offer_interaction(
            Ok(InteractionTorque {
                seq: 1,
                count,
                tau,
                ..InteractionTorque::default()
            }),
            0,
        )
        .unwrap();
        assert_eq!(torques(&mut d, 0).1, [4.0, 100.0 - 1.0e12]);
        // Lockstep: the interaction ages in steps.
        assert_eq!(torques(&mut d, 11).1, [0.0, 0.0]);
        let mut bad = InteractionTorque {
            count: 2,
            ..InteractionTorque::default()
        };
        bad.tau[0] = f64::INFINITY;
        assert_eq!(
            d.offer_interaction(bad.validate().map(|()| bad), 0),
            Err(Rejection::Invalid)
        );
        assert_eq!(d.counters.invalid_interactions, 1);
    }

    fn hand(tau: f64, state_seq: u64) -> Checked<InteractionTorque> {
        let (tau, count) = joint_array(&[tau]).unwrap();
        Ok(InteractionTorque {
            state_seq,
            count,
            tau,
            ..InteractionTorque::default()
        })
    }

    #[test]
    fn a_hand_in_the_loop_must_answer_the_current_state() {
        let mut d = Drive::new(&[10.0], 50, false).with_hand_in_loop();
        assert!(d.hand_in_loop());
        assert_eq!(d.offer_interaction(hand(1.0, 4), 5), Err(Rejection::Stale));
        assert_eq!(
            d.offer_interaction(hand(1.0, 6), 5),
            Err(Rejection::Invalid),
            "a torque for a state not yet published"
        );
        assert_eq!(torques(&mut d, 5).1, [0.0], "neither was taken");
        assert_eq!(d.offer_interaction(hand(3.0, 5), 5), Ok(()));
        assert_eq!(torques(&mut d, 5).1, [3.0]);
        assert_eq!(
            (
                d.counters.stale_interactions,
                d.counters.invalid_interactions,
                d.counters.interactions
            ),
            (1, 1, 1)
        );
        // Without the hand in the loop any state_seq is taken; realtime never has it.
        let mut d = Drive::new(&[10.0], 50, false);
        assert_eq!(d.offer_interaction(hand(1.0, 99), 5), Ok(()));
        assert!(
            !Drive::new(&[10.0], 50, true)
                .with_hand_in_loop()
                .hand_in_loop()
        );
    }
}

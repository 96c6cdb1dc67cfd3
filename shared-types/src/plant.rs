//! The plant's messages: joint states (plant -> daemon), joint commands (daemon -> plant) and the
//! human's interaction torques (teacher -> plant).

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;

use crate::MAX_JOINTS;
use crate::validate::{Validate, ValidationError, finite, joint_count};

/// The plant's state after a step, published every step on `plant/state`.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("exoteach::JointState")
)]
#[repr(C)]
pub struct JointState {
    /// Step number k (0 = the initial state before any step).
    pub seq: u64,
    /// `CLOCK_MONOTONIC` when the state was published, ns.
    pub stamp_ns: u64,
    /// Simulated time of the state, ns (k * dt).
    pub sim_time_ns: u64,
    /// Number of joints used.
    pub count: u32,
    /// The plant's deadline overruns so far (realtime clock; saturates), 0 in lockstep.
    pub overruns: u32,
    /// Joint positions, rad.
    pub q: [f64; MAX_JOINTS],
    /// Joint velocities, rad/s.
    pub dq: [f64; MAX_JOINTS],
    /// The commanded torque the plant applied over the step that led to this state (after the
    /// command timeout and effort saturation), N m; 0 for the initial state.
    pub tau_applied: [f64; MAX_JOINTS],
}

impl Validate for JointState {
    fn validate(&self) -> Result<(), ValidationError> {
        let n = joint_count(self.count, "count")?;
        finite(&self.q[..n], "q")?;
        finite(&self.dq[..n], "dq")?;
        finite(&self.tau_applied[..n], "tau_applied")
    }
}

/// Declares a message of joint torques for the plant. [`JointCommand`] and [`InteractionTorque`]
/// share one layout and one rule (`count` in 1..=[`MAX_JOINTS`], `tau` finite within `count`)
/// but are two services' types, each with its own iceoryx2 type name; the docs of `seq`,
/// `stamp_ns` and `state_seq` say what each sender puts there.
macro_rules! torque_message {
    (
        $(#[$doc:meta])*
        $name:ident as $type_name:literal {
            $(#[$seq:meta])* seq,
            $(#[$stamp_ns:meta])* stamp_ns,
            $(#[$state_seq:meta])* state_seq,
        }
    ) => {
        $(#[$doc])*
        #[derive(Debug, Default, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "ipc", derive(ZeroCopySend), type_name($type_name))]
        #[repr(C)]
        pub struct $name {
            $(#[$seq])*
            pub seq: u64,
            $(#[$stamp_ns])*
            pub stamp_ns: u64,
            $(#[$state_seq])*
            pub state_seq: u64,
            /// Number of joints used.
            pub count: u32,
            /// Padding (write 0).
            pub pad0: u32,
            /// Joint torques, N m.
            pub tau: [f64; MAX_JOINTS],
        }

        impl Validate for $name {
            fn validate(&self) -> Result<(), ValidationError> {
                let n = joint_count(self.count, "count")?;
                finite(&self.tau[..n], "tau")
            }
        }

        impl $name {
            /// A message carrying the torques `tau` (N m, one per joint: `count` is its
            /// length); `None` for more than [`MAX_JOINTS`].
            pub fn new(seq: u64, stamp_ns: u64, state_seq: u64, tau: &[f64]) -> Option<Self> {
                let (tau, count) = joint_array(tau)?;
                Some(Self {
                    seq,
                    stamp_ns,
                    state_seq,
                    count,
                    pad0: 0,
                    tau,
                })
            }
        }
    };
}

torque_message! {
    /// A torque command from the daemon, on `plant/command`.
    JointCommand as "exoteach::JointCommand" {
        /// The daemon's command counter.
        seq,
        /// `CLOCK_MONOTONIC` when the command was written, ns (the plant's realtime command timeout
        /// measures the age from it); in lockstep the simulated time of the state it answers, so
        /// that lockstep runs are bit-identical.
        stamp_ns,
        /// The `JointState::seq` this command answers (lockstep: the plant integrates step k only
        /// with a command whose `state_seq` is k).
        state_seq,
    }
}

torque_message! {
    /// The human's hand on the exoskeleton, as joint torques, on `plant/interaction`.
    InteractionTorque as "exoteach::InteractionTorque" {
        /// The teacher's message counter.
        seq,
        /// `CLOCK_MONOTONIC` when written, ns.
        stamp_ns,
        /// The `JointState::seq` the hand reacted to (lockstep, with the plant's
        /// `wait_for_interaction`: the plant integrates step k only with a torque whose `state_seq`
        /// is k; otherwise informative).
        state_seq,
    }
}

/// Copies `values` into a zero-filled joint array and returns it with its count; `None` when there
/// are more than [`MAX_JOINTS`] values.
pub fn joint_array(values: &[f64]) -> Option<([f64; MAX_JOINTS], u32)> {
    if values.len() > MAX_JOINTS {
        return None;
    }
    let mut out = [0.0; MAX_JOINTS];
    out[..values.len()].copy_from_slice(values);
    Some((out, values.len() as u32))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(count: u32) -> JointState {
        JointState {
            count,
            ..JointState::default()
        }
    }

    #[test]
    fn counts_outside_1_to_max_joints_are_rejected() {
        assert!(state(1).validate().is_ok());
        assert!(state(MAX_JOINTS as u32).validate().is_ok());
        for bad in [0, MAX_JOINTS as u32 + 1, u32::MAX] {
            assert_eq!(
                state(bad).validate(),
                Err(ValidationError::OutOfRange {
                    field: "count",
                    value: u64::from(bad),
                    min: 1,
                    max: MAX_JOINTS as u64
                })
            );
        }
    }

    #[test]
    fn non_finite_values_are_rejected_only_within_count() {
        let mut s = state(3);
        s.dq[2] = f64::NAN;
        assert_eq!(
            s.validate(),
            Err(ValidationError::NonFinite {
                field: "dq",
                index: 2
            })
        );
        let mut s = state(3);
        s.q[5] = f64::INFINITY; // beyond count: ignored
        assert!(s.validate().is_ok());

        let mut c = JointCommand {
            count: 4,
            ..JointCommand::default()
        };
        c.tau[3] = f64::NEG_INFINITY;
        assert_eq!(
            c.validate(),
            Err(ValidationError::NonFinite {
                field: "tau",
                index: 3
            })
        );
        let mut h = InteractionTorque {
            count: 2,
            ..InteractionTorque::default()
        };
        assert!(h.validate().is_ok());
        h.tau[0] = f64::NAN;
        assert_eq!(
            h.validate(),
            Err(ValidationError::NonFinite {
                field: "tau",
                index: 0
            })
        );
    }

    #[test]
    fn joint_array_zero_fills_and_bounds() {
        let (a, n) = joint_array(&[1.0, 2.0]).unwrap();
        assert_eq!(n, 2);
        assert_eq!(&a[..3], &[1.0, 2.0, 0.0]);
        assert!(joint_array(&[0.0; MAX_JOINTS + 1]).is_none());
        // The torque messages' constructor: count from the slice, the rest zero, bounded alike.
        let c = JointCommand::new(7, 8, 9, &[1.5, -2.5]).unwrap();
        assert_eq!((c.seq, c.stamp_ns, c.state_seq, c.count), (7, 8, 9, 2));
        assert_eq!(&c.tau[..3], &[1.5, -2.5, 0.0]);
        assert!(c.validate().is_ok());
        assert!(InteractionTorque::new(0, 0, 0, &[0.0; MAX_JOINTS + 1]).is_none());
    }
}

//! Control laws and safety checks: pure, allocation-free, called from the control loop.
//!
//! Every real-time function here works on fixed-size arrays ([`JointVec`]) plus a joint count fixed
//! when the object is configured, never allocates, never panics and does no I/O. Configuration
//! (serde structs with `deny_unknown_fields`, validated into fixed-size forms) is separate from the
//! real-time calls, in the style of ros2_control.
//!
//! - [`pid`]: PD with gravity compensation, PID with anti-windup, filtered derivative, saturation.
//! - [`lowpass`]: the first-order low-pass filter of the measured velocity.
//! - [`minjerk`]: the minimum-jerk approach segment played before a skill's trajectory.
//! - [`safety`]: position, velocity, non-finite and watchdog checks, and the fault torque.
//! - [`modes`]: the table of allowed mode transitions.
//! - [`control_loop`]: the step itself, [`ControlLoop::update`], and the mode with its data.
//! - [`recording`]: the preallocated teach recording.
//! - [`follow`]: following the wearer (phase filter, pace, stiffness schedule, yield).
#![forbid(unsafe_code)]

pub mod control_loop;
pub mod follow;
pub mod lowpass;
pub mod minjerk;
pub mod modes;
pub mod pid;
pub mod recording;
pub mod safety;

pub use control_loop::{
    Command, ControlLoop, Fault, IdleTorque, LoopSetup, Reference, Sensed, SharedReference,
};
pub use follow::{FollowConfig, FollowState, PhaseModel, YieldCause};
pub use minjerk::{ApproachConfig, MinJerk, MinJerkError};
pub use modes::{Event, Refusal};
pub use pid::{Gains, GainsError, ModelTorque, Pid, PidConfig};
pub use recording::Recording;
pub use safety::{LimitsError, SafetyConfig, SafetyLimits};

use shared_types::MAX_JOINTS;

/// One value per joint; only the first `count` entries of an object's joint count are meaningful.
pub type JointVec = [f64; MAX_JOINTS];

/// Positions (rad) and velocities (rad/s) of the joints: a reference or a measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    /// Joint positions, rad.
    pub q: JointVec,
    /// Joint velocities, rad/s.
    pub dq: JointVec,
}

impl Motion {
    /// All positions and velocities zero.
    pub const ZERO: Motion = Motion {
        q: [0.0; MAX_JOINTS],
        dq: [0.0; MAX_JOINTS],
    };

    /// A motion at rest at the given positions (the first `MAX_JOINTS` values of `q` at most).
    pub fn at_rest(q: &[f64]) -> Motion {
        Motion {
            q: joint_vec(q),
            dq: [0.0; MAX_JOINTS],
        }
    }
}

/// Copies `values` into a [`JointVec`] (extra values are ignored, missing ones are zero).
pub fn joint_vec(values: &[f64]) -> JointVec {
    let mut v = [0.0; MAX_JOINTS];
    for (dst, src) in v.iter_mut().zip(values) {
        *dst = *src;
    }
    v
}

//! The safety checks, always on in the control loop, and the torque applied in fault.
//!
//! Rules, checked in this order on every cycle: the watchdog (the newest state is not older than
//! the limit; a stale state makes every other check meaningless), non-finite positions and
//! velocities, soft position limits (a margin inside the URDF limits) and velocity limits. The first
//! violation found is returned; it names the joint and the rule. Values exactly at a limit pass.
//!
//! Between two states that follow each other, [`Plausibility`] checks that the sequence number
//! increases, that no joint moved further than its velocity limit allows and that the measured
//! velocities account for the measured motion.
//!
//! In fault the daemon holds the arm up compliantly (by default: gravity of the measured posture
//! plus damping, `tau = g(q) - D dq`, saturated to the effort limits, [`FaultTorque`]); on a
//! stale state it commands zero.

use std::fmt;

use serde::{Deserialize, Serialize};
use shared_types::MAX_JOINTS;
use sim_plant::model::{Limits, MissingLimit, Model};

use super::{JointVec, Motion};

/// Each joint's URDF limits, as the safety checks take them; a limit the URDF leaves out is an
/// error naming the joint.
pub fn joint_limits(model: &Model) -> Result<Vec<Limits>, LimitsError> {
    Ok(model.complete_limits()?)
}

fn default_margin() -> f64 {
    0.05
}

fn default_velocity_scale() -> f64 {
    1.0
}

fn default_watchdog_ms() -> f64 {
    20.0
}

fn default_fault_damping() -> f64 {
    2.0
}

fn default_jump_tolerance() -> f64 {
    0.05
}

fn default_mismatch_tolerance() -> f64 {
    0.05
}

/// What the loop commands in fault while the state is fresh (a stale state always gets zero).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FaultTorque {
    /// Gravity of the measured posture plus damping: the arm floats and is braked.
    #[default]
    GravityDamping,
    /// Damping only, `-D dq`: the arm sinks slowly under its weight.
    Damping,
    /// No torque: the arm falls onto its stops (or the drive's brake).
    Zero,
}

/// The safety configuration (the daemon's `[safety]` table).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetyConfig {
    /// Soft position limits lie this far inside the URDF limits, rad (>= 0).
    #[serde(default = "default_margin")]
    pub position_margin_rad: f64,
    /// Velocity limits are the URDF velocity times this factor (> 0).
    #[serde(default = "default_velocity_scale")]
    pub velocity_scale: f64,
    /// Largest age of the newest joint state, ms (> 0).
    #[serde(default = "default_watchdog_ms")]
    pub watchdog_ms: f64,
    /// Damping applied in fault, N m s / rad (>= 0).
    #[serde(default = "default_fault_damping")]
    pub fault_damping: f64,
    /// What fault commands while the state is fresh.
    #[serde(default)]
    pub fault_torque: FaultTorque,
    /// A joint may move this much more between two states than its velocity limit allows, rad
    /// (>= 0; covers encoder noise and quantisation).
    #[serde(default = "default_jump_tolerance")]
    pub jump_tolerance_rad: f64,
    /// Largest gap between the measured motion and the integral of the measured velocity over
    /// the last 0.1 s, rad (> 0).
    #[serde(default = "default_mismatch_tolerance")]
    pub mismatch_tolerance_rad: f64,
}

impl Default for SafetyConfig {
    fn default() -> SafetyConfig {
        SafetyConfig {
            position_margin_rad: default_margin(),
            velocity_scale: default_velocity_scale(),
            watchdog_ms: default_watchdog_ms(),
            fault_damping: default_fault_damping(),
            fault_torque: FaultTorque::default(),
            jump_tolerance_rad: default_jump_tolerance(),
            mismatch_tolerance_rad: default_mismatch_tolerance(),
        }
    }
}

/// A configuration or robot description that gives unusable limits.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LimitsError {
    /// No joints or more than `MAX_JOINTS`.
    #[error("safety: {0} joints, expected 1 to {MAX_JOINTS}")]
    JointCount(usize),
    /// A configuration value is out of range.
    #[error("safety.{field} = {value}: {rule}")]
    Config {
        /// The field.
        field: &'static str,
        /// The value.
        value: f64,
        /// The rule broken.
        rule: &'static str,
    },
    /// The robot description leaves out a limit the safety layer needs.
    #[error("safety: {0}")]
    Missing(#[from] MissingLimit),
    /// A joint's limits are unusable.
    #[error("safety: joint {joint}: {rule}")]
    Joint {
        /// The joint.
        joint: usize,
        /// The rule broken, with the values.
        rule: String,
    },
}

/// The rule a state broke.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rule {
    /// The newest state is older than the watchdog limit.
    Watchdog {
        /// Its age, ns.
        age_ns: u64,
        /// The limit, ns.
        limit_ns: u64,
    },
    /// A position is NaN or infinite.
    NonFinitePosition(f64),
    /// A velocity is NaN or infinite.
    NonFiniteVelocity(f64),
    /// A position is below the soft lower limit.
    BelowLowerLimit {
        /// The position, rad.
        q: f64,
        /// The soft limit, rad.
        limit: f64,
    },
    /// A position is above the soft upper limit.
    AboveUpperLimit {
        /// The position, rad.
        q: f64,
        /// The soft limit, rad.
        limit: f64,
    },
    /// A speed is above the velocity limit.
    Velocity {
        /// The velocity, rad/s.
        dq: f64,
        /// The limit, rad/s.
        limit: f64,
    },
    /// A joint moved further since the previous state than its velocity limit allows.
    PositionJump {
        /// The previous position, rad.
        from: f64,
        /// This position, rad.
        to: f64,
        /// The largest move allowed, rad.
        allowed: f64,
    },
    /// A state's sequence number is not above the previous state's.
    SequenceRepeat {
        /// This state's number.
        seq: u64,
        /// The previous state's.
        previous: u64,
    },
    /// The measured motion and the integral of the measured velocity disagree.
    VelocityMismatch {
        /// The gap over the last 0.1 s, rad.
        gap: f64,
        /// The tolerance, rad.
        limit: f64,
    },
}

impl Rule {
    /// A stable number for the rule, for the daemon's status (`DaemonStatus.fault_rule`):
    /// 1 watchdog, 2 non-finite position, 3 non-finite velocity, 4 below the lower limit,
    /// 5 above the upper limit, 6 velocity, 7 position jump, 8 sequence repeat, 9 velocity
    /// mismatch (0 is left for "no fault").
    pub fn code(&self) -> u32 {
        match self {
            Rule::Watchdog { .. } => 1,
            Rule::NonFinitePosition(_) => 2,
            Rule::NonFiniteVelocity(_) => 3,
            Rule::BelowLowerLimit { .. } => 4,
            Rule::AboveUpperLimit { .. } => 5,
            Rule::Velocity { .. } => 6,
            Rule::PositionJump { .. } => 7,
            Rule::SequenceRepeat { .. } => 8,
            Rule::VelocityMismatch { .. } => 9,
        }
    }
}

impl fmt::Display for Rule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Rule::Watchdog { age_ns, limit_ns } => write!(
                f,
                "watchdog: newest state is {:.3} ms old, limit {:.3} ms",
                age_ns as f64 * 1e-6,
                limit_ns as f64 * 1e-6
            ),
            Rule::NonFinitePosition(v) => write!(f, "position is {v}, not finite"),
            Rule::NonFiniteVelocity(v) => write!(f, "velocity is {v}, not finite"),
            Rule::BelowLowerLimit { q, limit } => write!(
                f,
                "position {q:.6} rad below the soft lower limit {limit:.6} rad"
            ),
            Rule::AboveUpperLimit { q, limit } => write!(
                f,
                "position {q:.6} rad above the soft upper limit {limit:.6} rad"
            ),
            Rule::Velocity { dq, limit } => write!(
                f,
                "speed {:.6} rad/s above the limit {limit:.6} rad/s",
                dq.abs()
            ),
            Rule::PositionJump { from, to, allowed } => write!(
                f,
                "moved from {from:.6} to {to:.6} rad between two states, more than the {allowed:.6} rad \
                 its velocity limit allows"
            ),
            Rule::SequenceRepeat { seq, previous } => write!(
                f,
                "state number {seq} does not follow the previous state's {previous}"
            ),
            Rule::VelocityMismatch { gap, limit } => write!(
                f,
                "the measured velocity misses the measured motion by {gap:.6} rad over 0.1 s, \
                 tolerance {limit:.6} rad"
            ),
        }
    }
}

/// A violation of the safety rules: which joint (none for the watchdog) and which rule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Violation {
    /// The joint index, or `None` when the rule concerns the whole state (watchdog).
    pub joint: Option<usize>,
    /// The rule broken, with the values.
    pub rule: Rule,
}

impl Violation {
    /// The joint as the daemon's status carries it (`DaemonStatus.fault_joint`): -1 for none.
    pub fn joint_code(&self) -> i32 {
        self.joint.map_or(-1, |j| j as i32)
    }
}

impl fmt::Display for Violation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.joint {
            Some(j) => write!(f, "joint {j}: {}", self.rule),
            None => write!(f, "{}", self.rule),
        }
    }
}

impl std::error::Error for Violation {}

/// The position bounds the position rule checks: the soft limits, or after a reset that found a
/// joint outside them, a recovery bound that allows [`RECOVERY_TOLERANCE_RAD`] further out and
/// follows the joint inwards (a ratchet) back to the soft limit (docs/decisions.md, Runtime).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionBounds {
    lower: JointVec,
    upper: JointVec,
}

/// How far a joint in recovery may move further out than where it was before it faults again.
pub const RECOVERY_TOLERANCE_RAD: f64 = 0.01;

impl PositionBounds {
    /// The lower bounds, rad.
    pub fn lower(&self) -> &JointVec {
        &self.lower
    }

    /// The upper bounds, rad.
    pub fn upper(&self) -> &JointVec {
        &self.upper
    }
}

/// The validated, fixed-size limits the loop checks against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyLimits {
    count: usize,
    lower: JointVec,
    upper: JointVec,
    velocity: JointVec,
    effort: JointVec,
    damping: f64,
    fault: FaultTorque,
    jump_tolerance: f64,
    mismatch_tolerance: f64,
    watchdog_ns: u64,
}

impl SafetyLimits {
    /// Builds the limits from each joint's URDF limits and the configuration. Fails when a
    /// configuration value is out of range or when the margin leaves no room inside a joint's
    /// range.
    pub fn new(joints: &[Limits], config: &SafetyConfig) -> Result<SafetyLimits, LimitsError> {
        let count = joints.len();
        if count == 0 || count > MAX_JOINTS {
            return Err(LimitsError::JointCount(count));
        }
        let c = config;
        let checks = [
            (
                "position_margin_rad",
                c.position_margin_rad,
                c.position_margin_rad >= 0.0,
                "must be finite and >= 0",
            ),
            (
                "velocity_scale",
                c.velocity_scale,
                c.velocity_scale > 0.0,
                "must be finite and > 0",
            ),
            (
                "watchdog_ms",
                c.watchdog_ms,
                c.watchdog_ms > 0.0,
                "must be finite and > 0",
            ),
            (
                "fault_damping",
                c.fault_damping,
                c.fault_damping >= 0.0,
                "must be finite and >= 0",
            ),
            (
                "jump_tolerance_rad",
                c.jump_tolerance_rad,
                c.jump_tolerance_rad >= 0.0,
                "must be finite and >= 0",
            ),
            (
                "mismatch_tolerance_rad",
                c.mismatch_tolerance_rad,
                c.mismatch_tolerance_rad > 0.0,
                "must be finite and > 0",
            ),
        ];
        for (field, value, ok, rule) in checks {
            if !(ok && value.is_finite()) {
                return Err(LimitsError::Config { field, value, rule });
            }
        }
        let mut limits = SafetyLimits {
            count,
            lower: [0.0; MAX_JOINTS],
            upper: [0.0; MAX_JOINTS],
            velocity: [0.0; MAX_JOINTS],
            effort: [0.0; MAX_JOINTS],
            damping: c.fault_damping,
            fault: c.fault_torque,
            jump_tolerance: c.jump_tolerance_rad,
            mismatch_tolerance: c.mismatch_tolerance_rad,
            watchdog_ns: (c.watchdog_ms * 1e6).round() as u64,
        };
        let m = c.position_margin_rad;
        for (joint, l) in joints.iter().enumerate() {
            let bad = |rule: String| Err(LimitsError::Joint { joint, rule });
            if l.lower.is_nan()
                || l.upper.is_nan()
                || l.lower == f64::INFINITY
                || l.upper == f64::NEG_INFINITY
            {
                return bad(format!(
                    "position limits [{}, {}] are not usable",
                    l.lower, l.upper
                ));
            }
            if l.upper - l.lower <= 2.0 * m {
                return bad(format!(
                    "position range [{}, {}] rad leaves no room inside a margin of {m} rad",
                    l.lower, l.upper
                ));
            }
            if l.velocity.is_nan() || l.velocity <= 0.0 {
                return bad(format!("velocity limit {} must be > 0", l.velocity));
            }
            if l.effort.is_nan() || l.effort <= 0.0 {
                return bad(format!("effort limit {} must be > 0", l.effort));
            }
            limits.lower[joint] = l.lower + m;
            limits.upper[joint] = l.upper - m;
            limits.velocity[joint] = l.velocity * c.velocity_scale;
            limits.effort[joint] = l.effort;
        }
        Ok(limits)
    }

    /// The number of joints.
    pub fn count(&self) -> usize {
        self.count
    }

    /// The soft lower position limits, rad.
    pub fn lower(&self) -> &JointVec {
        &self.lower
    }

    /// The soft upper position limits, rad.
    pub fn upper(&self) -> &JointVec {
        &self.upper
    }

    /// The velocity limits, rad/s.
    pub fn velocity(&self) -> &JointVec {
        &self.velocity
    }

    /// The effort limits, N m.
    pub fn effort(&self) -> &JointVec {
        &self.effort
    }

    /// The watchdog limit on the age of the newest state, ns.
    pub fn watchdog_ns(&self) -> u64 {
        self.watchdog_ns
    }

    /// The soft limits as position bounds (no joint in recovery).
    pub fn soft_bounds(&self) -> PositionBounds {
        PositionBounds {
            lower: self.lower,
            upper: self.upper,
        }
    }

    /// The bounds after a reset at posture `q`: each joint outside its soft limits is accepted
    /// at most [`RECOVERY_TOLERANCE_RAD`] further out than `q`; a non-finite `q` gets the soft
    /// limits. Allocation-free.
    pub fn recovery_bounds(&self, q: &JointVec) -> PositionBounds {
        let mut bounds = self.soft_bounds();
        let joints = bounds.lower.iter_mut().zip(bounds.upper.iter_mut()).zip(q);
        for ((lower, upper), &q) in joints.take(self.count) {
            if q.is_finite() {
                *lower = lower.min(q - RECOVERY_TOLERANCE_RAD);
                *upper = upper.max(q + RECOVERY_TOLERANCE_RAD);
            }
        }
        bounds
    }

    /// Like [`SafetyLimits::check`], against `bounds`, which first follow a recovering joint
    /// inwards (never outwards, never past the soft limits). Allocation-free.
    pub fn check_within(
        &self,
        state: &Motion,
        age_ns: u64,
        bounds: &mut PositionBounds,
    ) -> Result<(), Violation> {
        for i in 0..self.count {
            let q = state.q[i];
            if q.is_finite() {
                let lower = bounds.lower[i].max(q - RECOVERY_TOLERANCE_RAD);
                bounds.lower[i] = lower.min(self.lower[i]);
                let upper = bounds.upper[i].min(q + RECOVERY_TOLERANCE_RAD);
                bounds.upper[i] = upper.max(self.upper[i]);
            }
        }
        self.check_bounds(state, age_ns, bounds)
    }

    /// Checks a measured state whose newest sample is `age_ns` old. Allocation-free.
    pub fn check(&self, state: &Motion, age_ns: u64) -> Result<(), Violation> {
        self.check_bounds(state, age_ns, &self.soft_bounds())
    }

    fn check_bounds(
        &self,
        state: &Motion,
        age_ns: u64,
        bounds: &PositionBounds,
    ) -> Result<(), Violation> {
        if age_ns > self.watchdog_ns {
            return Err(Violation {
                joint: None,
                rule: Rule::Watchdog {
                    age_ns,
                    limit_ns: self.watchdog_ns,
                },
            });
        }
        let fail = |joint, rule| {
            Err(Violation {
                joint: Some(joint),
                rule,
            })
        };
        for i in 0..self.count {
            let (q, dq) = (state.q[i], state.dq[i]);
            if !q.is_finite() {
                return fail(i, Rule::NonFinitePosition(q));
            }
            if !dq.is_finite() {
                return fail(i, Rule::NonFiniteVelocity(dq));
            }
        }
        for i in 0..self.count {
            let (q, dq) = (state.q[i], state.dq[i]);
            if q < bounds.lower[i] {
                return fail(
                    i,
                    Rule::BelowLowerLimit {
                        q,
                        limit: bounds.lower[i],
                    },
                );
            }
            if q > bounds.upper[i] {
                return fail(
                    i,
                    Rule::AboveUpperLimit {
                        q,
                        limit: bounds.upper[i],
                    },
                );
            }
            if dq.abs() > self.velocity[i] {
                return fail(
                    i,
                    Rule::Velocity {
                        dq,
                        limit: self.velocity[i],
                    },
                );
            }
        }
        Ok(())
    }

    /// What fault commands while the state is fresh.
    pub fn fault_kind(&self) -> FaultTorque {
        self.fault
    }

    /// The torque in fault on a fresh state: `gravity - D dq` (gravity-damping; `gravity` is the
    /// model's at the measured posture), `-D dq` (damping) or zero, saturated to the effort
    /// limits; zero for a joint whose value is not finite and past the joint count.
    /// Allocation-free.
    pub fn fault_torque(&self, gravity: &JointVec, dq: &JointVec, out: &mut JointVec) {
        *out = [0.0; MAX_JOINTS];
        if self.fault == FaultTorque::Zero {
            return;
        }
        for i in 0..self.count {
            let lift = match self.fault {
                FaultTorque::GravityDamping => gravity[i],
                FaultTorque::Damping | FaultTorque::Zero => 0.0,
            };
            let tau = lift - self.damping * dq[i];
            out[i] = if tau.is_finite() {
                tau.clamp(-self.effort[i], self.effort[i])
            } else {
                0.0
            };
        }
    }
}

/// How long the velocity-mismatch gap remembers, s (a leaky integral with this time constant).
pub const MISMATCH_WINDOW_S: f64 = 0.1;

/// How many times its velocity limit a joint may move between two states (before the
/// tolerance is added).
pub const JUMP_FACTOR: f64 = 2.0;

/// Which state of the plant a measurement is: its sequence number and simulated time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StateStamp {
    /// The plant's sequence number.
    pub seq: u64,
    /// The plant's simulated time, ns.
    pub sim_time_ns: u64,
}

/// The checks between consecutive states: the number increases, no joint jumps, and the
/// measured velocity accounts for the motion (a leaky integral of the gap). Allocation-free.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Plausibility {
    previous: Option<(StateStamp, Motion)>,
    gap: JointVec,
}

impl Plausibility {
    /// Forgets the previous state: the next one starts a new sequence (a plant that came back).
    pub fn forget(&mut self) {
        *self = Plausibility::default();
    }

    /// Checks `next` against the previous state and keeps it for the next check when its values
    /// are finite (the non-finite ones are the limits' rule).
    pub fn check(
        &mut self,
        limits: &SafetyLimits,
        stamp: StateStamp,
        motion: &Motion,
    ) -> Result<(), Violation> {
        let n = limits.count;
        let finite = motion.q[..n]
            .iter()
            .chain(&motion.dq[..n])
            .all(|v| v.is_finite());
        if !finite {
            return Ok(());
        }
        let Some((before, previous)) = self.previous.replace((stamp, *motion)) else {
            return Ok(());
        };
        if stamp.seq <= before.seq {
            return Err(Violation {
                joint: None,
                rule: Rule::SequenceRepeat {
                    seq: stamp.seq,
                    previous: before.seq,
                },
            });
        }
        let elapsed = stamp.sim_time_ns.saturating_sub(before.sim_time_ns) as f64 * 1e-9;
        let leak = (1.0 - elapsed / MISMATCH_WINDOW_S).max(0.0);
        for i in 0..n {
            let (from, to) = (previous.q[i], motion.q[i]);
            let allowed = limits.velocity[i] * JUMP_FACTOR * elapsed + limits.jump_tolerance;
            if (to - from).abs() > allowed {
                return Err(Violation {
                    joint: Some(i),
                    rule: Rule::PositionJump { from, to, allowed },
                });
            }
            let integral = 0.5 * (previous.dq[i] + motion.dq[i]) * elapsed;
            self.gap[i] = leak * self.gap[i] + (to - from) - integral;
            if self.gap[i].abs() > limits.mismatch_tolerance {
                return Err(Violation {
                    joint: Some(i),
                    rule: Rule::VelocityMismatch {
                        gap: self.gap[i],
                        limit: limits.mismatch_tolerance,
                    },
                });
            }
        }
        Ok(())
    }
}

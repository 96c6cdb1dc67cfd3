//! The safety checks, always on in the control loop, and the torque applied in fault.
//!
//! Rules, checked in this order on every cycle: the watchdog (the newest state is not older than
//! the limit; a stale state makes every other check meaningless), non-finite positions and
//! velocities, soft position limits (a margin inside the URDF limits) and velocity limits. The first
//! violation found is returned; it names the joint and the rule. Values exactly at a limit pass.
//!
//! In fault the daemon applies damping only, `tau = -D dq`, saturated to the effort limits:
//! it brakes the arm without pushing it anywhere.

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
}

impl Default for SafetyConfig {
    fn default() -> SafetyConfig {
        SafetyConfig {
            position_margin_rad: default_margin(),
            velocity_scale: default_velocity_scale(),
            watchdog_ms: default_watchdog_ms(),
            fault_damping: default_fault_damping(),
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
}

impl Rule {
    /// A stable number for the rule, for the daemon's status (`DaemonStatus.fault_rule`):
    /// 1 watchdog, 2 non-finite position, 3 non-finite velocity, 4 below the lower limit,
    /// 5 above the upper limit, 6 velocity (0 is left for "no fault").
    pub fn code(&self) -> u32 {
        match self {
            Rule::Watchdog { .. } => 1,
            Rule::NonFinitePosition(_) => 2,
            Rule::NonFiniteVelocity(_) => 3,
            Rule::BelowLowerLimit { .. } => 4,
            Rule::AboveUpperLimit { .. } => 5,
            Rule::Velocity { .. } => 6,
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

    /// The torque in fault: `tau = -D dq` saturated to the effort limits; zero for a joint whose
    /// velocity is not finite, and for the entries past the joint count. Allocation-free.
    pub fn fault_torque(&self, dq: &JointVec, out: &mut JointVec) {
        *out = [0.0; MAX_JOINTS];
        for i in 0..self.count {
            let tau = -self.damping * dq[i];
            out[i] = if tau.is_finite() {
                tau.clamp(-self.effort[i], self.effort[i])
            } else {
                0.0
            };
        }
    }
}

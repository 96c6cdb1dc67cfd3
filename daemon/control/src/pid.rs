//! Joint-space tracking: PD with gravity compensation (the default) or PID with anti-windup.
//!
//! Per joint `i`, with `e = q* - q` and `v` the measured velocity after a first-order low-pass
//! (the derivative acts on the measurement, not on the error, so a reference step does not kick;
//! the velocity is the measured `dq`, or the difference quotient of `q`, see [`VelocitySource`]):
//!
//! ```text
//! u   = Kp e + Ki I + Kd (dq* - v) + tau_model
//! tau = clamp(u, -effort, effort)
//! ```
//!
//! `tau_model` is passed by the caller: the model's gravity `g_hat(q)` (the default), the model's
//! inverse dynamics of `(q*, dq*, ddq*)` (feed-forward), or zero; see [`ModelTorque`]. `I`, the
//! integral of `e`, is clamped so that `|Ki I|` stays below the integral limit, and is protected
//! against wind-up while the output saturates ([`AntiWindup`]).
//!
//! [`PidConfig`] is the serde configuration; [`Gains`] its validated fixed-size form; [`Pid`] the
//! controller, whose [`Pid::update`] is the real-time call (no allocation, no panic).

use serde::{Deserialize, Serialize};
use shared_types::MAX_JOINTS;

use super::lowpass::LowPass;
use super::{JointVec, Motion};

/// Which model torque the runtime passes to [`Pid::update`] as `model_torque`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelTorque {
    /// The model's gravity torque at the measured posture, `g_hat(q)` (the default).
    #[default]
    Gravity,
    /// The model's inverse dynamics of the reference, `M(q*) ddq* + C(q*, dq*) dq* + g(q*)`.
    InverseDynamics,
    /// No model torque: a pure PD/PID.
    None,
}

/// What the integral does while the output saturates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AntiWindup {
    /// Conditional integration (the default): the integral stops growing while the output is
    /// saturated and the error pushes it further into saturation.
    #[default]
    Conditional,
    /// Back-calculation: the integral is driven back by `(tau - u) / (Ki T_t)` while saturated,
    /// with the tracking time `T_t` = [`PidConfig::tracking_time_s`].
    BackCalculation,
    /// None beyond the clamp of the integral (the naive PID; for comparisons).
    None,
}

/// Where the velocity of the derivative term comes from (before the low-pass).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VelocitySource {
    /// The measured joint velocity `dq` (the default).
    #[default]
    Measured,
    /// The difference quotient of the measured positions, `(q_k - q_{k-1}) / h`, for sensors
    /// without a usable velocity. With the low-pass this is the exact discretisation of the
    /// filtered derivative `s / (1 + s / w_c)` for positions linear between samples.
    Differentiated,
}

fn default_cutoff_hz() -> f64 {
    100.0
}

fn default_tracking_time_s() -> f64 {
    0.05
}

/// The controller's configuration (the daemon's `[control]` table). Lists have one value per
/// joint, in the robot's joint order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidConfig {
    /// Proportional gains, N m / rad.
    pub kp: Vec<f64>,
    /// Derivative gains, N m s / rad.
    pub kd: Vec<f64>,
    /// Integral gains, N m / (rad s); empty (the default) for a PD.
    #[serde(default)]
    pub ki: Vec<f64>,
    /// Largest `|Ki I|`, N m; empty (the default) for each joint's effort limit.
    #[serde(default)]
    pub integral_limit: Vec<f64>,
    /// Cutoff of the low-pass on the velocity, Hz (> 0; `inf` for no filter).
    #[serde(default = "default_cutoff_hz")]
    pub derivative_cutoff_hz: f64,
    /// Where the velocity comes from.
    #[serde(default)]
    pub velocity: VelocitySource,
    /// Anti-windup scheme of the integral.
    #[serde(default)]
    pub anti_windup: AntiWindup,
    /// Tracking time constant of back-calculation, s (> 0).
    #[serde(default = "default_tracking_time_s")]
    pub tracking_time_s: f64,
    /// Which model torque the runtime adds.
    #[serde(default)]
    pub model: ModelTorque,
}

impl PidConfig {
    /// A PD with the given per-joint gains and every other field at its default.
    pub fn pd(kp: &[f64], kd: &[f64]) -> PidConfig {
        PidConfig {
            kp: kp.to_vec(),
            kd: kd.to_vec(),
            ki: Vec::new(),
            integral_limit: Vec::new(),
            derivative_cutoff_hz: default_cutoff_hz(),
            velocity: VelocitySource::default(),
            anti_windup: AntiWindup::default(),
            tracking_time_s: default_tracking_time_s(),
            model: ModelTorque::default(),
        }
    }
}

/// A configuration that cannot be used, naming the field, the joint and the rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GainsError {
    /// The robot has no joints or more than `MAX_JOINTS`.
    #[error("control: {count} joints, expected 1 to {MAX_JOINTS}")]
    JointCount {
        /// The number of joints given.
        count: usize,
    },
    /// A list does not have one value per joint.
    #[error("control.{field}: {len} values, expected {expected} (one per joint)")]
    Length {
        /// The field.
        field: &'static str,
        /// Its number of values.
        len: usize,
        /// The number of joints.
        expected: usize,
    },
    /// A value is negative, NaN or infinite.
    #[error("control.{field}[{joint}] = {value}: must be finite and >= 0")]
    Value {
        /// The field.
        field: &'static str,
        /// The joint index.
        joint: usize,
        /// The value.
        value: f64,
    },
    /// The derivative cutoff is not positive (or NaN).
    #[error("control.derivative_cutoff_hz = {0}: must be > 0 (inf for no filter)")]
    Cutoff(f64),
    /// The back-calculation tracking time is not positive and finite.
    #[error("control.tracking_time_s = {0}: must be finite and > 0")]
    TrackingTime(f64),
}

/// The validated, fixed-size form of a [`PidConfig`] for a robot with known effort limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    count: usize,
    kp: JointVec,
    kd: JointVec,
    ki: JointVec,
    /// Largest `|I|` (rad s): the integral limit divided by `Ki` (infinite where `Ki = 0`).
    integral_max: JointVec,
    effort: JointVec,
    cutoff_hz: f64,
    velocity: VelocitySource,
    anti_windup: AntiWindup,
    tracking_time_s: f64,
}

fn per_joint(
    field: &'static str,
    values: &[f64],
    count: usize,
    default: impl Fn(usize) -> f64,
) -> Result<JointVec, GainsError> {
    let mut out = [0.0; MAX_JOINTS];
    if values.is_empty() {
        for (i, o) in out.iter_mut().enumerate().take(count) {
            *o = default(i);
        }
        return Ok(out);
    }
    if values.len() != count {
        return Err(GainsError::Length {
            field,
            len: values.len(),
            expected: count,
        });
    }
    for (joint, (&value, o)) in values.iter().zip(out.iter_mut()).enumerate() {
        if !(value.is_finite() && value >= 0.0) {
            return Err(GainsError::Value {
                field,
                joint,
                value,
            });
        }
        *o = value;
    }
    Ok(out)
}

impl Gains {
    /// Validates `config` for a robot whose joints have the given effort limits (N m, > 0;
    /// `inf` for none). `kp` and `kd` must have one value per joint; `ki` and `integral_limit`
    /// may be empty.
    pub fn new(config: &PidConfig, effort: &[f64]) -> Result<Gains, GainsError> {
        let count = effort.len();
        if count == 0 || count > MAX_JOINTS {
            return Err(GainsError::JointCount { count });
        }
        for (joint, &value) in effort.iter().enumerate() {
            if value.is_nan() || value <= 0.0 {
                return Err(GainsError::Value {
                    field: "effort",
                    joint,
                    value,
                });
            }
        }
        if config.kp.is_empty() {
            return Err(GainsError::Length {
                field: "kp",
                len: 0,
                expected: count,
            });
        }
        if config.kd.is_empty() {
            return Err(GainsError::Length {
                field: "kd",
                len: 0,
                expected: count,
            });
        }
        let effort = per_joint("effort", &[], count, |i| effort[i])?;
        let kp = per_joint("kp", &config.kp, count, |_| 0.0)?;
        let kd = per_joint("kd", &config.kd, count, |_| 0.0)?;
        let ki = per_joint("ki", &config.ki, count, |_| 0.0)?;
        let limit = per_joint("integral_limit", &config.integral_limit, count, |i| {
            effort[i]
        })?;
        let mut integral_max = [0.0; MAX_JOINTS];
        for i in 0..count {
            integral_max[i] = if ki[i] > 0.0 {
                limit[i] / ki[i]
            } else {
                f64::INFINITY
            };
        }
        if config.derivative_cutoff_hz.is_nan() || config.derivative_cutoff_hz <= 0.0 {
            return Err(GainsError::Cutoff(config.derivative_cutoff_hz));
        }
        if !(config.tracking_time_s.is_finite() && config.tracking_time_s > 0.0) {
            return Err(GainsError::TrackingTime(config.tracking_time_s));
        }
        Ok(Gains {
            count,
            kp,
            kd,
            ki,
            integral_max,
            effort,
            cutoff_hz: config.derivative_cutoff_hz,
            velocity: config.velocity,
            anti_windup: config.anti_windup,
            tracking_time_s: config.tracking_time_s,
        })
    }

    /// The number of joints.
    pub fn count(&self) -> usize {
        self.count
    }

    /// The effort limits the output is saturated to, N m.
    pub fn effort(&self) -> &JointVec {
        &self.effort
    }

    /// The stiffness of each joint, N m/rad.
    pub fn kp(&self) -> &JointVec {
        &self.kp
    }

    /// The damping of each joint, N m s/rad.
    pub fn kd(&self) -> &JointVec {
        &self.kd
    }
}

/// The PD/PID controller: gains plus its state (integral, filtered velocity, last position).
#[derive(Debug, Clone, PartialEq)]
pub struct Pid {
    gains: Gains,
    filter: LowPass,
    integral: JointVec,
    velocity: JointVec,
    position: JointVec,
    primed: bool,
}

impl Pid {
    /// A controller with the given gains, inactive until the first update or [`Pid::activate`].
    pub fn new(gains: Gains) -> Pid {
        Pid {
            filter: LowPass::new(gains.cutoff_hz),
            gains,
            integral: [0.0; MAX_JOINTS],
            velocity: [0.0; MAX_JOINTS],
            position: [0.0; MAX_JOINTS],
            primed: false,
        }
    }

    /// The gains.
    pub fn gains(&self) -> &Gains {
        &self.gains
    }

    /// Starts (or restarts) control from the measured state, on every mode change that switches
    /// this controller on: the integral is cleared and the velocity filter and the difference
    /// quotient start from the measurement, so that the first output does not jump.
    pub fn activate(&mut self, measurement: &Motion) {
        self.integral = [0.0; MAX_JOINTS];
        for i in 0..self.gains.count {
            let v = match self.gains.velocity {
                VelocitySource::Measured => measurement.dq[i],
                VelocitySource::Differentiated => 0.0,
            };
            self.velocity[i] = if v.is_finite() { v } else { 0.0 };
            let q = measurement.q[i];
            self.position[i] = if q.is_finite() { q } else { 0.0 };
        }
        self.primed = true;
    }

    /// The integral of the error of each joint, rad s.
    pub fn integral(&self) -> &JointVec {
        &self.integral
    }

    /// The filtered velocity of each joint, rad/s.
    pub fn filtered_velocity(&self) -> &JointVec {
        &self.velocity
    }

    /// One step over `period` s: the torque of the first `count` joints into `out` (the rest 0),
    /// `model_torque` added before saturation. Allocation- and panic-free; non-finite inputs give
    /// 0 and leave the state; a period that is not positive and finite advances nothing.
    pub fn update(
        &mut self,
        reference: &Motion,
        measurement: &Motion,
        model_torque: &JointVec,
        period: f64,
        out: &mut JointVec,
    ) {
        let (kp, ki, kd) = (self.gains.kp, self.gains.ki, self.gains.kd);
        self.step(
            reference,
            measurement,
            model_torque,
            period,
            [&kp, &ki, &kd],
            out,
        );
    }

    /// [`Pid::update`] with the stiffness `kp` and damping `kd` given instead of the configured
    /// ones and no integral action (following the wearer schedules its own gains).
    pub fn update_scheduled(
        &mut self,
        reference: &Motion,
        measurement: &Motion,
        model_torque: &JointVec,
        period: f64,
        gains: (&JointVec, &JointVec),
        out: &mut JointVec,
    ) {
        let ki = [0.0; MAX_JOINTS];
        self.step(
            reference,
            measurement,
            model_torque,
            period,
            [gains.0, &ki, gains.1],
            out,
        );
    }

    /// The step of both, with the gains `[kp, ki, kd]`.
    fn step(
        &mut self,
        reference: &Motion,
        measurement: &Motion,
        model_torque: &JointVec,
        period: f64,
        [kp, ki, kd]: [&JointVec; 3],
        out: &mut JointVec,
    ) {
        if !self.primed {
            self.activate(measurement);
        }
        let g = &self.gains;
        let a = self.filter.coefficient(period);
        let dt = if period > 0.0 && period.is_finite() {
            period
        } else {
            0.0
        };
        *out = [0.0; MAX_JOINTS];
        for i in 0..g.count {
            let e = reference.q[i] - measurement.q[i];
            let raw = match g.velocity {
                VelocitySource::Measured => measurement.dq[i],
                VelocitySource::Differentiated if dt > 0.0 => {
                    (measurement.q[i] - self.position[i]) / dt
                }
                VelocitySource::Differentiated => self.velocity[i],
            };
            let v = LowPass::step(a, self.velocity[i], raw);
            let u = kp[i] * e
                + ki[i] * self.integral[i]
                + kd[i] * (reference.dq[i] - v)
                + model_torque[i];
            if !u.is_finite() {
                continue;
            }
            let limit = g.effort[i];
            let tau = u.clamp(-limit, limit);
            let mut integral = self.integral[i];
            if ki[i] > 0.0 {
                integral += dt
                    * match g.anti_windup {
                        AntiWindup::None => e,
                        AntiWindup::Conditional => {
                            if (u > limit && e > 0.0) || (u < -limit && e < 0.0) {
                                0.0
                            } else {
                                e
                            }
                        }
                        AntiWindup::BackCalculation => e + (tau - u) / (ki[i] * g.tracking_time_s),
                    };
                integral = integral.clamp(-g.integral_max[i], g.integral_max[i]);
            }
            self.integral[i] = integral;
            self.velocity[i] = v;
            self.position[i] = measurement.q[i];
            out[i] = tau;
        }
    }
}

//! The minimum-jerk segment: from a posture at rest to another at rest in time `T`,
//! `q(t) = q0 + d (10 s^3 - 15 s^4 + 6 s^5)` with `s = t / T` and `d = q1 - q0`, the motion of
//! least integrated squared jerk with zero velocity and acceleration at both ends (Flash and
//! Hogan 1985). Velocity and acceleration are analytic; the peak speed is `1.875 |d| / T`, at
//! `t = T / 2`. Playback uses it to reach a skill's first posture from wherever the arm is.

use serde::{Deserialize, Serialize};
use shared_types::MAX_JOINTS;

use super::JointVec;

/// Peak velocity of a unit minimum-jerk segment of unit duration: `max ds/dt = 15/8`.
pub const PEAK_VELOCITY_FACTOR: f64 = 1.875;

fn default_speed_fraction() -> f64 {
    0.25
}

fn default_min_duration_s() -> f64 {
    0.5
}

/// How long an approach takes (the daemon's `[approach]` table).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ApproachConfig {
    /// Peak speed of the approach as a fraction of each joint's velocity limit (0 < f <= 1).
    #[serde(default = "default_speed_fraction")]
    pub speed_fraction: f64,
    /// Shortest approach, s (>= 0).
    #[serde(default = "default_min_duration_s")]
    pub min_duration_s: f64,
}

impl Default for ApproachConfig {
    fn default() -> ApproachConfig {
        ApproachConfig {
            speed_fraction: default_speed_fraction(),
            min_duration_s: default_min_duration_s(),
        }
    }
}

/// A segment that cannot be built, naming the joint and the rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MinJerkError {
    /// No joints, more than `MAX_JOINTS`, or start and goal of different lengths.
    #[error(
        "minimum-jerk segment: {start} start and {goal} goal values, expected 1 to {MAX_JOINTS} of each, equal"
    )]
    JointCount {
        /// Number of start values.
        start: usize,
        /// Number of goal values.
        goal: usize,
    },
    /// A start or goal position is NaN or infinite.
    #[error("minimum-jerk segment: joint {joint}: position {value} is not finite")]
    Position {
        /// The joint.
        joint: usize,
        /// The value.
        value: f64,
    },
    /// A velocity limit is not positive (or NaN), or a list has the wrong length.
    #[error("minimum-jerk segment: joint {joint}: velocity limit {value} must be > 0")]
    VelocityLimit {
        /// The joint.
        joint: usize,
        /// The value.
        value: f64,
    },
    /// The configured speed fraction is outside `(0, 1]`.
    #[error("approach.speed_fraction = {0}: must be in (0, 1]")]
    SpeedFraction(f64),
    /// The duration is not positive and finite.
    #[error("minimum-jerk segment: duration {0} s must be finite and > 0")]
    Duration(f64),
}

/// The minimum-jerk profile at phase `s` and its first two derivatives in `s` (Flash and Hogan).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Profile {
    /// 10 s^3 - 15 s^4 + 6 s^5: 0 at s = 0, 1 at s = 1.
    pub position: f64,
    /// Its derivative in s (peak 1.875 at s = 0.5).
    pub velocity: f64,
    /// Its second derivative in s.
    pub acceleration: f64,
}

/// The minimum-jerk profile at `s`, clamped to [0, 1] (NaN counts as 0): at rest at both ends.
pub fn min_jerk(s: f64) -> Profile {
    let s = if s > 0.0 { s.min(1.0) } else { 0.0 };
    let s2 = s * s;
    let s3 = s2 * s;
    Profile {
        position: s3 * (10.0 - 15.0 * s + 6.0 * s2),
        velocity: 30.0 * s2 * (1.0 - 2.0 * s + s2),
        acceleration: 60.0 * s * (1.0 - 3.0 * s + 2.0 * s2),
    }
}

/// A minimum-jerk segment between two postures at rest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MinJerk {
    count: usize,
    start: JointVec,
    delta: JointVec,
    duration: f64,
}

impl MinJerk {
    /// The segment from `start` to `goal` (same length, 1 to `MAX_JOINTS`) in `duration` s.
    pub fn new(start: &[f64], goal: &[f64], duration: f64) -> Result<MinJerk, MinJerkError> {
        let count = start.len();
        if count == 0 || count > MAX_JOINTS || goal.len() != count {
            return Err(MinJerkError::JointCount {
                start: count,
                goal: goal.len(),
            });
        }
        if !(duration.is_finite() && duration > 0.0) {
            return Err(MinJerkError::Duration(duration));
        }
        let mut s = [0.0; MAX_JOINTS];
        let mut d = [0.0; MAX_JOINTS];
        for (joint, (&q0, &q1)) in start.iter().zip(goal).enumerate() {
            for value in [q0, q1] {
                if !value.is_finite() {
                    return Err(MinJerkError::Position { joint, value });
                }
            }
            s[joint] = q0;
            d[joint] = q1 - q0;
        }
        Ok(MinJerk {
            count,
            start: s,
            delta: d,
            duration,
        })
    }

    /// The shortest duration whose peak speed stays within `v_max` on every joint,
    /// `T = max(min_duration, max_i 1.875 |goal_i - start_i| / v_max_i)`.
    pub fn duration_for(
        start: &[f64],
        goal: &[f64],
        v_max: &[f64],
        min_duration: f64,
    ) -> Result<f64, MinJerkError> {
        if start.len() != goal.len() || v_max.len() != start.len() {
            return Err(MinJerkError::JointCount {
                start: start.len(),
                goal: goal.len(),
            });
        }
        if !(min_duration.is_finite() && min_duration > 0.0) {
            return Err(MinJerkError::Duration(min_duration));
        }
        let mut t = min_duration;
        for (joint, ((&q0, &q1), &v)) in start.iter().zip(goal).zip(v_max).enumerate() {
            if v.is_nan() || v <= 0.0 {
                return Err(MinJerkError::VelocityLimit { joint, value: v });
            }
            t = t.max(PEAK_VELOCITY_FACTOR * (q1 - q0).abs() / v);
        }
        if !t.is_finite() {
            return Err(MinJerkError::Duration(t));
        }
        Ok(t)
    }

    /// The approach from `start` to `goal` for joints with velocity limits `v_max`, timed by
    /// `config` (peak speed `speed_fraction * v_max`, at least `min_duration_s`).
    pub fn approach(
        start: &[f64],
        goal: &[f64],
        v_max: &[f64],
        config: &ApproachConfig,
    ) -> Result<MinJerk, MinJerkError> {
        let f = config.speed_fraction;
        if !(f > 0.0 && f <= 1.0) {
            return Err(MinJerkError::SpeedFraction(f));
        }
        let mut limits = [0.0; MAX_JOINTS];
        for (l, v) in limits.iter_mut().zip(v_max) {
            *l = f * v;
        }
        let n = v_max.len().min(MAX_JOINTS);
        let min = match config.min_duration_s {
            m if m > 0.0 && m.is_finite() => m,
            0.0 => f64::MIN_POSITIVE,
            m => return Err(MinJerkError::Duration(m)),
        };
        let duration = MinJerk::duration_for(start, goal, &limits[..n], min)?;
        MinJerk::new(start, goal, duration)
    }

    /// The number of joints.
    pub fn count(&self) -> usize {
        self.count
    }

    /// The duration, s.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// Position, velocity and acceleration at time `t` (clamped to `[0, duration]`; NaN counts
    /// as 0) for the first `count` joints; the other entries are set to zero. Allocation-free.
    pub fn evaluate(&self, t: f64, q: &mut JointVec, dq: &mut JointVec, ddq: &mut JointVec) {
        let profile = min_jerk(t / self.duration);
        let p = profile.position;
        let v = profile.velocity / self.duration;
        let a = profile.acceleration / (self.duration * self.duration);
        *q = [0.0; MAX_JOINTS];
        *dq = [0.0; MAX_JOINTS];
        *ddq = [0.0; MAX_JOINTS];
        for i in 0..self.count {
            q[i] = self.start[i] + self.delta[i] * p;
            dq[i] = self.delta[i] * v;
            ddq[i] = self.delta[i] * a;
        }
    }
}

/// A segment plays like a learned trajectory (the loop's tests and benchmarks play one).
impl crate::control_loop::Reference for MinJerk {
    fn duration(&self) -> f64 {
        MinJerk::duration(self)
    }

    fn n_joints(&self) -> usize {
        self.count()
    }

    fn evaluate(&self, t: f64, q: &mut [f64], dq: &mut [f64], ddq: &mut [f64]) {
        let (mut a, mut b, mut c) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
        MinJerk::evaluate(self, t, &mut a, &mut b, &mut c);
        let n = q.len();
        q.copy_from_slice(&a[..n]);
        dq.copy_from_slice(&b[..n]);
        ddq.copy_from_slice(&c[..n]);
    }
}

//! Joint position limits as the learner sees them (from a robot description, converted by the caller).

use serde::{Deserialize, Serialize};

/// The position range of one joint, in radians; a continuous joint's is `-inf..inf` (its angle
/// is unwrapped and learned as it is).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointRange {
    /// The joint's name, as in the demonstrations' header.
    pub name: String,
    /// Lowest allowed angle (rad).
    pub lower: f64,
    /// Highest allowed angle (rad).
    pub upper: f64,
}

impl JointRange {
    /// Whether `q` lies inside `[lower, upper]`.
    pub fn contains(&self, q: f64) -> bool {
        q >= self.lower && q <= self.upper
    }

    /// Whether both ends are finite (not a continuous joint's range).
    pub fn is_bounded(&self) -> bool {
        self.lower.is_finite() && self.upper.is_finite()
    }

    /// `q` clamped to `[lower, upper]`.
    pub fn clamp(&self, q: f64) -> f64 {
        q.clamp(self.lower, self.upper)
    }
}

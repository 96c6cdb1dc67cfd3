//! Joint limits as a stiff, damped, one-sided contact.
//!
//! Past a limit the joint meets a spring-damper `k * penetration - d * velocity` that only pushes
//! the joint back into its range (the torque is clamped so it never pulls). `k` and `d` are set per
//! joint from its effective inertia `I = 1 / (M^-1)_ii` at the middle posture, for a contact natural
//! frequency of [`CONTACT_FREQUENCY`] and critical damping: `k = I w^2`, `d = 2 I w`. At dt = 1 ms
//! that is `w dt = 0.2`, far inside the stability region of RK4 (2.8) and semi-implicit Euler (2).

use crate::data::Data;
use crate::model::Model;

/// Natural frequency of the limit contact (rad/s).
pub const CONTACT_FREQUENCY: f64 = 200.0;

/// Damping ratio of the limit contact.
pub const CONTACT_DAMPING_RATIO: f64 = 1.0;

/// The limit contact of every joint.
#[derive(Debug, Clone, PartialEq)]
pub struct LimitContact {
    stiffness: Vec<f64>,
    damping: Vec<f64>,
}

impl LimitContact {
    /// Sizes the contact of every joint of `model` from its effective inertia at the middle posture.
    pub fn new(model: &Model) -> Self {
        let mut data = Data::new(model);
        crate::crba::crba(model, &mut data, &model.middle_posture());
        let inverse = data.mass.clone().try_inverse();
        let w = CONTACT_FREQUENCY;
        let mut stiffness = Vec::with_capacity(model.nv());
        let mut damping = Vec::with_capacity(model.nv());
        for i in 0..model.nv() {
            let inertia = inverse
                .as_ref()
                .map(|m| 1.0 / m[(i, i)])
                .filter(|v| v.is_finite() && *v > 0.0)
                .unwrap_or(data.mass[(i, i)]);
            stiffness.push(inertia * w * w);
            damping.push(2.0 * CONTACT_DAMPING_RATIO * inertia * w);
        }
        Self { stiffness, damping }
    }

    /// The stiffness of joint `i`'s contact (N m/rad).
    pub fn stiffness(&self, i: usize) -> f64 {
        self.stiffness[i]
    }

    /// The damping of joint `i`'s contact (N m s/rad).
    pub fn damping(&self, i: usize) -> f64 {
        self.damping[i]
    }

    /// Adds the contact torques at `q`, `dq` to `tau`.
    #[inline(always)]
    pub fn add_torques(&self, model: &Model, q: &[f64], dq: &[f64], tau: &mut [f64]) {
        for (i, joint) in model.joints().iter().enumerate() {
            let (k, d) = (self.stiffness[i], self.damping[i]);
            let limits = &joint.limits;
            if q[i] < limits.lower {
                tau[i] += (k * (limits.lower - q[i]) - d * dq[i]).max(0.0);
            } else if q[i] > limits.upper {
                tau[i] += (k * (limits.upper - q[i]) - d * dq[i]).min(0.0);
            }
        }
    }
}

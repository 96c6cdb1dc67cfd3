//! Joint position limits (where the URDF gives them) as a stiff, critically damped, one-sided contact that only pushes a joint back into
//! its range; spring and damper follow the joint's effective inertia at the current posture (why,
//! and the frequencies: docs/decisions.md, Plant).

use crate::data::Data;
use crate::model::Model;

/// The lowest natural frequency of the limit contact (rad/s).
pub const CONTACT_FREQUENCY: f64 = 200.0;

/// The penetration (rad) aimed at under the joint's full effort, if the step allows it.
pub const STATIC_PENETRATION: f64 = 0.002;

/// The highest contact frequency as a fraction of the step rate: `w <= MAX_FREQUENCY_STEPS / dt`.
pub const MAX_FREQUENCY_STEPS: f64 = 0.35;

/// Damping ratio of the limit contact.
pub const CONTACT_DAMPING_RATIO: f64 = 1.0;

/// The limit contact of every joint.
#[derive(Debug, Clone, PartialEq)]
pub struct LimitContact {
    frequency: Vec<f64>,
    stiffness: Vec<f64>,
    damping: Vec<f64>,
}

impl LimitContact {
    /// Sizes the contact of every joint of `model` for integration steps of `dt` seconds, with the
    /// spring and damper set for the middle posture.
    pub fn new(model: &Model, dt: f64) -> Self {
        let n = model.nv();
        let mut data = Data::new(model);
        let (mut scratch, mut inertia) = (vec![0.0; n], vec![0.0; n]);
        crate::cholesky::effective_inertia(
            model,
            &mut data,
            &model.middle_posture(),
            &mut scratch,
            &mut inertia,
        );
        let cap = (MAX_FREQUENCY_STEPS / dt).max(CONTACT_FREQUENCY);
        let frequency = (0..n)
            .map(|i| match model.joint(i).limits.effort {
                Some(effort) => {
                    let for_effort = (effort / (STATIC_PENETRATION * inertia[i])).sqrt();
                    for_effort.clamp(CONTACT_FREQUENCY, cap)
                }
                None => CONTACT_FREQUENCY,
            })
            .collect();
        let mut contact = Self {
            frequency,
            stiffness: vec![0.0; n],
            damping: vec![0.0; n],
        };
        contact.set_inertia(&inertia);
        contact
    }

    /// Sets every joint's spring and damper for effective inertias `inertia` (kg m^2, from
    /// [`crate::cholesky::effective_inertia`] at the current posture). Allocation-free.
    pub fn set_inertia(&mut self, inertia: &[f64]) {
        for (i, &inertia) in inertia.iter().enumerate() {
            let w = self.frequency[i];
            self.stiffness[i] = inertia * w * w;
            self.damping[i] = 2.0 * CONTACT_DAMPING_RATIO * inertia * w;
        }
    }

    /// Whether a joint is past, or within one step's travel (`|dq| dt`, at least 10 mrad) of, a
    /// limit: the steps that need [`LimitContact::set_inertia`].
    pub fn near_limit(&self, model: &Model, q: &[f64], dq: &[f64], dt: f64) -> bool {
        model.joints().iter().zip(q).zip(dq).any(|((j, &q), &v)| {
            let margin = (2.0 * v.abs() * dt).max(0.01);
            j.limits
                .position
                .is_some_and(|p| q < p.lower + margin || q > p.upper - margin)
        })
    }

    /// The contact frequency of joint `i` (rad/s).
    pub fn frequency(&self, i: usize) -> f64 {
        self.frequency[i]
    }

    /// The stiffness of joint `i`'s contact (N m/rad) at the posture of the last update.
    pub fn stiffness(&self, i: usize) -> f64 {
        self.stiffness[i]
    }

    /// The damping of joint `i`'s contact (N m s/rad) at the posture of the last update.
    pub fn damping(&self, i: usize) -> f64 {
        self.damping[i]
    }

    /// Adds the contact torques at `q`, `dq` to `tau`.
    #[inline(always)]
    pub fn add_torques(&self, model: &Model, q: &[f64], dq: &[f64], tau: &mut [f64]) {
        for (i, joint) in model.joints().iter().enumerate() {
            let (k, d) = (self.stiffness[i], self.damping[i]);
            let Some(limits) = &joint.limits.position else {
                continue;
            };
            if q[i] < limits.lower {
                tau[i] += (k * (limits.lower - q[i]) - d * dq[i]).max(0.0);
            } else if q[i] > limits.upper {
                tau[i] += (k * (limits.upper - q[i]) - d * dq[i]).min(0.0);
            }
        }
    }
}

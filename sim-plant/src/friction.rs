//! Joint friction: viscous damping plus smoothed Coulomb friction, from the URDF `<dynamics>`.
//!
//! `tau_f = -damping * dq - friction * tanh(dq / COULOMB_SMOOTHING)`. The `tanh` replaces the
//! discontinuous `sign(dq)`: below about [`COULOMB_SMOOTHING`] the friction acts like a viscous
//! damper of `friction / COULOMB_SMOOTHING`, which keeps explicit integrators stable at 1 kHz
//! (RK4 needs `dt * friction / (COULOMB_SMOOTHING * inertia) < 2.7`; exo4's lightest joint gives
//! about 1.1 at dt = 1 ms). The torque is always dissipative (`tau_f * dq <= 0`).

use crate::model::Model;

/// The velocity scale (rad/s) of the smoothed Coulomb friction.
pub const COULOMB_SMOOTHING: f64 = 0.01;

/// Which friction the simulator applies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FrictionMode {
    /// Viscous damping and (smoothed) Coulomb friction.
    #[default]
    Full,
    /// Viscous damping only.
    Viscous,
    /// No friction.
    None,
}

/// The friction torque of one joint with `damping` and Coulomb `friction` at velocity `dq`.
#[inline(always)]
pub fn joint_friction(mode: FrictionMode, damping: f64, friction: f64, dq: f64) -> f64 {
    match mode {
        FrictionMode::Full => -damping * dq - friction * (dq / COULOMB_SMOOTHING).tanh(),
        FrictionMode::Viscous => -damping * dq,
        FrictionMode::None => 0.0,
    }
}

/// Adds every joint's friction torque at velocities `dq` to `tau`.
#[inline(always)]
pub fn add_friction(model: &Model, mode: FrictionMode, dq: &[f64], tau: &mut [f64]) {
    if mode == FrictionMode::None {
        return;
    }
    for ((t, joint), &v) in tau.iter_mut().zip(model.joints()).zip(dq) {
        *t += joint_friction(mode, joint.damping, joint.friction, v);
    }
}

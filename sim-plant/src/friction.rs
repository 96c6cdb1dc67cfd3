//! Joint friction from the URDF `<dynamics>`: `tau_f = -damping dq - friction tanh(dq / eps)`,
//! always dissipative, with `eps` ([`smoothing`]) widened where the joint is light at the current
//! posture (why: docs/decisions.md, Plant).

use crate::model::Model;

/// The smallest velocity scale (rad/s) of the smoothed Coulomb friction.
pub const COULOMB_SMOOTHING: f64 = 0.01;

/// The largest `dt * friction / (eps * I)` allowed (the linearised friction damping per step).
pub const STABILITY_MARGIN: f64 = 0.5;

/// The smoothing velocity (rad/s) for Coulomb `friction` (N m) on a joint of effective inertia
/// `inertia` (kg m^2) at step `dt` (s).
#[inline(always)]
pub fn smoothing(friction: f64, inertia: f64, dt: f64) -> f64 {
    let stable = friction * dt / (STABILITY_MARGIN * inertia);
    if stable.is_finite() {
        stable.max(COULOMB_SMOOTHING)
    } else {
        COULOMB_SMOOTHING
    }
}

/// Which friction the simulator applies (by name, `full`, `viscous` or `none`, in files and on the
/// command line).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "process",
    derive(serde::Serialize, serde::Deserialize, clap::ValueEnum),
    serde(rename_all = "kebab-case")
)]
pub enum FrictionMode {
    /// Viscous damping and (smoothed) Coulomb friction.
    #[default]
    Full,
    /// Viscous damping only.
    Viscous,
    /// No friction.
    None,
}

/// The friction torque of one joint with `damping` and Coulomb `friction` smoothed over `eps`
/// (rad/s) at velocity `dq`.
#[inline(always)]
pub fn joint_friction(mode: FrictionMode, damping: f64, friction: f64, eps: f64, dq: f64) -> f64 {
    match mode {
        FrictionMode::Full => -damping * dq - friction * (dq / eps).tanh(),
        FrictionMode::Viscous => -damping * dq,
        FrictionMode::None => 0.0,
    }
}

/// Adds every joint's friction torque at velocities `dq` to `tau`, with Coulomb smoothing
/// velocities `eps` (one per joint).
#[inline(always)]
pub fn add_friction(model: &Model, mode: FrictionMode, eps: &[f64], dq: &[f64], tau: &mut [f64]) {
    if mode == FrictionMode::None {
        return;
    }
    for (((t, joint), &v), &e) in tau.iter_mut().zip(model.joints()).zip(dq).zip(eps) {
        *t += joint_friction(mode, joint.damping, joint.friction, e, v);
    }
}

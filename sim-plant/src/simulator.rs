//! The simulator: `M(q) ddq + C(q, dq) dq + g(q) = tau + tau_friction(dq) + tau_limits(q, dq)`,
//! integrated with the torque held over each step.

use crate::cholesky;
use crate::data::Data;
use crate::energy;
use crate::friction::{COULOMB_SMOOTHING, FrictionMode, add_friction, smoothing};
use crate::integrator::{self, Integrator, Workspace};
use crate::limits::LimitContact;
use crate::model::Model;

/// How the simulator integrates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimOptions {
    /// Step (s), default 1 ms.
    pub dt: f64,
    /// Integration scheme, default RK4.
    pub integrator: Integrator,
    /// Which friction to apply, default full (viscous and Coulomb).
    pub friction: FrictionMode,
    /// Whether the joint limits push back (stiff one-sided contact), default true.
    pub limits: bool,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            dt: 1e-3,
            integrator: Integrator::Rk4,
            friction: FrictionMode::Full,
            limits: true,
        }
    }
}

/// The joint positions (rad) and velocities (rad/s) of the robot.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// Joint positions (rad).
    pub q: Vec<f64>,
    /// Joint velocities (rad/s).
    pub dq: Vec<f64>,
}

impl State {
    /// At rest at posture `q`.
    pub fn at_rest(q: Vec<f64>) -> Self {
        let dq = vec![0.0; q.len()];
        Self { q, dq }
    }
}

/// Why a simulator could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// The step is not a positive finite number.
    #[error("dt must be a positive finite number of seconds, got {0}")]
    BadStep(f64),
    /// RK4 would diverge: the fastest viscous decay of the model is too fast for the step.
    #[error(
        "RK4 with dt = {dt} s is unstable for this robot: the viscous damping of joint \"{joint}\" \
         against the inertia it moves decays at {rate:.4e} 1/s (largest eigenvalue of M^-1 D at the \
         middle posture), dt * rate = {:.3} > {RK4_STABILITY}; use the semi-implicit integrator \
         (damping taken implicitly, stable for any damping) or dt <= {max_dt:.3e} s",
        dt * rate
    )]
    TooStiff {
        /// The joint that dominates the fastest decay.
        joint: String,
        /// The largest eigenvalue of `M^-1 D` (1/s).
        rate: f64,
        /// The step (s).
        dt: f64,
        /// The largest stable step, `RK4_STABILITY / rate` (s).
        max_dt: f64,
    },
}

/// RK4's stability limit on the negative real axis: `h lambda` must not exceed it (2.785...).
pub const RK4_STABILITY: f64 = 2.785;

/// Why a step was refused; the state is left unchanged.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum StepError {
    /// A vector does not have one entry per joint.
    #[error("{what} has {got} entries, the robot has {expected} joints")]
    Length {
        /// Which vector (`tau`, `q`, `dq`).
        what: &'static str,
        /// The model's number of joints.
        expected: usize,
        /// The vector's length.
        got: usize,
    },
    /// A value is NaN or infinite (an input, or the integration diverged).
    #[error("{what}[{joint}] is not finite")]
    NonFinite {
        /// Which vector (`tau`, `q`, `dq`).
        what: &'static str,
        /// The joint index.
        joint: usize,
    },
}

/// Integrates one [`Model`] with preallocated buffers: [`Simulator::step`] allocates nothing.
#[derive(Debug, Clone)]
pub struct Simulator {
    model: Model,
    data: Data,
    options: SimOptions,
    contact: LimitContact,
    workspace: Workspace,
    tau_total: Vec<f64>,
    backup_q: Vec<f64>,
    backup_dq: Vec<f64>,
    /// Effective joint inertias at the start of the step (when friction or a limit needs them).
    inertia: Vec<f64>,
    scratch: Vec<f64>,
    /// Coulomb smoothing velocity per joint for the current step.
    eps: Vec<f64>,
    coulomb: bool,
    /// The step over which viscous damping is taken implicitly (semi-implicit with damping), or 0.
    implicit_h: f64,
}

impl Simulator {
    /// A simulator for `model`; fails if `options.dt` is not positive and finite, or if RK4 would
    /// diverge on the model's viscous damping at this step ([`SimError::TooStiff`]).
    pub fn new(model: Model, options: SimOptions) -> Result<Self, SimError> {
        if !(options.dt.is_finite() && options.dt > 0.0) {
            return Err(SimError::BadStep(options.dt));
        }
        let n = model.nv();
        let coulomb = options.friction == FrictionMode::Full
            && model.joints().iter().any(|j| j.friction > 0.0);
        let damped = options.friction != FrictionMode::None
            && model.joints().iter().any(|j| j.damping > 0.0);
        if damped && options.integrator == Integrator::Rk4 {
            check_rk4_stiffness(&model, options.dt)?;
        }
        let implicit_h = if damped && options.integrator == Integrator::SemiImplicitEuler {
            options.dt
        } else {
            0.0
        };
        let mut simulator = Self {
            data: Data::new(&model),
            contact: LimitContact::new(&model, options.dt),
            workspace: Workspace::new(n),
            tau_total: vec![0.0; n],
            backup_q: vec![0.0; n],
            backup_dq: vec![0.0; n],
            inertia: vec![0.0; n],
            scratch: vec![0.0; n],
            eps: vec![COULOMB_SMOOTHING; n],
            coulomb,
            implicit_h,
            model,
            options,
        };
        let q = simulator.model.middle_posture();
        simulator.update_posture(&q, false);
        Ok(simulator)
    }

    /// The robot.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The options.
    pub fn options(&self) -> &SimOptions {
        &self.options
    }

    /// The joint-limit contact (stiffness and damping per joint, at the posture of the last step
    /// that needed them).
    pub fn limit_contact(&self) -> &LimitContact {
        &self.contact
    }

    /// The Coulomb smoothing velocity of joint `i` (rad/s) used in the last step (see
    /// [`crate::friction`]).
    ///
    /// # Panics
    /// If `i` is not a joint index (`i >= model().nv()`).
    pub fn friction_smoothing(&self, i: usize) -> f64 {
        self.eps[i]
    }

    /// Re-reads the effective inertias at `q` for the Coulomb smoothing and (if `contact`) the
    /// limit contact.
    fn update_posture(&mut self, q: &[f64], contact: bool) {
        crate::cholesky::effective_inertia(
            &self.model,
            &mut self.data,
            q,
            &mut self.scratch,
            &mut self.inertia,
        );
        if contact {
            self.contact.set_inertia(&self.inertia);
        }
        if self.coulomb {
            for (i, joint) in self.model.joints().iter().enumerate() {
                self.eps[i] = smoothing(joint.friction, self.inertia[i], self.options.dt);
            }
        }
    }

    /// Advances `state` by `dt` under `tau` (N m, held over the step), with friction and limit
    /// torques added inside. On error `state` is unchanged.
    pub fn step(&mut self, state: &mut State, tau: &[f64]) -> Result<(), StepError> {
        let n = self.model.nv();
        for (what, v) in [("tau", tau), ("q", &state.q[..]), ("dq", &state.dq[..])] {
            if v.len() != n {
                return Err(StepError::Length {
                    what,
                    expected: n,
                    got: v.len(),
                });
            }
            if let Some(joint) = v.iter().position(|x| !x.is_finite()) {
                return Err(StepError::NonFinite { what, joint });
            }
        }
        self.backup_q.copy_from_slice(&state.q);
        self.backup_dq.copy_from_slice(&state.dq);
        let contact = self.options.limits
            && self
                .contact
                .near_limit(&self.model, &state.q, &state.dq, self.options.dt);
        // The posture update factors M(q) at the start of the step; the integrator's first stage
        // is at that same q and reuses the factor instead of computing it again (not when the
        // stage factors M + h D instead).
        let update = contact || self.coulomb;
        if update {
            self.update_posture(&state.q, contact);
        }
        let mut factored = update && self.implicit_h == 0.0;
        let implicit_h = self.implicit_h;
        let Self {
            model,
            data,
            options,
            contact,
            workspace,
            tau_total,
            eps,
            ..
        } = self;
        let accel = |q: &[f64], dq: &[f64], ddq: &mut [f64]| {
            accelerations(
                model, data, options, contact, eps, tau, tau_total, q, dq, ddq, factored,
                implicit_h,
            );
            factored = false;
        };
        integrator::step(
            options.integrator,
            workspace,
            &mut state.q,
            &mut state.dq,
            options.dt,
            accel,
        );
        let bad = [("q", &state.q), ("dq", &state.dq)]
            .into_iter()
            .find_map(|(what, v)| {
                v.iter()
                    .position(|x| !x.is_finite())
                    .map(|joint| (what, joint))
            });
        if let Some((what, joint)) = bad {
            state.q.copy_from_slice(&self.backup_q);
            state.dq.copy_from_slice(&self.backup_dq);
            return Err(StepError::NonFinite { what, joint });
        }
        Ok(())
    }

    /// The accelerations the simulator integrates at (`q`, `dq`) under `tau`, into `ddq`
    /// (friction and limits as configured, with the contact and smoothing of the last step).
    ///
    /// # Panics
    /// If a slice's length is not the model's number of joints.
    pub fn accelerations(&mut self, q: &[f64], dq: &[f64], tau: &[f64], ddq: &mut [f64]) {
        let Self {
            model,
            data,
            options,
            contact,
            tau_total,
            eps,
            ..
        } = self;
        accelerations(
            model, data, options, contact, eps, tau, tau_total, q, dq, ddq, false, 0.0,
        );
    }

    /// The total mechanical energy (kinetic plus gravitational potential, J) of `state`.
    ///
    /// # Panics
    /// If `state.q` or `state.dq` does not have one entry per joint (unlike [`Simulator::step`],
    /// which refuses such a state with [`StepError::Length`]).
    pub fn energy(&mut self, state: &State) -> f64 {
        energy::kinetic(&self.model, &mut self.data, &state.q, &state.dq)
            + energy::potential(&self.model, &mut self.data, &state.q)
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn accelerations(
    model: &Model,
    data: &mut Data,
    options: &SimOptions,
    contact: &LimitContact,
    eps: &[f64],
    tau: &[f64],
    tau_total: &mut [f64],
    q: &[f64],
    dq: &[f64],
    ddq: &mut [f64],
    factored: bool,
    implicit_h: f64,
) {
    tau_total.copy_from_slice(tau);
    add_friction(model, options.friction, eps, dq, tau_total);
    if options.limits {
        contact.add_torques(model, q, dq, tau_total);
    }
    // CRBA + LTL rather than ABA, and the reused factor: docs/decisions.md, Plant.
    // `factored`: data holds the factor of M at this q (from the posture update).
    // `implicit_h > 0`: (M + h D)^-1, the semi-implicit step's implicit damping.
    let solved = if factored {
        cholesky::forward_dynamics_factored(model, data, q, dq, tau_total)
    } else {
        cholesky::forward_dynamics_implicit(model, data, q, dq, tau_total, implicit_h)
    };
    ddq.copy_from_slice(solved);
}

/// Refuses RK4 at `dt` when `dt` times the largest eigenvalue of `M^-1 D` (the fastest viscous
/// decay, at the middle posture) exceeds [`RK4_STABILITY`].
fn check_rk4_stiffness(model: &Model, dt: f64) -> Result<(), SimError> {
    let mut data = Data::new(model);
    crate::crba::crba(model, &mut data, &model.middle_posture());
    let Some(m_inv) = data.mass.clone().cholesky().map(|c| c.inverse()) else {
        return Ok(());
    };
    let d: Vec<f64> = model.joints().iter().map(|j| j.damping.sqrt()).collect();
    // D^1/2 M^-1 D^1/2: symmetric, with the eigenvalues of M^-1 D.
    let a = nalgebra::DMatrix::from_fn(model.nv(), model.nv(), |i, j| d[i] * m_inv[(i, j)] * d[j]);
    let eig = a.symmetric_eigen();
    let Some((k, &rate)) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
    else {
        return Ok(());
    };
    if dt * rate <= RK4_STABILITY {
        return Ok(());
    }
    let v = eig.eigenvectors.column(k);
    let joint = v.iamax();
    Err(SimError::TooStiff {
        joint: model.joint(joint).name.clone(),
        rate,
        dt,
        max_dt: RK4_STABILITY / rate,
    })
}

#[cfg(test)]
mod tests {
    use crate::cholesky::{effective_inertia, forward_dynamics, forward_dynamics_factored};
    use crate::data::Data;
    use crate::rng::SplitMix64;

    /// [`super::Simulator::step`] reuses the factor of the posture update in its first stage.
    #[test]
    fn the_factor_left_by_effective_inertia_gives_bit_identical_forward_dynamics() {
        for robot in ["exo4.urdf", "general5.urdf", "planar2.urdf"] {
            let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("tests/data")
                .join(robot);
            let model = crate::urdf::from_file(&path).unwrap();
            let n = model.nv();
            let (mut fresh, mut reused) = (Data::new(&model), Data::new(&model));
            let (mut scratch, mut inertia) = (vec![0.0; n], vec![0.0; n]);
            let mut rng = SplitMix64::new(3);
            for _ in 0..50 {
                let mut draw = |scale: f64| -> Vec<f64> {
                    (0..n).map(|_| rng.uniform(-scale, scale)).collect()
                };
                let (q, dq, tau) = (draw(2.0), draw(3.0), draw(5.0));
                let want = forward_dynamics(&model, &mut fresh, &q, &dq, &tau).to_vec();
                effective_inertia(&model, &mut reused, &q, &mut scratch, &mut inertia);
                let got = forward_dynamics_factored(&model, &mut reused, &q, &dq, &tau);
                for i in 0..n {
                    assert_eq!(got[i].to_bits(), want[i].to_bits(), "{robot} ddq[{i}]");
                }
            }
        }
    }
}

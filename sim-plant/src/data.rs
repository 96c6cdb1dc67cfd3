//! The preallocated workspace of the algorithms: sized once from a [`Model`], nothing allocates after.

use nalgebra::{DMatrix, Matrix3, Vector3};

use crate::model::Model;
use crate::spatial::{ArticulatedInertia, Force, Inertia, Motion, Placement};

/// Workspace and results of the dynamics algorithms for one [`Model`].
#[derive(Debug, Clone)]
pub struct Data {
    /// Orientation of body `i` in its parent at the last `q` (`R0 Rot(axis, q)`).
    pub(crate) rot: Vec<Matrix3<f64>>,
    /// Origin of body `i` in its parent at the last `q` (`p + q R0 axis` for a prismatic joint).
    pub(crate) trans: Vec<Vector3<f64>>,
    /// Body velocities (body frames).
    pub(crate) v: Vec<Motion>,
    /// Body accelerations, or the bias accelerations `c` in ABA (body frames).
    pub(crate) a: Vec<Motion>,
    /// Body forces, or the bias forces `pA` in ABA (body frames).
    pub(crate) f: Vec<Force>,
    /// Joint torques (RNEA output).
    pub(crate) tau: Vec<f64>,
    /// Joint accelerations (forward dynamics output).
    pub(crate) ddq: Vec<f64>,
    /// The joint-space mass matrix (CRBA output).
    pub(crate) mass: DMatrix<f64>,
    /// The factor `L` of `M = L^T L` (lower triangle, the tree's sparsity) of the CRBA forward
    /// dynamics.
    pub(crate) chol: DMatrix<f64>,
    /// Composite rigid-body inertias (CRBA).
    pub(crate) composite: Vec<Inertia>,
    /// Articulated-body inertias (ABA).
    pub(crate) ia: Vec<ArticulatedInertia>,
    /// `U = IA S` (ABA).
    pub(crate) u: Vec<Force>,
    /// `D = S^T U` (ABA).
    pub(crate) d: Vec<f64>,
    /// `u = tau - S^T pA` (ABA).
    pub(crate) uu: Vec<f64>,
    /// Placement of every body frame in the base (forward kinematics).
    pub(crate) placements: Vec<Placement>,
    /// Placement of the tip frame in the base (forward kinematics).
    pub(crate) tip: Placement,
}

impl Data {
    /// Allocates the workspace for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.nv();
        Self {
            rot: vec![Matrix3::identity(); n],
            trans: vec![Vector3::zeros(); n],
            v: vec![Motion::zero(); n],
            a: vec![Motion::zero(); n],
            f: vec![Force::zero(); n],
            tau: vec![0.0; n],
            ddq: vec![0.0; n],
            mass: DMatrix::zeros(n, n),
            chol: DMatrix::zeros(n, n),
            composite: vec![Inertia::zero(); n],
            ia: vec![ArticulatedInertia::zero(); n],
            u: vec![Force::zero(); n],
            d: vec![0.0; n],
            uu: vec![0.0; n],
            placements: vec![Placement::identity(); n],
            tip: Placement::identity(),
        }
    }

    /// The mass matrix from the last [`crate::crba::crba`].
    pub fn mass_matrix(&self) -> &DMatrix<f64> {
        &self.mass
    }

    /// The torques from the last RNEA call.
    pub fn tau(&self) -> &[f64] {
        &self.tau
    }

    /// The accelerations from the last forward dynamics call.
    pub fn ddq(&self) -> &[f64] {
        &self.ddq
    }

    /// The placement of body `i` in the base from the last forward kinematics.
    pub fn body_placement(&self, i: usize) -> &Placement {
        &self.placements[i]
    }

    /// The placement of the tip frame in the base from the last forward kinematics.
    pub fn tip_placement(&self) -> &Placement {
        &self.tip
    }

    /// Updates every body's placement in its parent for `q` (the first step of every algorithm).
    #[inline(always)]
    pub(crate) fn update_joints(&mut self, model: &Model, q: &[f64]) {
        for (i, (joint, &qi)) in model.joints().iter().zip(q).enumerate() {
            (self.rot[i], self.trans[i]) = joint.transform(qi);
        }
    }
}

/// Panics with a clear message when a vector's length is not the model's `nv`.
#[inline(always)]
pub(crate) fn check_len(model: &Model, name: &str, v: &[f64]) {
    assert!(
        v.len() == model.nv(),
        "{name} has {} entries, the model has {} joints",
        v.len(),
        model.nv()
    );
}

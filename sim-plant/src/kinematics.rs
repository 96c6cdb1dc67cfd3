//! Forward kinematics: the placement of every body frame and of the tip in the base.

use nalgebra::Vector3;

use crate::data::{Data, check_len};
use crate::model::Model;
use crate::spatial::Placement;

/// Computes the placement in the base of every body frame and of the tip (into `data`).
///
/// # Panics
/// If `q.len() != model.nv()`.
pub fn forward_kinematics(model: &Model, data: &mut Data, q: &[f64]) {
    check_len(model, "q", q);
    data.update_rotations(model, q);
    let mut parent = Placement::identity();
    for (i, joint) in model.joints().iter().enumerate() {
        let local = Placement {
            rotation: data.rot[i],
            translation: joint.placement.translation,
        };
        parent = parent.compose(&local);
        data.placements[i] = parent;
    }
    data.tip = parent.compose(model.tip_placement());
}

/// The position of the tip frame (the last link, including fixed joints after the last revolute
/// joint, e.g. exo4's `hand`) in the base.
///
/// # Panics
/// If `q.len() != model.nv()`.
pub fn tip_position(model: &Model, data: &mut Data, q: &[f64]) -> Vector3<f64> {
    forward_kinematics(model, data, q);
    data.tip.translation
}

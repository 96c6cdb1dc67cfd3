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
    data.update_joints(model, q);
    for i in 0..model.nv() {
        let local = Placement {
            rotation: data.rot[i],
            translation: data.trans[i],
        };
        data.placements[i] = match model.parents()[i] {
            Some(k) => data.placements[k].compose(&local),
            None => Placement::identity().compose(&local),
        };
    }
    let tip = model.tip();
    data.tip = match tip.body {
        Some(b) => data.placements[b].compose(&tip.placement),
        None => tip.placement,
    };
}

/// The position of the tip frame (the last link in model order, e.g. exo4's `hand`) in the base.
///
/// # Panics
/// If `q.len() != model.nv()`.
pub fn tip_position(model: &Model, data: &mut Data, q: &[f64]) -> Vector3<f64> {
    forward_kinematics(model, data, q);
    data.tip.translation
}

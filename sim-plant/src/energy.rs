//! Mechanical energy: kinetic `0.5 dq^T M(q) dq` and gravitational potential.

use crate::data::{Data, check_len};
use crate::kinematics::forward_kinematics;
use crate::model::Model;
use crate::spatial::Motion;

/// The kinetic energy (J), summed over bodies as `0.5 v^T I v`.
///
/// # Panics
/// If a slice's length is not `model.nv()`.
pub fn kinetic(model: &Model, data: &mut Data, q: &[f64], dq: &[f64]) -> f64 {
    check_len(model, "q", q);
    check_len(model, "dq", dq);
    data.update_joints(model, q);
    let mut energy = 0.0;
    for (i, joint) in model.joints().iter().enumerate() {
        let v_parent = model.parents()[i].map_or(Motion::zero(), |k| data.v[k]);
        let mut v = v_parent.to_child(&data.rot[i], &data.trans[i]);
        joint.add_motion(&mut v, dq[i]);
        energy += 0.5 * v.dot(&model.body_inertia(i).apply(&v));
        data.v[i] = v;
    }
    energy
}

/// The gravitational potential energy (J), zero with every centre of mass at the base's height.
///
/// # Panics
/// If `q.len() != model.nv()`.
pub fn potential(model: &Model, data: &mut Data, q: &[f64]) -> f64 {
    forward_kinematics(model, data, q);
    (0..model.nv())
        .map(|i| {
            let body = model.body_inertia(i);
            let com = data.placements[i].act_point(&body.com());
            -body.mass * model.gravity.dot(&com)
        })
        .sum()
}

//! The composite rigid-body algorithm: the joint-space mass matrix `M(q)`.

use crate::data::{Data, check_len};
use crate::model::Model;
use crate::spatial::{Motion, Placement};

/// Computes the (symmetric, full) mass matrix `M(q)` into `data` ([`Data::mass_matrix`]).
///
/// # Panics
/// If `q.len() != model.nv()`.
pub fn crba(model: &Model, data: &mut Data, q: &[f64]) {
    check_len(model, "q", q);
    data.update_rotations(model, q);
    crba_at_current_rotations(model, data);
}

/// CRBA with the joint rotations already in `data` (from an algorithm run at the same `q`).
pub(crate) fn crba_at_current_rotations(model: &Model, data: &mut Data) {
    let n = model.nv();
    for i in 0..n {
        data.composite[i] = *model.body_inertia(i);
    }
    for i in (1..n).rev() {
        let x = Placement {
            rotation: data.rot[i],
            translation: model.joint(i).placement.translation,
        };
        let up = data.composite[i].to_parent(&x);
        data.composite[i - 1] = data.composite[i - 1].add(&up);
    }
    for i in 0..n {
        let axis = model.joint(i).axis;
        let mut f = data.composite[i].apply(&Motion {
            w: axis,
            v: nalgebra::Vector3::zeros(),
        });
        data.mass[(i, i)] = axis.dot(&f.n);
        for j in (0..i).rev() {
            f = f.to_parent(&data.rot[j + 1], &model.joint(j + 1).placement.translation);
            let mij = model.joint(j).axis.dot(&f.n);
            data.mass[(i, j)] = mij;
            data.mass[(j, i)] = mij;
        }
    }
}

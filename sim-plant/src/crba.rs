//! The composite rigid-body algorithm: the joint-space mass matrix `M(q)`.

use crate::data::{Data, check_len};
use crate::model::Model;
use crate::spatial::Placement;

/// Computes the (symmetric, full) mass matrix `M(q)` into `data` ([`Data::mass_matrix`]).
///
/// # Panics
/// If `q.len() != model.nv()`.
pub fn crba(model: &Model, data: &mut Data, q: &[f64]) {
    check_len(model, "q", q);
    data.update_joints(model, q);
    crba_at_current_rotations(model, data);
}

/// CRBA with the joint placements already in `data` (from an algorithm run at the same `q`).
/// `M[i][j]` is written for `j` = `i` and its ancestors; the other entries stay 0 (set by
/// [`Data::new`], the tree's structure never changes).
pub(crate) fn crba_at_current_rotations(model: &Model, data: &mut Data) {
    let n = model.nv();
    for i in 0..n {
        data.composite[i] = *model.body_inertia(i);
    }
    for i in (0..n).rev() {
        if let Some(k) = model.parents()[i] {
            let x = Placement {
                rotation: data.rot[i],
                translation: data.trans[i],
            };
            let up = data.composite[i].to_parent(&x);
            data.composite[k] = data.composite[k].add(&up);
        }
    }
    for i in 0..n {
        let joint = model.joint(i);
        let mut f = data.composite[i].apply(&joint.motion(1.0));
        data.mass[(i, i)] = joint.project(&f);
        let mut child = i;
        while let Some(j) = model.parents()[child] {
            f = f.to_parent(&data.rot[child], &data.trans[child]);
            let mij = model.joint(j).project(&f);
            data.mass[(i, j)] = mij;
            data.mass[(j, i)] = mij;
            child = j;
        }
    }
}

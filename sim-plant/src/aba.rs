//! The articulated-body algorithm: forward dynamics `ddq = M(q)^-1 (tau - C(q, dq) dq - g(q))` in
//! O(n), over the tree's parent array.

use nalgebra::Vector3;

use crate::data::{Data, check_len};
use crate::model::Model;
use crate::spatial::{ArticulatedInertia, Force, Motion};

/// Forward dynamics (no friction, no limits): the accelerations for torques `tau`, into `data`.
///
/// # Panics
/// If a slice's length is not `model.nv()`.
pub fn aba<'d>(model: &Model, data: &'d mut Data, q: &[f64], dq: &[f64], tau: &[f64]) -> &'d [f64] {
    check_len(model, "q", q);
    check_len(model, "dq", dq);
    check_len(model, "tau", tau);
    data.update_joints(model, q);
    let n = model.nv();
    let parents = model.parents();

    // Pass 1: velocities, bias accelerations c (in data.a) and bias forces pA (in data.f).
    for i in 0..n {
        let joint = model.joint(i);
        let v_parent = parents[i].map_or(Motion::zero(), |k| data.v[k]);
        let mut v = v_parent.to_child(&data.rot[i], &data.trans[i]);
        let vj = joint.motion(dq[i]);
        let c = v.cross_motion(&vj);
        joint.add_motion(&mut v, dq[i]);
        let inertia = model.body_inertia(i);
        data.ia[i] = ArticulatedInertia::from_rigid(inertia);
        data.f[i] = v.cross_force(&inertia.apply(&v));
        data.a[i] = c;
        data.v[i] = v;
    }

    // Pass 2: articulated inertias and bias forces, leaves to root.
    for i in (0..n).rev() {
        let joint = model.joint(i);
        let ia = data.ia[i];
        // U = IA S: the first (revolute) or second (prismatic) block column applied to the axis.
        let u = ia.apply(&joint.motion(1.0));
        let d = joint.project(&u);
        let uu = tau[i] - joint.project(&data.f[i]);
        data.u[i] = u;
        data.d[i] = d;
        data.uu[i] = uu;
        if let Some(k) = parents[i] {
            let inv_d = 1.0 / d;
            let un = u.n * inv_d;
            let ia_reduced = ArticulatedInertia {
                a: ia.a - un * u.n.transpose(),
                b: ia.b - un * u.f.transpose(),
                c: ia.c - u.f * inv_d * u.f.transpose(),
            };
            let c = data.a[i];
            let ic = ia_reduced.apply(&c);
            let pa = Force {
                n: data.f[i].n + ic.n + u.n * (uu * inv_d),
                f: data.f[i].f + ic.f + u.f * (uu * inv_d),
            };
            let (r, p) = (&data.rot[i], &data.trans[i]);
            ia_reduced.add_to_parent(r, p, &mut data.ia[k]);
            let up = pa.to_parent(r, p);
            data.f[k].n += up.n;
            data.f[k].f += up.f;
        }
    }

    // Pass 3: accelerations, root to leaves; the base accelerates upwards at g (data.a becomes the
    // body accelerations).
    let base_a = Motion {
        w: Vector3::zeros(),
        v: -model.gravity,
    };
    for i in 0..n {
        let joint = model.joint(i);
        let a_parent = parents[i].map_or(base_a, |k| data.a[k]);
        let mut a = a_parent.to_child(&data.rot[i], &data.trans[i]);
        a.w += data.a[i].w;
        a.v += data.a[i].v;
        let u = &data.u[i];
        let ddq = (data.uu[i] - (u.n.dot(&a.w) + u.f.dot(&a.v))) / data.d[i];
        joint.add_motion(&mut a, ddq);
        data.ddq[i] = ddq;
        data.a[i] = a;
    }
    &data.ddq
}

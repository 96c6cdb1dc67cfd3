//! The articulated-body algorithm: forward dynamics `ddq = M(q)^-1 (tau - C(q, dq) dq - g(q))` in O(n).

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
    data.update_rotations(model, q);
    let n = model.nv();

    // Pass 1: velocities, bias accelerations c (in data.a) and bias forces pA (in data.f).
    let mut v_parent = Motion::zero();
    for i in 0..n {
        let joint = model.joint(i);
        let mut v = v_parent.to_child(&data.rot[i], &joint.placement.translation);
        let wj = joint.axis * dq[i];
        // c = v x (S dq), with S dq purely angular.
        let c = Motion {
            w: v.w.cross(&wj),
            v: v.v.cross(&wj),
        };
        v.w += wj;
        let inertia = model.body_inertia(i);
        data.ia[i] = ArticulatedInertia::from_rigid(inertia);
        data.f[i] = v.cross_force(&inertia.apply(&v));
        data.a[i] = c;
        data.v[i] = v;
        v_parent = v;
    }

    // Pass 2: articulated inertias and bias forces, tip to base.
    for i in (0..n).rev() {
        let joint = model.joint(i);
        let axis = &joint.axis;
        let ia = data.ia[i];
        // U = IA S for S = (axis, 0): the first block column applied to the axis.
        let u = Force {
            n: ia.a * axis,
            f: ia.b.tr_mul(axis),
        };
        let d = axis.dot(&u.n);
        let uu = tau[i] - axis.dot(&data.f[i].n);
        data.u[i] = u;
        data.d[i] = d;
        data.uu[i] = uu;
        if i > 0 {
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
            let (r, p) = (&data.rot[i], &joint.placement.translation);
            ia_reduced.add_to_parent(r, p, &mut data.ia[i - 1]);
            let up = pa.to_parent(r, p);
            data.f[i - 1].n += up.n;
            data.f[i - 1].f += up.f;
        }
    }

    // Pass 3: accelerations, base to tip; the base accelerates upwards at g.
    let mut a_parent = Motion {
        w: Vector3::zeros(),
        v: -model.gravity,
    };
    for i in 0..n {
        let joint = model.joint(i);
        let mut a = a_parent.to_child(&data.rot[i], &joint.placement.translation);
        a.w += data.a[i].w;
        a.v += data.a[i].v;
        let u = &data.u[i];
        let ddq = (data.uu[i] - (u.n.dot(&a.w) + u.f.dot(&a.v))) / data.d[i];
        a.w += joint.axis * ddq;
        data.ddq[i] = ddq;
        a_parent = a;
    }
    &data.ddq
}

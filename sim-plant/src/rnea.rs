//! Recursive Newton-Euler inverse dynamics: `tau = M(q) ddq + C(q, dq) dq + g(q)`.

use crate::data::{Data, check_len};
use crate::model::Model;
use crate::spatial::{Force, Motion};

/// Inverse dynamics `tau = M(q) ddq + C(q, dq) dq + g(q)` (no friction); the result is in `data`.
///
/// # Panics
/// If a slice's length is not `model.nv()`.
pub fn rnea<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    dq: &[f64],
    ddq: &[f64],
) -> &'d [f64] {
    check_len(model, "dq", dq);
    check_len(model, "ddq", ddq);
    pass(model, data, q, |i| dq[i], |i| ddq[i])
}

/// The generalised gravity `g(q)`.
///
/// # Panics
/// If `q.len() != model.nv()`.
pub fn gravity<'d>(model: &Model, data: &'d mut Data, q: &[f64]) -> &'d [f64] {
    pass(model, data, q, |_| 0.0, |_| 0.0)
}

/// The nonlinear effects `C(q, dq) dq + g(q)`.
///
/// # Panics
/// If a slice's length is not `model.nv()`.
pub fn nonlinear_effects<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    dq: &[f64],
) -> &'d [f64] {
    check_len(model, "dq", dq);
    pass(model, data, q, |i| dq[i], |_| 0.0)
}

#[inline(always)]
fn pass<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    dq: impl Fn(usize) -> f64,
    ddq: impl Fn(usize) -> f64,
) -> &'d [f64] {
    check_len(model, "q", q);
    data.update_joints(model, q);
    let n = model.nv();
    // The base accelerates upwards at g: gravity acts on every body without an explicit term.
    let base_a = Motion {
        w: nalgebra::Vector3::zeros(),
        v: -model.gravity,
    };
    for i in 0..n {
        let joint = model.joint(i);
        let (r, p) = (&data.rot[i], &data.trans[i]);
        let (v_parent, a_parent) = match model.parents()[i] {
            Some(k) => (data.v[k], data.a[k]),
            None => (Motion::zero(), base_a),
        };
        let vj = joint.motion(dq(i));
        let mut v = v_parent.to_child(r, p);
        joint.add_motion(&mut v, dq(i));
        let mut a = a_parent.to_child(r, p);
        joint.add_motion(&mut a, ddq(i));
        let bias = v.cross_motion(&vj);
        a.w += bias.w;
        a.v += bias.v;
        let inertia = model.body_inertia(i);
        let momentum = inertia.apply(&v);
        let fa = inertia.apply(&a);
        let gyro = v.cross_force(&momentum);
        data.f[i] = Force {
            n: fa.n + gyro.n,
            f: fa.f + gyro.f,
        };
        data.v[i] = v;
        data.a[i] = a;
    }
    for i in (0..n).rev() {
        let joint = model.joint(i);
        data.tau[i] = joint.project(&data.f[i]);
        if let Some(k) = model.parents()[i] {
            let fp = data.f[i].to_parent(&data.rot[i], &data.trans[i]);
            data.f[k].n += fp.n;
            data.f[k].f += fp.f;
        }
    }
    &data.tau
}

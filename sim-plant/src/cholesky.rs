//! Forward dynamics by CRBA and a factorisation `M = L^T L` that respects the tree (Featherstone's
//! LTL, RBDA section 6.5: `L` has non-zeros only where a joint and its ancestors meet, so a
//! tree factors without fill-in): the alternative to [`crate::aba::aba`] that the simulator uses.

use nalgebra::DMatrix;

use crate::data::{Data, check_len};
use crate::model::Model;
use crate::{crba, rnea};

/// Forward dynamics (no friction, no limits) as `M(q)^-1 (tau - C(q, dq) dq - g(q))`, with the mass
/// matrix from CRBA, the bias from RNEA and the LTL factorisation; result in `data`.
///
/// # Panics
/// If a slice's length is not `model.nv()`.
pub fn forward_dynamics<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    dq: &[f64],
    tau: &[f64],
) -> &'d [f64] {
    forward_dynamics_implicit(model, data, q, dq, tau, 0.0)
}

/// The velocity change per second of a semi-implicit step of `h` seconds with the joints' viscous
/// damping `D` taken implicitly: `(M(q) + h D)^-1 (tau - C(q, dq) dq - g(q))`, where `tau`
/// already holds `-D dq` (MuJoCo's implicit damping). `h = 0` is [`forward_dynamics`].
pub(crate) fn forward_dynamics_implicit<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    dq: &[f64],
    tau: &[f64],
    h: f64,
) -> &'d [f64] {
    check_len(model, "tau", tau);
    rnea::nonlinear_effects(model, data, q, dq);
    // RNEA left the joint placements at q in data.
    crba::crba_at_current_rotations(model, data);
    data.chol.copy_from(&data.mass);
    if h > 0.0 {
        for (i, joint) in model.joints().iter().enumerate() {
            data.chol[(i, i)] += h * joint.damping;
        }
    }
    factorize(model, &mut data.chol);
    solve_with_factor(model, data, tau)
}

/// [`forward_dynamics`] when `data` already holds the factor of `M(q)` at this `q` (left by
/// [`effective_inertia`] at the same `q`): only the bias (RNEA) and the two triangular solves.
/// Bit-identical to [`forward_dynamics`], which would recompute the same factor.
///
/// # Panics
/// If a slice's length is not `model.nv()`.
pub(crate) fn forward_dynamics_factored<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    dq: &[f64],
    tau: &[f64],
) -> &'d [f64] {
    check_len(model, "tau", tau);
    rnea::nonlinear_effects(model, data, q, dq);
    solve_with_factor(model, data, tau)
}

/// `ddq = M^-1 (tau - bias)` with the bias in `data.tau` and the factor `L` of `M = L^T L` in
/// `data.chol`: `L^T y = b` (leaves to root), then `L x = y` (root to leaves).
fn solve_with_factor<'d>(model: &Model, data: &'d mut Data, tau: &[f64]) -> &'d [f64] {
    let n = model.nv();
    let parents = model.parents();
    let l = &data.chol;
    let x = &mut data.ddq;
    for i in 0..n {
        x[i] = tau[i] - data.tau[i];
    }
    for i in (0..n).rev() {
        x[i] /= l[(i, i)];
        let mut j = parents[i];
        while let Some(k) = j {
            x[k] -= l[(i, k)] * x[i];
            j = parents[k];
        }
    }
    for i in 0..n {
        let mut j = parents[i];
        while let Some(k) = j {
            x[i] -= l[(i, k)] * x[k];
            j = parents[k];
        }
        x[i] /= l[(i, i)];
    }
    &data.ddq
}

/// Factors the symmetric positive definite `h` (a mass matrix of `model`'s tree) in place into
/// `L` with `h = L^T L`, in its lower triangle (Featherstone, RBDA table 6.3).
pub(crate) fn factorize(model: &Model, h: &mut DMatrix<f64>) {
    let parents = model.parents();
    for k in (0..h.nrows()).rev() {
        let d = h[(k, k)].sqrt();
        h[(k, k)] = d;
        let mut i = parents[k];
        while let Some(a) = i {
            h[(k, a)] /= d;
            i = parents[a];
        }
        let mut i = parents[k];
        while let Some(a) = i {
            let mut j = Some(a);
            while let Some(b) = j {
                h[(a, b)] -= h[(k, a)] * h[(k, b)];
                j = parents[b];
            }
            i = parents[a];
        }
    }
}

/// The joint with the largest index whose pivot `L_jj^2` (its inertia about its axis with every
/// joint beyond it free) is not above `min_pivot` or is NaN: the first failure of the
/// factorisation, which runs from the leaves to the root.
pub(crate) fn first_small_pivot(l: &DMatrix<f64>, min_pivot: f64) -> Option<usize> {
    (0..l.nrows()).rev().find(|&j| {
        let pivot = l[(j, j)] * l[(j, j)];
        pivot.is_nan() || pivot <= min_pivot
    })
}

/// The diagonal of `M^-1` from its factor `l` (`M = L^T L`), using `y` (length n) as scratch:
/// `(M^-1)_ii = |L^-T e_i|^2`, where `L^-T e_i` is non-zero only on `i` and its ancestors.
pub(crate) fn inverse_diagonal(model: &Model, l: &DMatrix<f64>, y: &mut [f64], out: &mut [f64]) {
    let parents = model.parents();
    for i in 0..l.nrows() {
        let mut j = Some(i);
        while let Some(k) = j {
            y[k] = if k == i { 1.0 } else { 0.0 };
            j = parents[k];
        }
        let mut sum = 0.0;
        let mut j = Some(i);
        while let Some(k) = j {
            y[k] /= l[(k, k)];
            sum += y[k] * y[k];
            let mut a = parents[k];
            while let Some(b) = a {
                y[b] -= l[(k, b)] * y[k];
                a = parents[b];
            }
            j = parents[k];
        }
        out[i] = sum;
    }
}

/// The effective inertia of every joint at `q` with all other joints free, `1 / (M(q)^-1)_ii`
/// (kg m^2 or kg), into `out`; `scratch` needs `model.nv()` entries. Allocation-free.
///
/// # Panics
/// If a slice's length is not `model.nv()`.
pub fn effective_inertia(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    scratch: &mut [f64],
    out: &mut [f64],
) {
    check_len(model, "scratch", scratch);
    check_len(model, "out", out);
    crba::crba(model, data, q);
    data.chol.copy_from(&data.mass);
    factorize(model, &mut data.chol);
    inverse_diagonal(model, &data.chol, scratch, out);
    for (i, v) in out.iter_mut().enumerate() {
        // A singular posture: fall back to the diagonal of M (an upper bound).
        *v = if v.is_finite() && *v > 0.0 {
            1.0 / *v
        } else {
            data.mass[(i, i)]
        };
    }
}

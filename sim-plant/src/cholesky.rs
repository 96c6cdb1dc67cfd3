//! Forward dynamics by CRBA and a Cholesky solve: the O(n^3) alternative to [`crate::aba::aba`].

use crate::data::{Data, check_len};
use crate::model::Model;
use crate::{crba, rnea};

/// Forward dynamics (no friction, no limits) as `M(q)^-1 (tau - C(q, dq) dq - g(q))`, with the mass
/// matrix from CRBA, the bias from RNEA and an in-place Cholesky factorisation; result in `data`.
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
    check_len(model, "tau", tau);
    rnea::nonlinear_effects(model, data, q, dq);
    // RNEA left the joint rotations at q in data.
    crba::crba_at_current_rotations(model, data);
    factorize(&data.mass, &mut data.chol);
    solve_with_factor(model, data, tau)
}

/// [`forward_dynamics`] when `data` already holds the Cholesky factor of `M(q)` at this `q`
/// (left by [`effective_inertia`] at the same `q`): only the bias (RNEA) and the two triangular
/// solves. Bit-identical to [`forward_dynamics`], which would recompute the same factor.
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

/// `ddq = M^-1 (tau - bias)` with the bias in `data.tau` and the factor of `M` in `data.chol`.
fn solve_with_factor<'d>(model: &Model, data: &'d mut Data, tau: &[f64]) -> &'d [f64] {
    let n = model.nv();
    for i in 0..n {
        data.ddq[i] = tau[i] - data.tau[i];
    }
    let l = &data.chol;
    // Solve L y = b, then L^T x = y, in place.
    let x = &mut data.ddq;
    for i in 0..n {
        let mut s = x[i];
        for k in 0..i {
            s -= l[(i, k)] * x[k];
        }
        x[i] = s / l[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = x[i];
        for k in i + 1..n {
            s -= l[(k, i)] * x[k];
        }
        x[i] = s / l[(i, i)];
    }
    &data.ddq
}

/// Cholesky `M = L L^T` of the symmetric positive definite `m` into the lower triangle of `l`.
pub(crate) fn factorize(m: &nalgebra::DMatrix<f64>, l: &mut nalgebra::DMatrix<f64>) {
    let n = m.nrows();
    for j in 0..n {
        let mut d = m[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        let d = d.sqrt();
        l[(j, j)] = d;
        for i in j + 1..n {
            let mut s = m[(i, j)];
            for k in 0..j {
                s -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = s / d;
        }
    }
}

/// The first `j` whose pivot `L_jj^2` in the factor `l` is not above `min_pivot` (or is NaN: the
/// matrix was not positive definite there).
pub(crate) fn first_small_pivot(l: &nalgebra::DMatrix<f64>, min_pivot: f64) -> Option<usize> {
    (0..l.nrows()).find(|&j| {
        let pivot = l[(j, j)] * l[(j, j)];
        pivot.is_nan() || pivot <= min_pivot
    })
}

/// The diagonal of `M^-1` from its Cholesky factor `l`, using `y` (length n) as scratch:
/// `(M^-1)_ii = |L^-1 e_i|^2`.
pub(crate) fn inverse_diagonal(l: &nalgebra::DMatrix<f64>, y: &mut [f64], out: &mut [f64]) {
    let n = l.nrows();
    for i in 0..n {
        // Forward substitution of L y = e_i; y[k] = 0 for k < i.
        let mut sum = 0.0;
        for r in i..n {
            let mut s = if r == i { 1.0 } else { 0.0 };
            for k in i..r {
                s -= l[(r, k)] * y[k];
            }
            y[r] = s / l[(r, r)];
            sum += y[r] * y[r];
        }
        out[i] = sum;
    }
}

/// The effective inertia of every joint at `q` with all other joints free, `1 / (M(q)^-1)_ii`
/// (kg m^2), into `out`; `scratch` needs `model.nv()` entries. Allocation-free.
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
    factorize(&data.mass, &mut data.chol);
    inverse_diagonal(&data.chol, scratch, out);
    for (i, v) in out.iter_mut().enumerate() {
        // A singular posture: fall back to the diagonal of M (an upper bound).
        *v = if v.is_finite() && *v > 0.0 {
            1.0 / *v
        } else {
            data.mass[(i, i)]
        };
    }
}

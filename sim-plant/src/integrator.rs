//! Fixed-step integrators of `ddq = f(q, dq)` with preallocated stage buffers.

/// The integration scheme (by name, `rk4` or `semi-implicit`, in files and on the command line).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(
    feature = "process",
    derive(serde::Serialize, serde::Deserialize, clap::ValueEnum),
    serde(rename_all = "kebab-case")
)]
pub enum Integrator {
    /// Classical fourth-order Runge-Kutta on the state (q, dq).
    #[default]
    Rk4,
    /// Semi-implicit (symplectic) Euler: `dq += dt f(q, dq)`, then `q += dt dq`; the simulator
    /// takes viscous damping implicitly, `f = (M + dt D)^-1 (...)` (stable for any damping).
    #[cfg_attr(
        feature = "process",
        serde(rename = "semi-implicit"),
        value(name = "semi-implicit")
    )]
    SemiImplicitEuler,
}

/// Stage buffers, sized once.
#[derive(Debug, Clone)]
pub(crate) struct Workspace {
    qs: Vec<f64>,
    vs: Vec<f64>,
    k: Vec<f64>,
    sum_q: Vec<f64>,
    sum_v: Vec<f64>,
}

impl Workspace {
    pub(crate) fn new(n: usize) -> Self {
        Self {
            qs: vec![0.0; n],
            vs: vec![0.0; n],
            k: vec![0.0; n],
            sum_q: vec![0.0; n],
            sum_v: vec![0.0; n],
        }
    }
}

/// One step of `integrator` over `dt`; `accel(q, dq, ddq)` writes the accelerations.
pub(crate) fn step(
    integrator: Integrator,
    ws: &mut Workspace,
    q: &mut [f64],
    dq: &mut [f64],
    dt: f64,
    accel: impl FnMut(&[f64], &[f64], &mut [f64]),
) {
    match integrator {
        Integrator::Rk4 => rk4(ws, q, dq, dt, accel),
        Integrator::SemiImplicitEuler => semi_implicit_euler(ws, q, dq, dt, accel),
    }
}

fn rk4(
    ws: &mut Workspace,
    q: &mut [f64],
    v: &mut [f64],
    h: f64,
    mut accel: impl FnMut(&[f64], &[f64], &mut [f64]),
) {
    let n = q.len();
    accel(q, v, &mut ws.k);
    for i in 0..n {
        ws.sum_q[i] = v[i];
        ws.sum_v[i] = ws.k[i];
        ws.qs[i] = q[i] + 0.5 * h * v[i];
        ws.vs[i] = v[i] + 0.5 * h * ws.k[i];
    }
    accel(&ws.qs, &ws.vs, &mut ws.k);
    for i in 0..n {
        ws.sum_q[i] += 2.0 * ws.vs[i];
        ws.sum_v[i] += 2.0 * ws.k[i];
        ws.qs[i] = q[i] + 0.5 * h * ws.vs[i];
        ws.vs[i] = v[i] + 0.5 * h * ws.k[i];
    }
    accel(&ws.qs, &ws.vs, &mut ws.k);
    for i in 0..n {
        ws.sum_q[i] += 2.0 * ws.vs[i];
        ws.sum_v[i] += 2.0 * ws.k[i];
        ws.qs[i] = q[i] + h * ws.vs[i];
        ws.vs[i] = v[i] + h * ws.k[i];
    }
    accel(&ws.qs, &ws.vs, &mut ws.k);
    for i in 0..n {
        ws.sum_q[i] += ws.vs[i];
        ws.sum_v[i] += ws.k[i];
        q[i] += h / 6.0 * ws.sum_q[i];
        v[i] += h / 6.0 * ws.sum_v[i];
    }
}

fn semi_implicit_euler(
    ws: &mut Workspace,
    q: &mut [f64],
    v: &mut [f64],
    h: f64,
    mut accel: impl FnMut(&[f64], &[f64], &mut [f64]),
) {
    accel(q, v, &mut ws.k);
    for i in 0..q.len() {
        v[i] += h * ws.k[i];
        q[i] += h * v[i];
    }
}

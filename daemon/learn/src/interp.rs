//! Piecewise cubic interpolation through knots: PCHIP (Fritsch-Carlson, shape-preserving) or the
//! clamped cubic spline, both with zero slope at the ends (the motion starts and ends at rest).
//! A segment k on `[x_k, x_{k+1}]` is `c0 + c1 d + c2 d^2 + c3 d^3` with `d = x - x_k`.

use serde::{Deserialize, Serialize};

/// How the trajectory interpolates between its knots.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Interpolation {
    /// Shape-preserving piecewise cubic Hermite (Fritsch-Carlson): no overshoot between knots.
    Pchip,
    /// Clamped cubic spline: C2, zero velocity at both ends (may overshoot).
    ClampedSpline,
}

/// Coefficients `[c0, c1, c2, c3]` of one segment.
pub type Segment = [f64; 4];

/// Slopes at the knots for the chosen interpolation. `x` strictly increasing, `x.len() == y.len()`.
pub fn slopes(kind: Interpolation, x: &[f64], y: &[f64]) -> Vec<f64> {
    match kind {
        Interpolation::Pchip => pchip_slopes(x, y),
        Interpolation::ClampedSpline => clamped_slopes(x, y),
    }
}

/// Fritsch-Carlson slopes in the Fritsch-Butland weighted harmonic form (as scipy's PCHIP) for the
/// interior knots: zero where the data turn or are flat, so no segment overshoots its two knots;
/// zero at both ends.
pub fn pchip_slopes(x: &[f64], y: &[f64]) -> Vec<f64> {
    let k = x.len();
    let mut m = vec![0.0; k];
    for i in 1..k.saturating_sub(1) {
        let (h0, h1) = (x[i] - x[i - 1], x[i + 1] - x[i]);
        let (d0, d1) = ((y[i] - y[i - 1]) / h0, (y[i + 1] - y[i]) / h1);
        if d0 * d1 > 0.0 {
            let (w1, w2) = (2.0 * h1 + h0, h1 + 2.0 * h0);
            m[i] = (w1 + w2) / (w1 / d0 + w2 / d1);
        }
    }
    m
}

/// Slopes of the C2 cubic spline with zero slope at both ends (a tridiagonal system, Thomas
/// algorithm).
pub fn clamped_slopes(x: &[f64], y: &[f64]) -> Vec<f64> {
    let k = x.len();
    let mut m = vec![0.0; k];
    if k < 3 {
        return m;
    }
    // Unknowns m_1..m_{k-2}; row i: h_i m_{i-1} + 2 (h_{i-1} + h_i) m_i + h_{i-1} m_{i+1}
    //   = 3 (h_i delta_{i-1} + h_{i-1} delta_i), with h_i = x_{i+1} - x_i.
    let n = k - 2;
    let mut diag = vec![0.0; n];
    let mut upper = vec![0.0; n];
    let mut rhs = vec![0.0; n];
    for r in 0..n {
        let i = r + 1;
        let (h0, h1) = (x[i] - x[i - 1], x[i + 1] - x[i]);
        let (d0, d1) = ((y[i] - y[i - 1]) / h0, (y[i + 1] - y[i]) / h1);
        let lower = h1;
        diag[r] = 2.0 * (h0 + h1);
        upper[r] = h0;
        rhs[r] = 3.0 * (h1 * d0 + h0 * d1);
        if r > 0 {
            let f = lower / diag[r - 1];
            diag[r] -= f * upper[r - 1];
            rhs[r] -= f * rhs[r - 1];
        }
    }
    for r in (0..n).rev() {
        let next = if r + 1 < n { m[r + 2] } else { 0.0 };
        m[r + 1] = (rhs[r] - upper[r] * next) / diag[r];
    }
    m
}

/// Cubic Hermite segments through `(x, y)` with slopes `m`.
pub fn hermite(x: &[f64], y: &[f64], m: &[f64]) -> Vec<Segment> {
    (0..x.len().saturating_sub(1))
        .map(|k| {
            let h = x[k + 1] - x[k];
            let delta = (y[k + 1] - y[k]) / h;
            [
                y[k],
                m[k],
                (3.0 * delta - 2.0 * m[k] - m[k + 1]) / h,
                (m[k] + m[k + 1] - 2.0 * delta) / (h * h),
            ]
        })
        .collect()
}

/// The same cubic re-expanded around `x0 + e` (a Taylor shift): value, slope, half curvature, c3.
pub fn shift(c: &Segment, e: f64) -> Segment {
    [
        ((c[3] * e + c[2]) * e + c[1]) * e + c[0],
        (3.0 * c[3] * e + 2.0 * c[2]) * e + c[1],
        3.0 * c[3] * e + c[2],
        c[3],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eval(x: &[f64], seg: &[Segment], u: f64) -> (f64, f64, f64) {
        let k = x[1..x.len() - 1].partition_point(|&b| b <= u);
        let c = seg[k];
        let d = u - x[k];
        (
            ((c[3] * d + c[2]) * d + c[1]) * d + c[0],
            (3.0 * c[3] * d + 2.0 * c[2]) * d + c[1],
            6.0 * c[3] * d + 2.0 * c[2],
        )
    }

    #[test]
    fn clamped_spline_reproduces_a_cubic_with_zero_end_slopes() {
        // p(u) = 3u^2 - 2u^3 has p'(0) = p'(1) = 0: the clamped spline through its samples is p.
        let x = [0.0, 0.1, 0.35, 0.5, 0.8, 1.0];
        let p = |u: f64| 3.0 * u * u - 2.0 * u * u * u;
        let y: Vec<f64> = x.iter().map(|&u| p(u)).collect();
        let seg = hermite(&x, &y, &clamped_slopes(&x, &y));
        for l in 0..=100 {
            let u = l as f64 / 100.0;
            let (v, dv, ddv) = eval(&x, &seg, u);
            assert!((v - p(u)).abs() < 1e-12);
            assert!((dv - (6.0 * u - 6.0 * u * u)).abs() < 1e-11);
            assert!((ddv - (6.0 - 12.0 * u)).abs() < 1e-10);
        }
    }

    #[test]
    fn pchip_matches_fritsch_butland_and_never_overshoots() {
        let x = [0.0, 0.1, 0.3, 0.35, 0.6, 0.9, 1.0];
        let y = [0.0, 1.0, 1.2, 0.4, 0.4, 2.0, 1.5];
        let m = pchip_slopes(&x, &y);
        // Knot 1: delta0 = 10, delta1 = 1, h0 = 0.1, h1 = 0.2: w1 = 0.5, w2 = 0.4.
        let expected = 0.9 / (0.5 / 10.0 + 0.4 / 1.0);
        assert!((m[1] - expected).abs() < 1e-12);
        assert_eq!(m[2], 0.0); // turning point
        assert_eq!(m[3], 0.0); // flat segment next
        assert_eq!((m[0], m[6]), (0.0, 0.0));
        let seg = hermite(&x, &y, &m);
        for k in 0..x.len() - 1 {
            let (lo, hi) = (y[k].min(y[k + 1]), y[k].max(y[k + 1]));
            for l in 0..=50 {
                let u = x[k] + (x[k + 1] - x[k]) * l as f64 / 50.0;
                let (v, _, _) = eval(&x, &seg, u);
                assert!(
                    v >= lo - 1e-12 && v <= hi + 1e-12,
                    "segment {k} at {u}: {v}"
                );
            }
        }
    }

    #[test]
    fn derivatives_are_the_analytic_ones() {
        let x = [0.0, 0.2, 0.5, 1.0];
        let y = [1.0, 0.3, 0.9, -0.2];
        for kind in [Interpolation::Pchip, Interpolation::ClampedSpline] {
            let seg = hermite(&x, &y, &slopes(kind, &x, &y));
            for l in 1..100 {
                let u = l as f64 / 100.0 + 0.003;
                let h = 1e-6;
                let (v0, d0, a0) = eval(&x, &seg, u);
                let (vp, dp, _) = eval(&x, &seg, u + h);
                let (vm, dm, _) = eval(&x, &seg, u - h);
                assert!(((vp - vm) / (2.0 * h) - d0).abs() < 1e-6);
                assert!(((dp - dm) / (2.0 * h) - a0).abs() < 1e-5);
                let _ = v0;
            }
            // C1 everywhere, C2 for the spline.
            for k in 1..x.len() - 1 {
                let left = shift(&seg[k - 1], x[k] - x[k - 1]);
                assert!((left[0] - seg[k][0]).abs() < 1e-12 && (left[1] - seg[k][1]).abs() < 1e-12);
                if kind == Interpolation::ClampedSpline {
                    assert!((left[2] - seg[k][2]).abs() < 1e-9);
                }
            }
        }
    }
}

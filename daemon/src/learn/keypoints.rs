//! Regions and key-points (METHOD.md step 3): maximal runs of samples that share a codeword, with
//! hysteresis against chatter at cell borders.

use super::codebook::Codebook;
use super::config::TurningPoints;

/// One region of one demonstration of one joint.
#[derive(Debug, Clone, PartialEq)]
pub struct KeyPoint {
    /// The region's symbol (codeword index): the observation.
    pub symbol: usize,
    /// Index of its first sample in the (trimmed) demonstration.
    pub start: usize,
    /// Number of samples, p_k.
    pub len: usize,
    /// Its angle m_k: the mean of its samples, or for a turning region with
    /// [`TurningPoints::Extremum`] the extremum of a parabola fitted to them (rad).
    pub angle: f64,
    /// Its normalised time tau_k in [0, 1]: the mean normalised time of its samples (equal to
    /// (start + p/2)/T for uniform sampling, and consistent with the mean angle under any timing),
    /// or the time of the extremum.
    pub time: f64,
    /// Normalised dwell p_k / T.
    pub dwell: f64,
    /// Whether the signal enters and leaves the region from the same side (a local extremum).
    pub turning: bool,
}

/// The symbol of every sample: the nearest codeword, kept until another codeword is closer by more
/// than `hysteresis` times the gap between the two codewords.
pub fn symbols(codebook: &Codebook, q: &[f64], hysteresis: f64, out: &mut Vec<usize>) {
    out.clear();
    let c = codebook.codewords();
    let Some(&first) = q.first() else { return };
    let mut s = codebook.nearest(first);
    for &x in q {
        let v = codebook.nearest(x);
        if v != s && (x - c[s]).abs() - (x - c[v]).abs() > hysteresis * (c[v] - c[s]).abs() {
            s = v;
        }
        out.push(s);
    }
}

/// The key-points of one joint's trimmed samples `q` at times `t`.
pub fn key_points(
    codebook: &Codebook,
    t: &[f64],
    q: &[f64],
    hysteresis: f64,
    turning: TurningPoints,
) -> Vec<KeyPoint> {
    let mut s = Vec::with_capacity(q.len());
    symbols(codebook, q, hysteresis, &mut s);
    let n = q.len();
    let t0 = t[0];
    let span = t[n - 1] - t0;
    let u = |l: usize| (t[l] - t0) / span;
    let mut runs = Vec::new();
    let mut a = 0;
    for l in 1..=n {
        if l == n || s[l] != s[a] {
            runs.push((a, l));
            a = l;
        }
    }
    let mut points = Vec::with_capacity(runs.len());
    for (k, &(a, b)) in runs.iter().enumerate() {
        let len = b - a;
        let mean_q = q[a..b].iter().sum::<f64>() / len as f64;
        let mean_u = (a..b).map(u).sum::<f64>() / len as f64;
        let symbol = s[a];
        let is_turning = k > 0
            && k + 1 < runs.len()
            && (s[runs[k - 1].0] > symbol) == (s[runs[k + 1].0] > symbol);
        let (angle, time) = match (is_turning, turning) {
            (true, TurningPoints::Extremum) => {
                let maximum = s[runs[k - 1].0] < symbol;
                extremum(&q[a..b], &(a..b).map(u).collect::<Vec<_>>(), maximum)
            }
            _ => (mean_q, mean_u),
        };
        points.push(KeyPoint {
            symbol,
            start: a,
            len,
            angle,
            time,
            dwell: len as f64 / n as f64,
            turning: is_turning,
        });
    }
    points
}

/// The extremum (value, time) of a least-squares parabola through (u, q), when it curves the right
/// way and its vertex lies inside the region; otherwise the extreme sample.
fn extremum(q: &[f64], u: &[f64], maximum: bool) -> (f64, f64) {
    let better = |a: f64, b: f64| if maximum { a > b } else { a < b };
    let mut best = 0;
    for l in 1..q.len() {
        if better(q[l], q[best]) {
            best = l;
        }
    }
    let fallback = (q[best], u[best]);
    if q.len() < 5 {
        return fallback;
    }
    let m = q.len() as f64;
    let ub = u.iter().sum::<f64>() / m;
    // Normal equations of q = a + b d + c d^2, d = u - ub (centred for conditioning).
    let (mut s2, mut s3, mut s4, mut r0, mut r1, mut r2) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for (&x, &ul) in q.iter().zip(u) {
        let d = ul - ub;
        s2 += d * d;
        s3 += d * d * d;
        s4 += d * d * d * d;
        r0 += x;
        r1 += x * d;
        r2 += x * d * d;
    }
    let mat = nalgebra::Matrix3::new(m, 0.0, s2, 0.0, s2, s3, s2, s3, s4);
    let Some(sol) = mat.lu().solve(&nalgebra::Vector3::new(r0, r1, r2)) else {
        return fallback;
    };
    let (a, b, c) = (sol[0], sol[1], sol[2]);
    if !(c.is_finite() && if maximum { c < 0.0 } else { c > 0.0 }) {
        return fallback;
    }
    let d = -b / (2.0 * c);
    let time = ub + d;
    if !(time >= u[0] && time <= u[u.len() - 1]) {
        return fallback;
    }
    (a + b * d + c * d * d, time)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cb() -> Codebook {
        Codebook::new(vec![0.0, 1.0, 2.0]).unwrap()
    }

    #[test]
    fn hysteresis_suppresses_chatter_at_a_border() {
        // Around the 0.5 border: nearest symbols would chatter 0 1 0 1; with hysteresis 0.25 the
        // switch needs x > 0.5 + 0.125.
        let q = [0.0, 0.49, 0.52, 0.48, 0.55, 0.6, 0.63, 0.9];
        let mut s = Vec::new();
        symbols(&cb(), &q, 0.25, &mut s);
        assert_eq!(s, vec![0, 0, 0, 0, 0, 0, 1, 1]);
        symbols(&cb(), &q, 0.0, &mut s);
        assert_eq!(s, vec![0, 0, 1, 0, 1, 1, 1, 1]);
    }

    #[test]
    fn regions_carry_symbol_start_length_mean_and_time() {
        let t: Vec<f64> = (0..6).map(|l| l as f64).collect();
        let q = [0.0, 0.1, 1.0, 1.1, 0.9, 2.0];
        let k = key_points(&cb(), &t, &q, 0.25, TurningPoints::Mean);
        assert_eq!(k.len(), 3);
        assert_eq!((k[0].symbol, k[0].start, k[0].len), (0, 0, 2));
        assert_eq!((k[1].symbol, k[1].start, k[1].len), (1, 2, 3));
        assert!((k[1].angle - 1.0).abs() < 1e-12);
        assert!((k[1].time - 3.0 / 5.0).abs() < 1e-12);
        assert!((k[1].dwell - 0.5).abs() < 1e-12);
        assert!(!k[1].turning);
    }

    #[test]
    fn turning_region_extremum_recovers_the_peak() {
        // A parabola peaking at 1.8 at u = 0.5, sampled unevenly: the parabola fit is exact.
        let n = 201;
        let t: Vec<f64> = (0..n)
            .map(|l| (l as f64 / (n - 1) as f64).powf(1.3))
            .collect();
        let q: Vec<f64> = t
            .iter()
            .map(|&u| 1.8 - 8.0 * (u - 0.5) * (u - 0.5))
            .collect();
        let k = key_points(&cb(), &t, &q, 0.25, TurningPoints::Extremum);
        let peak = k.iter().find(|k| k.turning).unwrap();
        assert_eq!(peak.symbol, 2);
        assert!((peak.angle - 1.8).abs() < 1e-9, "{}", peak.angle);
        assert!((peak.time - 0.5).abs() < 1e-9);
        let mean = key_points(&cb(), &t, &q, 0.25, TurningPoints::Mean);
        let flat = mean.iter().find(|k| k.turning).unwrap();
        assert!(
            flat.angle < 1.75,
            "the run mean flattens the peak: {}",
            flat.angle
        );
    }
}

//! The key-point stage: regions are maximal runs of samples that share a codeword, with
//! hysteresis against chatter at cell borders; each region gives one key-point.

use super::codebook::Codebook;
use super::config::{LearnConfig, RegionValue, TurningPoints};
use super::trim::Rests;

/// One region of one demonstration of one joint.
#[derive(Debug, Clone, PartialEq)]
pub struct KeyPoint {
    /// The region's symbol (codeword index): the observation.
    pub symbol: usize,
    /// Index of its first sample in the (trimmed) demonstration.
    pub start: usize,
    /// Number of samples, p_k.
    pub len: usize,
    /// Its angle m_k (rad): the mean of its samples ([`RegionValue::Mean`]), the threshold where
    /// the signal entered it ([`RegionValue::Entry`]; the first region: its first sample), or a
    /// turning region's parabola extremum ([`TurningPoints::Extremum`]).
    pub angle: f64,
    /// Its normalised time tau_k in [0, 1], matching `angle`: the mean normalised time of its
    /// samples, the interpolated entry time, or the time of the extremum.
    pub time: f64,
    /// Normalised dwell p_k / T.
    pub dwell: f64,
    /// Whether the signal enters and leaves the region from the same side (a local extremum).
    pub turning: bool,
}

/// How far past the midpoint between two codewords the signal must go to switch symbols.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hysteresis {
    /// Fraction of the gap between the two codewords by which the other must be closer (0.25:
    /// 0.125 of the gap past the midpoint).
    pub fraction: f64,
    /// An absolute floor past the midpoint (rad), from the sensor noise.
    pub margin: f64,
}

impl Hysteresis {
    /// How far past the midpoint of `from` and `to` the switching threshold lies, signed
    /// towards `to`.
    pub fn offset(&self, from: f64, to: f64) -> f64 {
        let past = (0.5 * self.fraction * (to - from).abs()).max(self.margin);
        if to > from { past } else { -past }
    }
}

/// The symbol of every sample: from the codeword nearest to `rest` (less noisy than one sample), the
/// nearest codeword, kept until another is closer by more than `fraction` of the gap between the
/// two and the signal is `margin` past their midpoint.
pub fn symbols(
    codebook: &Codebook,
    q: &[f64],
    rest: f64,
    hysteresis: Hysteresis,
    out: &mut Vec<usize>,
) {
    out.clear();
    let c = codebook.codewords();
    let mut s = codebook.nearest(rest);
    for &x in q {
        let v = codebook.nearest(x);
        if v != s {
            let gap = (c[v] - c[s]).abs();
            let needed = (hysteresis.fraction * gap).max(2.0 * hysteresis.margin);
            if (x - c[s]).abs() - (x - c[v]).abs() > needed {
                s = v;
            }
        }
        out.push(s);
    }
}

/// The key-points of one joint's trimmed samples `q` at times `t`, with the choices of `config` and
/// `hysteresis`. The `rests` anchor both ends: the first and last symbols are the codewords
/// nearest them (docs/method.md, "Key-points"), so noise at a cell border does not decide them.
pub fn key_points(
    codebook: &Codebook,
    t: &[f64],
    q: &[f64],
    rests: Rests,
    hysteresis: Hysteresis,
    config: &LearnConfig,
) -> Vec<KeyPoint> {
    let mut s = Vec::with_capacity(q.len());
    symbols(codebook, q, rests.start, hysteresis, &mut s);
    let c = codebook.codewords();
    let n = q.len();
    let t0 = t[0];
    let span = t[n - 1] - t0;
    let u = |l: usize| (t[l] - t0) / span;
    // A jump over several codewords between two samples (a fast motion, a low sampling rate)
    // passes through the cells in between: each becomes a region of no samples, so that the
    // sequence does not depend on the sampling.
    let mut runs: Vec<Run> = Vec::new();
    let start = codebook.nearest(rests.start);
    if s.first().is_some_and(|&first| first != start) {
        // Left the rest's cell at the very first kept sample: the rest's region has no samples.
        runs.push(Run::empty(0, start));
    }
    let mut a = 0;
    for l in 1..=n {
        if l == n || s[l] != s[a] {
            if let Some(previous) = runs.last().map(|r| r.symbol) {
                let step = if s[a] > previous { 1 } else { usize::MAX };
                let mut m = previous.wrapping_add(step);
                while m != s[a] {
                    runs.push(Run::empty(a, m));
                    m = m.wrapping_add(step);
                }
            }
            runs.push(Run {
                start: a,
                end: l,
                symbol: s[a],
            });
            a = l;
        }
    }
    let end = codebook.nearest(rests.end);
    if let Some(last) = runs.last().map(|r| r.symbol)
        && last != end
    {
        if runs.len() >= 2 && runs[runs.len() - 2].symbol == end {
            runs.pop();
            let k = runs.len() - 1;
            runs[k].end = n;
        } else if last.abs_diff(end) == 1 {
            runs.push(Run::empty(n, end));
        }
    }
    let mut points = Vec::with_capacity(runs.len());
    for (k, run) in runs.iter().enumerate() {
        let (a, b, symbol) = (run.start, run.end, run.symbol);
        let len = b - a;
        let is_turning = len > 0
            && k > 0
            && k + 1 < runs.len()
            && (runs[k - 1].symbol > symbol) == (runs[k + 1].symbol > symbol);
        let entry = || {
            // The threshold the hysteresis crossed, between the samples that straddle it.
            let (from, to) = (c[runs[k - 1].symbol], c[symbol]);
            let theta = 0.5 * (from + to) + hysteresis.offset(from, to);
            let (x0, x1) = (q[a - 1], q[a]);
            let h = if (x0 - theta) * (x1 - theta) <= 0.0 && x1 != x0 {
                (theta - x0) / (x1 - x0)
            } else {
                1.0
            };
            (x0 + h * (x1 - x0), u(a - 1) + h * (u(a) - u(a - 1)))
        };
        let (angle, time) = match (is_turning, config.turning_points, config.region_value) {
            (true, TurningPoints::Extremum, _) => {
                let maximum = runs[k - 1].symbol < symbol;
                extremum(&q[a..b], &(a..b).map(u).collect::<Vec<_>>(), maximum)
            }
            _ if a == 0 && (len == 0 || config.region_value == RegionValue::Entry) => (q[0], 0.0),
            _ if a == n => (q[n - 1], 1.0),
            (_, _, RegionValue::Entry) => entry(),
            _ if len == 0 => entry(),
            _ => (
                q[a..b].iter().sum::<f64>() / len as f64,
                (a..b).map(u).sum::<f64>() / len as f64,
            ),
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

/// A run of samples that share a symbol: `start..end` of the trimmed samples.
#[derive(Debug, Clone, Copy)]
struct Run {
    start: usize,
    end: usize,
    symbol: usize,
}

impl Run {
    /// A region of no samples at `at`.
    fn empty(at: usize, symbol: usize) -> Run {
        Run {
            start: at,
            end: at,
            symbol,
        }
    }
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

    fn h(fraction: f64, margin: f64) -> Hysteresis {
        Hysteresis { fraction, margin }
    }

    fn cb() -> Codebook {
        Codebook::new(vec![0.0, 1.0, 2.0]).unwrap()
    }

    /// The key-points on codewords 0, 1, 2 with hysteresis 0.25 and rests `(start, end)`.
    fn points(
        t: &[f64],
        q: &[f64],
        (start, end): (f64, f64),
        config: &LearnConfig,
    ) -> Vec<KeyPoint> {
        key_points(&cb(), t, q, Rests { start, end }, h(0.25, 0.0), config)
    }

    /// Their symbols.
    fn symbols_of(k: &[KeyPoint]) -> Vec<usize> {
        k.iter().map(|k| k.symbol).collect()
    }

    #[test]
    fn hysteresis_suppresses_chatter_at_a_border() {
        // Around the 0.5 border: nearest symbols would chatter 0 1 0 1; with hysteresis 0.25 the
        // switch needs x > 0.5 + 0.125.
        let q = [0.0, 0.49, 0.52, 0.48, 0.55, 0.6, 0.63, 0.9];
        let mut s = Vec::new();
        symbols(&cb(), &q, q[0], h(0.25, 0.0), &mut s);
        assert_eq!(s, vec![0, 0, 0, 0, 0, 0, 1, 1]);
        symbols(&cb(), &q, q[0], h(0.0, 0.0), &mut s);
        assert_eq!(s, vec![0, 0, 1, 0, 1, 1, 1, 1]);
        // A noise margin of 0.2 past the midpoint wins over 0.125 of the gap.
        symbols(&cb(), &q, q[0], h(0.25, 0.2), &mut s);
        assert_eq!(s, vec![0, 0, 0, 0, 0, 0, 0, 1]);
    }

    #[test]
    fn regions_carry_symbol_start_length_mean_and_time() {
        let t: Vec<f64> = (0..6).map(|l| l as f64).collect();
        let q = [0.0, 0.1, 1.0, 1.1, 0.9, 2.0];
        let mean = LearnConfig {
            region_value: RegionValue::Mean,
            ..LearnConfig::default()
        };
        let k = points(&t, &q, (q[0], q[q.len() - 1]), &mean);
        assert_eq!(k.len(), 3);
        assert_eq!((k[0].symbol, k[0].start, k[0].len), (0, 0, 2));
        assert_eq!((k[1].symbol, k[1].start, k[1].len), (1, 2, 3));
        assert!((k[1].angle - 1.0).abs() < 1e-12);
        assert!((k[1].time - 3.0 / 5.0).abs() < 1e-12);
        assert!((k[1].dwell - 0.5).abs() < 1e-12);
        assert!(!k[1].turning);
        // Entry: the threshold 0.5 + 0.125 crossed between samples 1 (0.1) and 2 (1.0).
        let k = points(&t, &q, (q[0], q[q.len() - 1]), &LearnConfig::default());
        assert!((k[1].angle - 0.625).abs() < 1e-12);
        assert!((k[1].time - (1.0 + 0.525 / 0.9) / 5.0).abs() < 1e-12);
        assert_eq!((k[0].angle, k[0].time), (0.0, 0.0));
        // Into symbol 2 from 1: threshold 1.625, crossed between 0.9 and 2.0.
        assert!((k[2].angle - 1.625).abs() < 1e-12);
    }

    #[test]
    fn a_jump_over_cells_passes_through_them() {
        // 0.0 -> 2.0 in one sample: the region of codeword 1 has no samples, and its entry is the
        // crossing of 0.625 (interpolated); the region of 2 is entered at 1.625.
        let t = [0.0, 1.0, 2.0, 3.0, 4.0];
        let q = [0.0, 0.0, 2.0, 2.0, 2.0];
        let k = points(&t, &q, (q[0], q[q.len() - 1]), &LearnConfig::default());
        assert_eq!(symbols_of(&k), vec![0, 1, 2]);
        assert_eq!((k[1].len, k[1].start), (0, 2));
        assert!((k[1].angle - 0.625).abs() < 1e-12);
        assert!((k[1].time - (1.0 + 0.3125) / 4.0).abs() < 1e-12);
        assert!((k[2].angle - 1.625).abs() < 1e-12);
        assert!(!k[1].turning);
    }

    #[test]
    fn rests_anchor_both_ends() {
        let t: Vec<f64> = (0..8).map(|l| l as f64).collect();
        // Ends just past the 0.5 border of codewords 0 and 1, inside the hysteresis band: the
        // last symbol stays 1; an end rest at 0.45 (nearest 0) appends the region of 0.
        let q = [2.0, 1.9, 1.5, 1.1, 0.9, 0.6, 0.47, 0.46];
        let k = points(&t, &q, (2.0, 0.45), &LearnConfig::default());
        assert_eq!(symbols_of(&k), vec![2, 1, 0]);
        assert_eq!((k[2].len, k[2].angle, k[2].time), (0, 0.46, 1.0));
        // A last excursion into 0 with the rest nearest to 1 is given back to 1.
        let q = [2.0, 1.9, 1.5, 1.1, 0.9, 0.6, 0.2, 0.56];
        let k = points(&t, &q, (2.0, 0.55), &LearnConfig::default());
        assert_eq!(symbols_of(&k), vec![2, 1]);
        assert_eq!(k[1].len, 5);
        // The first kept sample is already past the threshold from the rest's cell.
        let q = [0.7, 0.9, 1.3, 1.9, 2.0, 2.0, 2.0, 2.0];
        let k = points(&t, &q, (0.45, 2.0), &LearnConfig::default());
        assert_eq!(symbols_of(&k), vec![0, 1, 2]);
        assert_eq!((k[0].len, k[0].time, k[1].time), (0, 0.0, 0.0));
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
        let k = points(&t, &q, (q[0], q[q.len() - 1]), &LearnConfig::default());
        let peak = k.iter().find(|k| k.turning).unwrap();
        assert_eq!(peak.symbol, 2);
        assert!((peak.angle - 1.8).abs() < 1e-9, "{}", peak.angle);
        assert!((peak.time - 0.5).abs() < 1e-9);
        let plain = LearnConfig {
            turning_points: TurningPoints::Mean,
            ..LearnConfig::default()
        };
        let mean = points(&t, &q, (q[0], q[q.len() - 1]), &plain);
        let flat = mean.iter().find(|k| k.turning).unwrap();
        assert!(
            flat.angle < 1.75,
            "the run mean flattens the peak: {}",
            flat.angle
        );
    }
}

//! The registration stage (`generation = "registered"`): the HMM states as landmarks of one time
//! warp per demonstration shared by all joints, and the knots as bin averages of the warped
//! demonstrations (docs/method.md, "Registration").

use std::ops::Range;

use super::auxiliary::StateOutput;
use super::demo::Demo;
use super::hmm::Posteriors;
use super::keypoints::KeyPoint;
use super::knots::KnotGaps;
use super::pool::{self, Block};
use super::trim::Rests;

/// Half-width (normalised time) of the neighbourhood whose landmarks vote on each one.
const VOTE_WINDOW: f64 = 0.05;

/// Tukey's biweight constant, in robust standard deviations of the residuals.
const TUKEY: f64 = 4.685;

/// Registration uses the landmarks of joints whose range is at least this fraction of the largest.
pub const LANDMARK_RANGE_FRACTION: f64 = 0.2;

/// Registered generation uses at least this many bins.
pub const MIN_BINS: usize = 8;

/// A key-point as a landmark of its demonstration's time warp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Landmark {
    /// The key-point's normalised time in its demonstration.
    pub time: f64,
    /// Where it belongs on the common time axis: the mean time of its most likely state.
    pub target: f64,
    /// How precisely it is placed in time: an inverse variance (1 / normalised time^2).
    pub weight: f64,
}

impl Landmark {
    /// Inside (0, 1), with a finite target and a positive finite weight.
    fn usable(&self) -> bool {
        self.time > 0.0
            && self.time < 1.0
            && self.target.is_finite()
            && self.weight > 0.0
            && self.weight.is_finite()
    }
}

/// The landmarks one joint gives one demonstration: each key-point decoded to its most likely state,
/// at that state's mean time, weighted by [`timing_weight`] (noise `sigma`, normalised sample
/// `period`); a state visited less than `min_occupancy` gives none.
pub fn landmarks(
    points: &[KeyPoint],
    posteriors: &Posteriors,
    states: &[StateOutput],
    min_occupancy: f64,
    sigma: f64,
    period: f64,
) -> Vec<Landmark> {
    points
        .iter()
        .zip(&posteriors.gamma)
        .enumerate()
        .filter_map(|(k, (point, gamma))| {
            let best = (0..gamma.len())
                .max_by(|&u, &v| gamma[u].total_cmp(&gamma[v]))
                .unwrap_or(0);
            (states[best].occupancy >= min_occupancy).then(|| Landmark {
                time: point.time,
                target: states[best].tau,
                weight: timing_weight(points, k, sigma, period),
            })
        })
        .collect()
}

/// How precisely key-point `k` is placed in time, as an inverse variance (1 / normalised time^2):
/// the noise `sigma` shifts a crossing by about sigma / |speed| (the slope of the key-point angles
/// around `k`), the sampling by up to a `period`.
pub fn timing_weight(points: &[KeyPoint], k: usize, sigma: f64, period: f64) -> f64 {
    let (a, b) = (k.saturating_sub(1), (k + 1).min(points.len() - 1));
    let dt = points[b].time - points[a].time;
    let dq = (points[b].angle - points[a].angle).abs();
    let speed = if dt > 0.0 { dq / dt } else { f64::INFINITY };
    let spread = sigma / speed;
    1.0 / (spread * spread + period * period / 12.0)
}

/// A monotone piecewise-linear time warp on [0, 1]: `[normalised time, registered time]` points,
/// from (0, 0) to (1, 1).
#[derive(Debug, Clone, PartialEq)]
pub struct Warp {
    points: Vec<[f64; 2]>,
}

impl Warp {
    /// The warp through `landmarks`, robust to a run of wrong ones: each weight is scaled by Tukey's
    /// biweight of the landmark's offset from the weighted median offset of its neighbours within
    /// `VOTE_WINDOW`, then the landmarks get a weighted isotonic fit.
    pub fn fit(landmarks: &[Landmark]) -> Warp {
        let mut points: Vec<Landmark> = landmarks.iter().filter(|p| p.usable()).copied().collect();
        points.sort_unstable_by(|a, b| a.time.total_cmp(&b.time));
        let mut window: Vec<(f64, f64)> = Vec::new();
        let residuals: Vec<f64> = points
            .iter()
            .map(|p| {
                let lo = points.partition_point(|q| q.time < p.time - VOTE_WINDOW);
                let hi = points.partition_point(|q| q.time <= p.time + VOTE_WINDOW);
                window.clear();
                window.extend(points[lo..hi].iter().map(|q| (q.target - q.time, q.weight)));
                let local = weighted_median(&mut window).unwrap_or(0.0);
                p.target - p.time - local
            })
            .collect();
        let mut pairs: Vec<(f64, f64)> = residuals
            .iter()
            .zip(&points)
            .map(|(r, p)| (r.abs(), p.weight))
            .collect();
        let spread = weighted_median(&mut pairs).unwrap_or(0.0) * 1.4826;
        pairs.clear();
        pairs.extend(points.iter().map(|p| (1.0 / p.weight.sqrt(), p.weight)));
        let uncertainty = weighted_median(&mut pairs).unwrap_or(0.0);
        let scale = TUKEY * spread.max(uncertainty);
        if scale > 0.0 {
            for (p, r) in points.iter_mut().zip(&residuals) {
                let u = r / scale;
                p.weight *= if u.abs() < 1.0 {
                    (1.0 - u * u).powi(2)
                } else {
                    0.0
                };
            }
        }
        Warp::isotonic(&points)
    }

    /// The weighted isotonic fit of `landmarks`: targets made non-decreasing by
    /// pool-adjacent-violators, ends pinned at (0, 0) and (1, 1).
    fn isotonic(landmarks: &[Landmark]) -> Warp {
        let mut points: Vec<Landmark> = landmarks.iter().filter(|p| p.usable()).copied().collect();
        points.sort_unstable_by(|a, b| a.time.total_cmp(&b.time));
        let mut blocks: Vec<Block> = Vec::with_capacity(points.len() + 2);
        // (The pinned ends never pool: every target is in [0, 1].)
        let pin = |at: f64| Landmark {
            time: at,
            target: at,
            weight: 1.0,
        };
        for p in std::iter::once(pin(0.0))
            .chain(points)
            .chain(std::iter::once(pin(1.0)))
        {
            pool::push(&mut blocks, Block::point(p.weight, p.target, p.time), 0.0);
        }
        let mut out: Vec<[f64; 2]> = blocks.iter().map(|b| [b.value(), b.key()]).collect();
        out.dedup_by(|b, a| b[0] <= a[0]);
        if let Some(first) = out.first_mut() {
            *first = [0.0, first[1].max(0.0)];
        }
        Warp { points: out }
    }

    /// The registered time of normalised time `x` (linear between points, clamped to the ends).
    pub fn apply(&self, x: f64) -> f64 {
        let warp = &self.points;
        let k = warp.partition_point(|p| p[0] <= x);
        if k == 0 {
            return warp[0][1];
        }
        if k == warp.len() {
            return warp[k - 1][1];
        }
        let (a, b) = (warp[k - 1], warp[k]);
        a[1] + (x - a[0]) / (b[0] - a[0]) * (b[1] - a[1])
    }
}

/// The weighted median of `(value, weight)` pairs (sorts them); `None` when empty.
fn weighted_median(pairs: &mut [(f64, f64)]) -> Option<f64> {
    pairs.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = pairs.iter().map(|p| p.1).sum();
    let mut acc = 0.0;
    for &(v, w) in pairs.iter() {
        acc += w;
        if acc >= 0.5 * total {
            return Some(v);
        }
    }
    pairs.last().map(|p| p.0)
}

/// The bins of registered generation for a joint that moves `range` under white noise `sigma`:
/// at most sqrt(`c` range / sigma), at least [`MIN_BINS`], never more than `bins` (the most
/// detailed joint's); `c` = 0 turns the cap off.
pub fn noise_bins(bins: usize, range: f64, sigma: f64, c: f64) -> usize {
    let cap = (c * range / sigma).sqrt();
    if c > 0.0 && cap < bins as f64 {
        (cap as usize).max(MIN_BINS)
    } else {
        bins
    }
}

/// Sums of registered times and angles, and how many were added.
#[derive(Debug, Clone, Copy, Default)]
struct Sums {
    time: f64,
    angle: f64,
    count: usize,
}

impl Sums {
    fn add(&mut self, time: f64, angle: f64) {
        self.time += time;
        self.angle += angle;
        self.count += 1;
    }
}

/// A demonstration's kept samples `kept`, in order, at their registered times under the warp
/// through its `landmarks` (every joint's knots read the same times).
pub fn registered_times(demo: &Demo, kept: &Range<usize>, landmarks: &[Landmark]) -> Vec<f64> {
    let warp = Warp::fit(landmarks);
    let t = &demo.t()[kept.clone()];
    let (t0, span) = (t[0], t[t.len() - 1] - t[0]);
    t.iter().map(|&tl| warp.apply((tl - t0) / span)).collect()
}

/// The demonstrations on the common time axis: each one's kept samples under its warp.
#[derive(Debug, Clone)]
pub struct Aligned<'a> {
    demos: &'a [Demo],
    kept: &'a [Range<usize>],
    /// Per demonstration, [`registered_times`] of its kept samples.
    times: Vec<Vec<f64>>,
}

impl<'a> Aligned<'a> {
    /// Demonstration r's kept samples `kept[r]` at its registered `times[r]`.
    pub fn new(demos: &'a [Demo], kept: &'a [Range<usize>], times: Vec<Vec<f64>>) -> Self {
        Aligned { demos, kept, times }
    }

    /// Knots of joint `i`: the `rests` at 0 and 1, and per bin of registered time the mean over
    /// the demonstrations of each one's mean (time, angle) in the bin (or its interpolated angle
    /// at the bin's centre); knots closer than `gaps` allow are left out.
    pub fn knots(&self, i: usize, bins: usize, rests: Rests, gaps: KnotGaps) -> Vec<[f64; 2]> {
        // Per bin: the sum over the demonstrations of each one's mean (time, angle) there.
        let mut sum = vec![Sums::default(); bins];
        let mut bin = vec![Sums::default(); bins];
        for ((d, r), u) in self.demos.iter().zip(self.kept).zip(&self.times) {
            let q = &d.q(i)[r.clone()];
            bin.fill(Sums::default());
            for (&ul, &ql) in u.iter().zip(q) {
                let b = ((ul * bins as f64) as usize).min(bins - 1);
                bin[b].add(ul, ql);
            }
            for (b, (s, here)) in sum.iter_mut().zip(&bin).enumerate() {
                if here.count > 0 {
                    let count = here.count as f64;
                    s.add(here.time / count, here.angle / count);
                } else {
                    // u is non-decreasing: the samples registered around the bin's centre.
                    let centre = (b as f64 + 0.5) / bins as f64;
                    let k = u.partition_point(|&x| x <= centre).clamp(1, u.len() - 1);
                    let (ua, ub) = (u[k - 1], u[k]);
                    let h = if ub > ua {
                        ((centre - ua) / (ub - ua)).clamp(0.0, 1.0)
                    } else {
                        0.5
                    };
                    s.add(centre, q[k - 1] + h * (q[k] - q[k - 1]));
                }
            }
        }
        let m = self.demos.len() as f64;
        let mut knots = vec![[0.0, rests.start]];
        for s in &sum {
            let c = s.time / m;
            if c >= gaps.end && c <= 1.0 - gaps.end && c > knots[knots.len() - 1][0] + gaps.min {
                knots.push([c, s.angle / m]);
            }
        }
        knots.push([1.0, rests.end]);
        knots
    }
}
#[cfg(test)]
mod tests {
    use super::*;

    /// Landmarks from `[time, target, weight]` triples.
    fn marks(triples: &[[f64; 3]]) -> Vec<Landmark> {
        triples
            .iter()
            .map(|&[time, target, weight]| Landmark {
                time,
                target,
                weight,
            })
            .collect()
    }

    #[test]
    fn isotonic_fit_is_monotone_and_pinned() {
        // (0.2 -> 0.3), (0.4 -> 0.25) violate monotonicity: pooled to their mean 0.275.
        let w = Warp::isotonic(&marks(&[
            [0.4, 0.25, 1.0],
            [0.2, 0.3, 1.0],
            [0.7, 0.8, 1.0],
        ]));
        assert_eq!(w.points.first(), Some(&[0.0, 0.0]));
        assert_eq!(w.points.last(), Some(&[1.0, 1.0]));
        assert!(
            w.points
                .windows(2)
                .all(|p| p[0][0] < p[1][0] && p[0][1] <= p[1][1])
        );
        assert!((w.apply(0.3) - 0.275).abs() < 1e-12, "{w:?}");
        assert!((w.apply(0.85) - 0.9).abs() < 1e-12);
        assert_eq!(w.apply(2.0), 1.0);
    }

    #[test]
    fn weights_pull_pooled_blocks() {
        // A violation, the first landmark three times as sure: the block sits at (0.225, 0.2875).
        let w = Warp::isotonic(&marks(&[[0.2, 0.3, 3.0], [0.3, 0.25, 1.0]]));
        assert!(
            (w.points[1][0] - 0.225).abs() < 1e-12 && (w.points[1][1] - 0.2875).abs() < 1e-12,
            "{w:?}"
        );
    }

    #[test]
    fn a_run_of_wrong_landmarks_is_outvoted() {
        // Two joints' landmarks on y = x (every 0.01, with a little scatter); on 0.3..0.5 the
        // slower joint's (less sure: timing uncertainties 0.002 and 0.004) are 0.15 late, a stretch
        // decoded to the states of another pass over the same angles. The plain fit is pulled
        // towards them and, pooling them with the right landmarks after the stretch, bends the
        // warp beyond it; the robust warp follows the fast joint.
        let mut lm: Vec<[f64; 3]> = Vec::new();
        for k in 1..100 {
            let x = k as f64 / 100.0;
            let e = 0.002 * ((k * 7919 % 13) as f64 / 6.0 - 1.0);
            lm.push([x, x + e, 1.0 / (0.002 * 0.002)]);
            let wrong = if (0.3..0.5).contains(&x) { 0.15 } else { 0.0 };
            lm.push([x + 0.003, x + 0.003 - e + wrong, 1.0 / (0.004 * 0.004)]);
        }
        let plain = Warp::isotonic(&marks(&lm));
        let robust = Warp::fit(&marks(&lm));
        let worst = |w: &Warp| {
            (1..100)
                .map(|k| k as f64 / 100.0)
                .map(|x| (w.apply(x) - x).abs())
                .fold(0.0, f64::max)
        };
        assert!(worst(&plain) > 0.02, "{}", worst(&plain));
        assert!(worst(&robust) < 0.005, "{}", worst(&robust));
    }

    #[test]
    fn identity_warps_give_the_mean_at_bin_centres() {
        // Two demonstrations of q = x at different sampling; no landmarks: identity warps, knots
        // on q = u.
        let make = |n: usize| {
            let t: Vec<f64> = (0..n).map(|l| l as f64 / (n - 1) as f64).collect();
            Demo::new("d", vec!["a".into()], t.clone(), vec![t]).unwrap()
        };
        let demos = [make(101), make(57)];
        let kept = [0..101, 0..57];
        let times = (demos.iter().zip(&kept))
            .map(|(d, r)| registered_times(d, r, &[]))
            .collect();
        let aligned = Aligned::new(&demos, &kept, times);
        let rests = Rests {
            start: 0.0,
            end: 1.0,
        };
        let gaps = KnotGaps {
            min: 0.01,
            end: 0.01,
        };
        let k = aligned.knots(0, 10, rests, gaps);
        assert_eq!(k.len(), 12);
        assert!(k.iter().all(|p| (p[0] - p[1]).abs() < 1e-12), "{k:?}");
    }

    #[test]
    fn noise_caps_the_bins() {
        // 1 rad under 5 mrad: sqrt(5 * 200) = 31.6 bins; under 0.1 mrad sqrt(50 000) = 223.
        assert_eq!(noise_bins(100, 1.0, 5e-3, 5.0), 31);
        assert_eq!(noise_bins(100, 1.0, 1e-4, 5.0), 100);
        // Never below the floor, never capped without noise or with the cap off.
        assert_eq!(noise_bins(100, 1e-3, 5e-3, 5.0), MIN_BINS);
        assert_eq!(noise_bins(100, 1.0, 0.0, 5.0), 100);
        assert_eq!(noise_bins(100, 1.0, 5e-3, 0.0), 100);
    }
}

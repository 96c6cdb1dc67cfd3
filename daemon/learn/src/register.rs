//! Registered generation (option `generation = "registered"`): the HMM states as landmarks for a
//! shared time warp per demonstration, and the joint angles averaged at the same registered time.
//!
//! Per joint, each key-point of a demonstration is decoded to its most likely state, whose mean
//! time is where that key-point belongs on the common time axis. Pooling the landmarks of all
//! joints gives one monotone warp per demonstration (pool-adjacent-violators), so every joint of a
//! demonstration is warped alike and the joints stay coordinated; the states' per-joint mean times
//! otherwise drift apart where a joint moves slowly or noisily. The knots are then bin averages of
//! all demonstrations' samples at equal registered time (vertical averaging after alignment, as in
//! DTW barycenter averaging, but with the alignment from the HMM).

use std::ops::Range;

use super::demo::Demo;

/// Half-width (normalised time) of the neighbourhood whose landmarks vote on each one.
const VOTE_WINDOW: f64 = 0.05;

/// Tukey's biweight constant, in robust standard deviations of the residuals.
const TUKEY: f64 = 4.685;

/// A monotone piecewise-linear warp through `(x, y, weight)` landmarks on [0, 1] x [0, 1], robust
/// to a run of wrong ones: each landmark's offset y - x is compared with the weighted median
/// offset of the landmarks within [`VOTE_WINDOW`] of it, its weight scaled by Tukey's biweight of
/// that residual (scale: 1.4826 times the weighted median absolute residual, at least the
/// landmarks' median timing uncertainty 1 / sqrt(weight)), and the reweighted landmarks given to
/// the weighted isotonic fit ([`isotonic`]). A joint whose HMM decodes a stretch of one
/// demonstration to the states of another pass over the same angles (a motion that goes back and
/// forth) gives such a run; the landmarks of the other joints, which agree among themselves and
/// are surer where they move fast, outvote it.
pub fn warp(landmarks: &[[f64; 3]]) -> Vec<[f64; 2]> {
    let mut points: Vec<[f64; 3]> = landmarks.iter().filter(|p| usable(p)).copied().collect();
    points.sort_unstable_by(|a, b| a[0].total_cmp(&b[0]));
    let mut window: Vec<(f64, f64)> = Vec::new();
    let residuals: Vec<f64> = points
        .iter()
        .map(|p| {
            let lo = points.partition_point(|q| q[0] < p[0] - VOTE_WINDOW);
            let hi = points.partition_point(|q| q[0] <= p[0] + VOTE_WINDOW);
            window.clear();
            window.extend(points[lo..hi].iter().map(|q| (q[1] - q[0], q[2])));
            let local = weighted_median(&mut window).unwrap_or(0.0);
            p[1] - p[0] - local
        })
        .collect();
    let mut pairs: Vec<(f64, f64)> = residuals
        .iter()
        .zip(&points)
        .map(|(r, p)| (r.abs(), p[2]))
        .collect();
    let spread = weighted_median(&mut pairs).unwrap_or(0.0) * 1.4826;
    pairs.clear();
    pairs.extend(points.iter().map(|p| (1.0 / p[2].sqrt(), p[2])));
    let uncertainty = weighted_median(&mut pairs).unwrap_or(0.0);
    let scale = TUKEY * spread.max(uncertainty);
    if scale > 0.0 {
        for (p, r) in points.iter_mut().zip(&residuals) {
            let u = r / scale;
            p[2] *= if u.abs() < 1.0 {
                (1.0 - u * u).powi(2)
            } else {
                0.0
            };
        }
    }
    isotonic(&points)
}

/// A landmark inside (0, 1) with a finite time and a positive finite weight.
fn usable(p: &[f64; 3]) -> bool {
    p[0] > 0.0 && p[0] < 1.0 && p[1].is_finite() && p[2] > 0.0 && p[2].is_finite()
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

/// The weighted isotonic fit of `(x, y, weight)` landmarks: sorted by x, y made non-decreasing by
/// pool-adjacent-violators (a pooled block sits at the weighted means of its x and y), ends
/// pinned at (0, 0) and (1, 1).
fn isotonic(landmarks: &[[f64; 3]]) -> Vec<[f64; 2]> {
    let mut points: Vec<[f64; 3]> = landmarks.iter().filter(|p| usable(p)).copied().collect();
    points.sort_unstable_by(|a, b| a[0].total_cmp(&b[0]));
    // Blocks of (weight, sum x, sum y).
    let mut blocks: Vec<(f64, f64, f64)> = Vec::with_capacity(points.len() + 2);
    // (The pinned ends never pool: every y is in [0, 1].)
    for p in std::iter::once([0.0, 0.0, 1.0])
        .chain(points)
        .chain(std::iter::once([1.0, 1.0, 1.0]))
    {
        blocks.push((p[2], p[2] * p[0], p[2] * p[1]));
        while blocks.len() > 1 {
            let (w1, x1, y1) = blocks[blocks.len() - 1];
            let (w0, x0, y0) = blocks[blocks.len() - 2];
            if y1 / w1 >= y0 / w0 {
                break;
            }
            blocks.pop();
            let last = blocks.len() - 1;
            blocks[last] = (w0 + w1, x0 + x1, y0 + y1);
        }
    }
    let mut out: Vec<[f64; 2]> = blocks.iter().map(|&(w, x, y)| [x / w, y / w]).collect();
    out.dedup_by(|b, a| b[0] <= a[0]);
    if let Some(first) = out.first_mut() {
        *first = [0.0, first[1].max(0.0)];
    }
    out
}

/// The warp at `x` (linear between landmarks, clamped to the ends).
pub fn apply(warp: &[[f64; 2]], x: f64) -> f64 {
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

/// Knots of joint `i` from `bins` bins of registered time: demonstration r's samples at
/// normalised time x sit at registered time `apply(&warps[r], x)`; per bin, each demonstration
/// gives the mean (registered time, angle) of its samples in the bin (or, with none there, its
/// interpolated angle at the bin's centre), and the knot is the mean over the demonstrations, so
/// every demonstration counts alike however densely it was sampled. `start` and `end` at 0 and 1;
/// knots within `min_gap` of each other, or within `end_gap` of the ends, are left out.
pub fn knots(
    demos: &[Demo],
    kept: &[Range<usize>],
    warps: &[Vec<[f64; 2]>],
    i: usize,
    bins: usize,
    (start, end): (f64, f64),
    (min_gap, end_gap): (f64, f64),
) -> Vec<[f64; 2]> {
    let mut sum = vec![(0.0f64, 0.0f64); bins];
    let mut bin = vec![(0.0f64, 0.0f64, 0usize); bins];
    for ((d, r), w) in demos.iter().zip(kept).zip(warps) {
        let t = &d.t()[r.clone()];
        let q = &d.q(i)[r.clone()];
        let (t0, span) = (t[0], t[t.len() - 1] - t[0]);
        let u: Vec<f64> = t.iter().map(|&tl| apply(w, (tl - t0) / span)).collect();
        bin.iter_mut().for_each(|b| *b = (0.0, 0.0, 0));
        for (&ul, &ql) in u.iter().zip(q) {
            let b = ((ul * bins as f64) as usize).min(bins - 1);
            bin[b].0 += ul;
            bin[b].1 += ql;
            bin[b].2 += 1;
        }
        for (b, (s, &(su, sq, c))) in sum.iter_mut().zip(&bin).enumerate() {
            if c > 0 {
                s.0 += su / c as f64;
                s.1 += sq / c as f64;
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
                s.0 += centre;
                s.1 += q[k - 1] + h * (q[k] - q[k - 1]);
            }
        }
    }
    let m = demos.len() as f64;
    let mut knots = vec![[0.0, start]];
    for &(su, sq) in &sum {
        let c = su / m;
        if c >= end_gap && c <= 1.0 - end_gap && c > knots[knots.len() - 1][0] + min_gap {
            knots.push([c, sq / m]);
        }
    }
    knots.push([1.0, end]);
    knots
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isotonic_fit_is_monotone_and_pinned() {
        // (0.2 -> 0.3), (0.4 -> 0.25) violate monotonicity: pooled to their mean 0.275.
        let w = isotonic(&[[0.4, 0.25, 1.0], [0.2, 0.3, 1.0], [0.7, 0.8, 1.0]]);
        assert_eq!(w.first(), Some(&[0.0, 0.0]));
        assert_eq!(w.last(), Some(&[1.0, 1.0]));
        assert!(
            w.windows(2)
                .all(|p| p[0][0] < p[1][0] && p[0][1] <= p[1][1])
        );
        assert!((apply(&w, 0.3) - 0.275).abs() < 1e-12, "{w:?}");
        assert!((apply(&w, 0.85) - 0.9).abs() < 1e-12);
        assert_eq!(apply(&w, 2.0), 1.0);
    }

    #[test]
    fn weights_pull_pooled_blocks() {
        // A violation, the first landmark three times as sure: the block sits at (0.225, 0.2875).
        let w = isotonic(&[[0.2, 0.3, 3.0], [0.3, 0.25, 1.0]]);
        assert!(
            (w[1][0] - 0.225).abs() < 1e-12 && (w[1][1] - 0.2875).abs() < 1e-12,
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
        let plain = isotonic(&lm);
        let robust = warp(&lm);
        let worst = |w: &[[f64; 2]]| {
            (1..100)
                .map(|k| k as f64 / 100.0)
                .map(|x| (apply(w, x) - x).abs())
                .fold(0.0, f64::max)
        };
        assert!(worst(&plain) > 0.02, "{}", worst(&plain));
        assert!(worst(&robust) < 0.005, "{}", worst(&robust));
    }

    #[test]
    fn identity_landmarks_give_the_mean_at_bin_centres() {
        // Two demonstrations of q = x at different sampling; identity warps: knots on q = u.
        let make = |n: usize| {
            let t: Vec<f64> = (0..n).map(|l| l as f64 / (n - 1) as f64).collect();
            Demo::new("d", vec!["a".into()], t.clone(), vec![t]).unwrap()
        };
        let demos = [make(101), make(57)];
        let kept = [0..101, 0..57];
        let id = vec![vec![[0.0, 0.0], [1.0, 1.0]]; 2];
        let k = knots(&demos, &kept, &id, 0, 10, (0.0, 1.0), (0.01, 0.01));
        assert_eq!(k.len(), 12);

        assert!(k.iter().all(|p| (p[0] - p[1]).abs() < 1e-12), "{k:?}");
    }
}

//! Trimming the resting head and tail of a demonstration, by displacement (METHOD.md step 1).

use std::ops::Range;

use super::demo::Demo;

/// The samples to keep: from the last sample before any joint has moved more than `threshold[i]`
/// away from the start posture, to the first sample after which no joint is more than
/// `threshold[i]` away from the end posture. A joint with `threshold[i] = f64::INFINITY` is ignored
/// (a joint that never moves). A demonstration in which nothing moves is kept whole.
pub fn trim_range(demo: &Demo, threshold: &[f64]) -> Range<usize> {
    let n = demo.len();
    let moved = |l: usize, reference: usize| {
        (0..demo.joints().len()).any(|i| {
            let q = demo.q(i);
            (q[l] - q[reference]).abs() > threshold[i]
        })
    };
    let Some(first_moved) = (0..n).find(|&l| moved(l, 0)) else {
        return 0..n;
    };
    let last_moved = (0..n).rev().find(|&l| moved(l, n - 1)).unwrap_or(n - 1);
    let start = first_moved.saturating_sub(1);
    let end = (last_moved + 2).min(n);
    // A motion whose start excursion comes after its end excursion (it returns to the start
    // posture and ends there) still covers [start, end): both are computed from the same samples.
    if start < end { start..end } else { 0..n }
}

/// The trimming thresholds: `fraction` of each joint's pooled range, or infinity for a joint whose
/// range is at most `static_range`.
pub fn thresholds(ranges: &[f64], fraction: f64, static_range: f64) -> Vec<f64> {
    ranges
        .iter()
        .map(|&r| {
            if r <= static_range {
                f64::INFINITY
            } else {
                fraction * r
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn demo(q: Vec<f64>, q2: Vec<f64>) -> Demo {
        let t = (0..q.len()).map(|l| l as f64 * 0.01).collect();
        Demo::new("m", vec!["a".into(), "b".into()], t, vec![q, q2]).unwrap()
    }

    #[test]
    fn keeps_last_rest_sample_and_first_end_rest_sample() {
        // Rest at 0 for 4 samples, ramp to 1, rest at 1 for 3 samples; joint b is static.
        let q = vec![0.0, 0.0, 0.0, 0.0, 0.25, 0.5, 0.75, 1.0, 1.0, 1.0];
        let demo = demo(q, vec![0.3; 10]);
        let th = thresholds(&[1.0, 0.0], 0.02, 1e-3);
        assert_eq!(th[1], f64::INFINITY);
        // First sample beyond 0.02 from start: index 4, keep from 3. Last sample beyond 0.02 from the
        // end: index 6, keep to 7 inclusive.
        assert_eq!(trim_range(&demo, &th), 3..8);
    }

    #[test]
    fn displacement_not_velocity_noise_below_threshold_is_rest() {
        let mut q = vec![0.0, 0.01, -0.01, 0.015, 0.0];
        q.extend([0.5, 1.0, 0.99, 1.01, 1.0]);
        let demo = demo(q, vec![0.0; 10]);
        let th = thresholds(&[1.0, 0.0], 0.02, 1e-3);
        assert_eq!(trim_range(&demo, &th), 4..7);
    }

    #[test]
    fn nothing_moves_keeps_all() {
        let demo = demo(vec![0.0; 6], vec![1.0; 6]);
        assert_eq!(trim_range(&demo, &[0.1, 0.1]), 0..6);
    }
}

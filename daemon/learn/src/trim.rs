//! The trimming stage: the resting head and tail of a demonstration, by displacement (not velocity,
//! which sensor noise defeats), and the rest postures they leave.

use std::ops::Range;

use super::demo::Demo;
use super::noise::JointSignal;
use super::stats::mean;

/// The samples to keep: from the last sample within `onset * threshold[i]` of the start posture
/// before any joint is `threshold[i]` away from it, to the like sample at the tail (infinite
/// thresholds are ignored; nothing moving keeps all). `onset = 1` is the literal rule.
pub fn trim_range(
    demo: &Demo,
    threshold: &[f64],
    onset: f64,
    signals: &[JointSignal],
) -> Range<usize> {
    let n = demo.len();
    let joints = demo.joints().len();
    // The rest postures: medians of the first and last few samples, not one noisy sample each
    // (under IMU-grade noise one sample is off by several mrad, and with a drifting rest no
    // sample near the motion's onset would be within the onset band of it).
    let k = (n / 10).clamp(1, REFERENCE_SAMPLES);
    let reference = |range: Range<usize>| -> Vec<f64> {
        (0..joints)
            .map(|i| {
                let mut v = demo.q(i)[range.clone()].to_vec();
                v.sort_unstable_by(f64::total_cmp);
                v[v.len() / 2]
            })
            .collect()
    };
    let (head, tail) = (reference(0..k), reference(n - k..n));
    // The onset band: `onset` times the threshold, but at least NOISE_ONSET times the noise, so
    // that a rest sample is found near the start of the motion.
    let band: Vec<f64> = threshold
        .iter()
        .zip(signals)
        .map(|(&t, signal)| (onset * t).max(NOISE_ONSET * signal.noise))
        .collect();
    let away = |l: usize, posture: &[f64], limit: &[f64]| {
        (0..joints).any(|i| (demo.q(i)[l] - posture[i]).abs() > limit[i])
    };
    let Some(first_moved) = (0..n).find(|&l| away(l, &head, threshold)) else {
        return 0..n;
    };
    let last_moved = (0..n)
        .rev()
        .find(|&l| away(l, &tail, threshold))
        .unwrap_or(n - 1);
    let start = (0..first_moved)
        .rev()
        .find(|&l| !away(l, &head, &band))
        .unwrap_or(0);
    let end = (last_moved + 1..n)
        .find(|&l| !away(l, &tail, &band))
        .unwrap_or(n - 1)
        + 1;
    if start < end { start..end } else { 0..n }
}

/// At most this many samples at each end give the rest posture (their median).
const REFERENCE_SAMPLES: usize = 25;

/// The onset band is at least this many times the joint's white noise.
const NOISE_ONSET: f64 = 2.5;

/// Whether any joint of `demo` leaves its start posture by more than its threshold.
pub fn moves(demo: &Demo, threshold: &[f64]) -> bool {
    (0..demo.joints().len()).any(|i| {
        let q = demo.q(i);
        q.iter().any(|&x| (x - q[0]).abs() > threshold[i])
    })
}

/// The trimming thresholds: `fraction` of each joint's pooled range, but at least `noise_factor`
/// times its white noise (so that noise alone never counts as leaving the rest), or infinity for a
/// joint that never moves.
pub fn thresholds(signals: &[JointSignal], fraction: f64, noise_factor: f64) -> Vec<f64> {
    signals
        .iter()
        .map(|s| {
            if s.is_static {
                f64::INFINITY
            } else {
                (fraction * s.range).max(noise_factor * s.noise)
            }
        })
        .collect()
}

/// The postures one joint starts and ends a demonstration in (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rests {
    /// The posture it starts in.
    pub start: f64,
    /// The posture it ends in.
    pub end: f64,
}

/// Samples averaged for a rest posture.
const REST_SAMPLES: usize = 50;

/// The postures joint `i` of `demo` starts and ends in: the means of the first and of the last
/// `REST_SAMPLES` (at most) of the resting head and tail that trimming removed from `kept` (the
/// first and last sample when there is no rest).
pub fn rest_postures(demo: &Demo, kept: &Range<usize>, i: usize) -> Rests {
    let q = demo.q(i);
    let n = q.len();
    let head = kept.start.clamp(1, REST_SAMPLES);
    let tail = (n - kept.end).clamp(1, REST_SAMPLES);
    Rests {
        start: mean(q[..head].iter().copied()),
        end: mean(q[n - tail..].iter().copied()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Signals of a moving joint of range 1 and a static joint, both without noise.
    const SIGNALS: [JointSignal; 2] = [
        JointSignal {
            range: 1.0,
            noise: 0.0,
            is_static: false,
        },
        JointSignal {
            range: 0.0,
            noise: 0.0,
            is_static: true,
        },
    ];

    fn demo(q: Vec<f64>, q2: Vec<f64>) -> Demo {
        let t = (0..q.len()).map(|l| l as f64 * 0.01).collect();
        Demo::new("m", vec!["a".into(), "b".into()], t, vec![q, q2]).unwrap()
    }

    #[test]
    fn keeps_last_rest_sample_and_first_end_rest_sample() {
        // Rest at 0 for 4 samples, ramp to 1, rest at 1 for 3 samples; joint b is static.
        let q = vec![0.0, 0.0, 0.0, 0.0, 0.25, 0.5, 0.75, 1.0, 1.0, 1.0];
        let demo = demo(q, vec![0.3; 10]);
        let th = thresholds(&SIGNALS, 0.02, 6.0);
        assert_eq!(th[1], f64::INFINITY);
        // First sample beyond 0.02 from start: index 4, keep from 3. Last sample beyond 0.02 from the
        // end: index 6, keep to 7 inclusive.
        assert_eq!(trim_range(&demo, &th, 1.0, &SIGNALS), 3..8);
        // A refined onset reaches back to where the joint was within 0.1 of the threshold.
        assert_eq!(trim_range(&demo, &th, 0.1, &SIGNALS), 3..8);
    }

    #[test]
    fn displacement_not_velocity_noise_below_threshold_is_rest() {
        let mut q = vec![0.0, 0.01, -0.01, 0.015, 0.0];
        q.extend([0.5, 1.0, 0.99, 1.01, 1.0]);
        let demo = demo(q, vec![0.0; 10]);
        let th = thresholds(&SIGNALS, 0.02, 6.0);
        assert_eq!(trim_range(&demo, &th, 1.0, &SIGNALS), 4..7);
    }

    #[test]
    fn refined_onset_keeps_the_slow_start_of_the_motion() {
        // A slow start: 0, 0.001, 0.004, 0.009, 0.016, 0.025 ... (range 1, threshold 0.02).
        let mut q: Vec<f64> = vec![0.0; 3];
        q.extend((0..=10).map(|k| 0.001 * (k * k) as f64));
        q.extend([0.1, 0.1, 0.1]);
        let n = q.len();
        let demo = demo(q, vec![0.0; n]);
        let th = thresholds(&SIGNALS, 0.02, 6.0);
        // The literal rule keeps from 0.016 (the last sample below 0.02): the first 1.6 % is lost.
        assert_eq!(trim_range(&demo, &th, 1.0, &SIGNALS).start, 7);
        // Onset 0.1 (0.002 rad): keeps from 0.001, the last sample within 0.002 of the start.
        assert_eq!(trim_range(&demo, &th, 0.1, &SIGNALS).start, 4);
    }

    #[test]
    fn nothing_moves_keeps_all() {
        let demo = demo(vec![0.0; 6], vec![1.0; 6]);
        assert_eq!(trim_range(&demo, &[0.1, 0.1], 0.1, &SIGNALS), 0..6);
    }
}

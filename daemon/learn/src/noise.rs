//! The measuring stage: sensor noise and motion, estimated from a recorded signal without knowing
//! where it rests (from the second differences: sqrt(6) sigma for white noise, q'' dt^2 for a
//! smooth motion). Every "moved or static" decision of the learner scales with this noise.

use super::demo::Demo;
use super::stats::median;

/// What training measures of one joint over all demonstrations, before trimming.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointSignal {
    /// The range of its samples over all demonstrations (rad).
    pub range: f64,
    /// Its white sensor noise (rad): the median over the demonstrations of [`white_noise`]
    /// (robust to one demonstration recorded differently).
    pub noise: f64,
    /// It never moves: its range after a moving mean of [`SMOOTHING_SECONDS`] is at most the
    /// static limit.
    pub is_static: bool,
}

impl JointSignal {
    /// Joint `i` of `demos`; it is static when its smoothed range is at most `static_range` or
    /// `static_noise` times its noise, whichever is larger.
    pub fn measure(demos: &[Demo], i: usize, static_range: f64, static_noise: f64) -> JointSignal {
        let (lo, hi) = demos
            .iter()
            .flat_map(|d| d.q(i))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
                (lo.min(x), hi.max(x))
            });
        let mut noises: Vec<f64> = demos.iter().map(|d| white_noise(d.q(i))).collect();
        let noise = median(&mut noises);
        let (smooth_lo, smooth_hi) = demos
            .iter()
            .map(|d| smoothed_range(d.q(i), window(d.t(), SMOOTHING_SECONDS)))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (a, b)| {
                (lo.min(a), hi.max(b))
            });
        JointSignal {
            range: hi - lo,
            noise,
            is_static: smooth_hi - smooth_lo <= static_range.max(static_noise * noise),
        }
    }
}

/// Robust white-noise standard deviation of `q` (rad): median(|q\[l+1\] - 2 q\[l\] + q\[l-1\]|) /
/// (0.6745 sqrt 6). 0 for fewer than 3 samples.
pub fn white_noise(q: &[f64]) -> f64 {
    if q.len() < 3 {
        return 0.0;
    }
    let mut d: Vec<f64> = q
        .windows(3)
        .map(|w| (w[2] - 2.0 * w[1] + w[0]).abs())
        .collect();
    let mid = d.len() / 2;
    let (_, median, _) = d.select_nth_unstable_by(mid, f64::total_cmp);
    *median / (0.674_489_75 * 6f64.sqrt())
}

/// The longest moving mean used against noise (s): short against a human motion (a
/// minimum-jerk reach of 0.6 s changes little over 50 ms), long enough to average many samples at
/// high rates.
pub const SMOOTHING_SECONDS: f64 = 0.05;

/// The odd number of samples of `t` (sampled about uniformly) that spans `seconds` (at least 1).
pub fn window(t: &[f64], seconds: f64) -> usize {
    if t.len() < 2 {
        return 1;
    }
    let dt = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
    ((seconds / dt).round() as usize).max(1) | 1
}

/// A centred moving mean of `q` over `window` samples (odd, at least 1), truncated at the ends.
pub fn moving_mean(q: &[f64], window: usize) -> Vec<f64> {
    let half = window / 2;
    let n = q.len();
    let mut prefix = Vec::with_capacity(n + 1);
    prefix.push(0.0);
    for &x in q {
        prefix.push(prefix[prefix.len() - 1] + x);
    }
    (0..n)
        .map(|l| {
            let (a, b) = (l.saturating_sub(half), (l + half + 1).min(n));
            (prefix[b] - prefix[a]) / (b - a) as f64
        })
        .collect()
}

/// The range (min, max) of `q` after a centred moving mean over `window` samples (odd, at least
/// 1): the noise of one sample no longer counts as motion.
pub fn smoothed_range(q: &[f64], window: usize) -> (f64, f64) {
    moving_mean(q, window)
        .into_iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), m| {
            (lo.min(m), hi.max(m))
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// xorshift + Box-Muller, deterministic.
    fn gauss(n: usize, sigma: f64) -> Vec<f64> {
        let mut s = 0x2545_f491_4f6c_dd1du64;
        let mut u = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            ((s >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        (0..n)
            .map(|_| sigma * (-2.0 * u().ln()).sqrt() * (std::f64::consts::TAU * u()).cos())
            .collect()
    }

    #[test]
    fn white_noise_is_found_under_a_smooth_motion() {
        // 1 kHz, a 1 rad minimum-jerk-like swing over 2 s, plus 1 mrad white noise.
        let noise = gauss(4000, 1e-3);
        let q: Vec<f64> = noise
            .iter()
            .enumerate()
            .map(|(l, e)| (l as f64 * 1e-3 * std::f64::consts::PI).sin() + e)
            .collect();
        let sigma = white_noise(&q);
        assert!((sigma - 1e-3).abs() < 0.05e-3, "{sigma}");
        assert_eq!(white_noise(&[1.0, 2.0]), 0.0);
        // A noiseless ramp has no noise.
        let ramp: Vec<f64> = (0..100).map(|l| l as f64 * 0.01).collect();
        assert!(white_noise(&ramp) < 1e-12);
    }

    #[test]
    fn smoothing_removes_the_noise_from_the_range() {
        let q = gauss(10_000, 1e-3);
        let (lo, hi) = smoothed_range(&q, 1);
        assert!(hi - lo > 6e-3, "raw range {}", hi - lo);
        let (lo, hi) = smoothed_range(&q, 101);
        // Noise / sqrt(101) ~ 1e-4: the range of the means is well below 1 mrad.
        assert!(hi - lo < 1e-3, "smoothed range {}", hi - lo);
        let (lo, hi) = smoothed_range(&[0.0, 0.0, 3.0, 0.0, 0.0], 1);
        assert_eq!((lo, hi), (0.0, 3.0));
    }
}

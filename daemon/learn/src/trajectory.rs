//! The desired joint trajectory q*(t): every joint's knots on one shared normalised time axis,
//! interpolated with precomputed coefficients, scaled to a duration, clamped to the joint limits;
//! evaluation is O(log K) (O(1) for increasing times) and allocates nothing.

use std::sync::atomic::{AtomicUsize, Ordering};

use super::interp::{Interpolation, Segment, hermite, shift, slopes};
use super::skill::Skill;

/// A trajectory that cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TrajectoryError {
    /// The duration is not finite and positive.
    #[error("duration {0} s: must be finite and > 0")]
    Duration(f64),
    /// A joint's knots are unusable.
    #[error("joint {joint}: {rule}")]
    Knots {
        /// Index of the joint.
        joint: usize,
        /// The rule broken.
        rule: &'static str,
    },
    /// No joint.
    #[error("a trajectory needs at least one joint")]
    NoJoints,
}

/// A value of a joint's curve and when it is taken.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extreme {
    /// Time, s.
    pub time: f64,
    /// The angle (rad) or velocity (rad/s).
    pub value: f64,
}

/// Where a joint's curve, before any clamp, is lowest, highest and fastest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extremes {
    /// The lowest angle.
    pub lowest: Extreme,
    /// The highest angle.
    pub highest: Extreme,
    /// The velocity of largest magnitude (signed).
    pub fastest: Extreme,
}

/// q*(t), dq*/dt and d2q*/dt2 of every joint.
#[derive(Debug)]
pub struct Trajectory {
    duration: f64,
    n: usize,
    /// Merged breakpoints on [0, 1], strictly increasing, first 0, last 1.
    breaks: Vec<f64>,
    /// Segment-major: `coef[s * n + i]` is joint i on `[breaks[s], breaks[s + 1]]`, in normalised time.
    coef: Vec<Segment>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// The segment of the last evaluation: a control loop asks for increasing times, so the next
    /// one is almost always this segment or the next (O(1)); otherwise a binary search. Relaxed
    /// atomic: a hint only, shared without a lock.
    hint: AtomicUsize,
}

impl Clone for Trajectory {
    fn clone(&self) -> Self {
        Trajectory {
            duration: self.duration,
            n: self.n,
            breaks: self.breaks.clone(),
            coef: self.coef.clone(),
            lower: self.lower.clone(),
            upper: self.upper.clone(),
            hint: AtomicUsize::new(self.hint.load(Ordering::Relaxed)),
        }
    }
}

impl PartialEq for Trajectory {
    /// The same curve (the evaluation hint does not count).
    fn eq(&self, other: &Self) -> bool {
        self.duration == other.duration
            && self.n == other.n
            && self.breaks == other.breaks
            && self.coef == other.coef
            && self.lower == other.lower
            && self.upper == other.upper
    }
}

impl Trajectory {
    /// From per-joint knots `(normalised time, angle)` (times strictly increasing from 0 to 1),
    /// and optional per-joint limits `(lower, upper)`.
    pub fn from_knots(
        knots: &[Vec<[f64; 2]>],
        interpolation: Interpolation,
        duration: f64,
        limits: &[Option<(f64, f64)>],
    ) -> Result<Trajectory, TrajectoryError> {
        if !(duration.is_finite() && duration > 0.0) {
            return Err(TrajectoryError::Duration(duration));
        }
        let n = knots.len();
        if n == 0 {
            return Err(TrajectoryError::NoJoints);
        }
        let mut per_joint = Vec::with_capacity(n);
        for (joint, k) in knots.iter().enumerate() {
            let bad = |rule| TrajectoryError::Knots { joint, rule };
            if k.len() < 2 {
                return Err(bad("needs at least two knots"));
            }
            if k.iter().any(|p| !(p[0].is_finite() && p[1].is_finite())) {
                return Err(bad("knots must be finite"));
            }
            if k.windows(2).any(|w| w[1][0] <= w[0][0]) {
                return Err(bad("knot times must strictly increase"));
            }
            if k[0][0] != 0.0 || k[k.len() - 1][0] != 1.0 {
                return Err(bad("knot times must run from 0 to 1"));
            }
            let x: Vec<f64> = k.iter().map(|p| p[0]).collect();
            let y: Vec<f64> = k.iter().map(|p| p[1]).collect();
            let seg = hermite(&x, &y, &slopes(interpolation, &x, &y));
            per_joint.push((x, seg));
        }
        let mut breaks: Vec<f64> = per_joint
            .iter()
            .flat_map(|(x, _)| x.iter().copied())
            .collect();
        breaks.sort_by(f64::total_cmp);
        breaks.dedup();
        let mut coef = Vec::with_capacity((breaks.len() - 1) * n);
        for &start in &breaks[..breaks.len() - 1] {
            for (x, seg) in &per_joint {
                // The joint's segment that contains the merged segment beginning at `start`.
                let k = x[1..x.len() - 1].partition_point(|&b| b <= start);
                coef.push(shift(&seg[k], start - x[k]));
            }
        }
        let (lower, upper) = limits
            .iter()
            .chain(std::iter::repeat(&None))
            .take(n)
            .map(|l| l.unwrap_or((f64::NEG_INFINITY, f64::INFINITY)))
            .unzip();
        Ok(Trajectory {
            duration,
            n,
            breaks,
            coef,
            lower,
            upper,
            hint: AtomicUsize::new(0),
        })
    }

    /// The trajectory of a skill, over its own duration or `duration` (speed scaling), clamped
    /// to the limits written in the skill.
    pub fn from_skill(skill: &Skill, duration: Option<f64>) -> Result<Trajectory, TrajectoryError> {
        let limits: Vec<Option<(f64, f64)>> =
            skill.joint.iter().map(|j| j.lower.zip(j.upper)).collect();
        Trajectory::from_skill_within(skill, duration, &limits)
    }

    /// The trajectory of a skill clamped to `limits` (per joint; missing ones: no clamp) instead
    /// of the limits written in the skill: a robot's own.
    pub fn from_skill_within(
        skill: &Skill,
        duration: Option<f64>,
        limits: &[Option<(f64, f64)>],
    ) -> Result<Trajectory, TrajectoryError> {
        let knots: Vec<Vec<[f64; 2]>> = skill.joint.iter().map(|j| j.knots.clone()).collect();
        Trajectory::from_knots(
            &knots,
            skill.interpolation,
            duration.unwrap_or(skill.duration),
            limits,
        )
    }

    /// The exact extremes of joint `joint`'s curve before any clamp: each cubic piece is
    /// examined at its ends and where the derivative of its angle or of its velocity is zero.
    /// `joint` must be below [`Trajectory::n_joints`].
    pub fn extremes(&self, joint: usize) -> Extremes {
        let inv = 1.0 / self.duration;
        let first = self.coef[joint][0];
        let start = Extreme {
            time: 0.0,
            value: first,
        };
        let mut out = Extremes {
            lowest: start,
            highest: start,
            fastest: Extreme {
                time: 0.0,
                value: self.coef[joint][1] * inv,
            },
        };
        for s in 0..self.breaks.len() - 1 {
            let c = &self.coef[s * self.n + joint];
            let len = self.breaks[s + 1] - self.breaks[s];
            // q'(d) = a d^2 + b d + c1 and q''(d) = 2 a d + b.
            let (a, b) = (3.0 * c[3], 2.0 * c[2]);
            let mut candidates = [0.0, len, f64::NAN, f64::NAN, f64::NAN];
            if a != 0.0 {
                let disc = b * b - 4.0 * a * c[1];
                if disc >= 0.0 {
                    candidates[2] = (-b + disc.sqrt()) / (2.0 * a);
                    candidates[3] = (-b - disc.sqrt()) / (2.0 * a);
                }
                candidates[4] = -b / (2.0 * a);
            } else if b != 0.0 {
                candidates[2] = -c[1] / b;
            }
            for d in candidates {
                if !(0.0..=len).contains(&d) {
                    continue;
                }
                let time = (self.breaks[s] + d) * self.duration;
                let angle = ((c[3] * d + c[2]) * d + c[1]) * d + c[0];
                let speed = ((a * d + b) * d + c[1]) * inv;
                if angle < out.lowest.value {
                    out.lowest = Extreme { time, value: angle };
                }
                if angle > out.highest.value {
                    out.highest = Extreme { time, value: angle };
                }
                if speed.abs() > out.fastest.value.abs() {
                    out.fastest = Extreme { time, value: speed };
                }
            }
        }
        out
    }

    /// Duration (s).
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// The whole sampling intervals of 1/`rate` s (Hz) the duration holds (a float: it may be
    /// too many to sample).
    pub fn sample_steps(&self, rate: f64) -> f64 {
        (self.duration * rate + 1e-9).floor()
    }

    /// The times `exoteach generate` samples at `rate` (Hz): every 1/rate s from 0, and the
    /// duration last. `rate` must be finite and > 0 and [`Trajectory::sample_steps`] small
    /// enough to hold in memory (`generate` checks both); a NaN rate gives the two ends.
    pub fn sample_times(&self, rate: f64) -> Vec<f64> {
        let steps = self.sample_steps(rate) as u64;
        let mut times: Vec<f64> = (0..=steps).map(|k| k as f64 / rate).collect();
        if times.last().is_some_and(|&t| t < self.duration - 1e-9) {
            times.push(self.duration);
        }
        times
    }

    /// Number of joints.
    pub fn n_joints(&self) -> usize {
        self.n
    }

    /// Number of merged segments (pieces of the shared time axis).
    pub fn n_segments(&self) -> usize {
        self.breaks.len() - 1
    }

    /// The merged segment that holds normalised time `u` in [0, 1].
    fn segment(&self, u: f64) -> usize {
        let last = self.breaks.len() - 1;
        let inside =
            |s: usize| s < last && self.breaks[s] <= u && (u < self.breaks[s + 1] || s + 1 == last);
        let hint = self.hint.load(Ordering::Relaxed);
        let s = if inside(hint) {
            hint
        } else if inside(hint + 1) {
            hint + 1
        } else {
            self.breaks[1..last].partition_point(|&b| b <= u)
        };
        self.hint.store(s, Ordering::Relaxed);
        s
    }

    /// Writes q*(t), dq*/dt, d2q*/dt2 of every joint (as many as the shortest slice holds); `t` is
    /// clamped to [0, duration], a non-finite `t` reads as 0, and where a limit clamps the angle,
    /// velocity and acceleration are 0. Allocation-free.
    pub fn evaluate(&self, t: f64, q: &mut [f64], dq: &mut [f64], ddq: &mut [f64]) {
        let u = if t.is_finite() {
            (t / self.duration).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let s = self.segment(u);
        let d = u - self.breaks[s];
        let inv = 1.0 / self.duration;
        let row = &self.coef[s * self.n..(s + 1) * self.n];
        let outputs = q.iter_mut().zip(dq.iter_mut()).zip(ddq.iter_mut());
        for (i, ((q, dq), ddq)) in outputs.enumerate().take(self.n) {
            let c = &row[i];
            let value = ((c[3] * d + c[2]) * d + c[1]) * d + c[0];
            let clamped = value.clamp(self.lower[i], self.upper[i]);
            if clamped == value {
                *q = value;
                *dq = ((3.0 * c[3] * d + 2.0 * c[2]) * d + c[1]) * inv;
                *ddq = (6.0 * c[3] * d + 2.0 * c[2]) * inv * inv;
            } else {
                *q = clamped;
                *dq = 0.0;
                *ddq = 0.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merged_axis_reproduces_each_joints_own_curve_and_scales_with_duration() {
        let a = vec![[0.0, 0.0], [0.3, 1.0], [0.7, 0.2], [1.0, 0.5]];
        let b = vec![[0.0, 1.0], [0.5, -1.0], [1.0, 0.0]];
        let both = Trajectory::from_knots(&[a.clone(), b.clone()], Interpolation::Pchip, 2.0, &[])
            .unwrap();
        assert_eq!(both.n_segments(), 4);
        let ta = Trajectory::from_knots(&[a], Interpolation::Pchip, 2.0, &[]).unwrap();
        let tb = Trajectory::from_knots(&[b], Interpolation::Pchip, 4.0, &[]).unwrap();
        let (mut q, mut dq, mut ddq) = ([0.0; 2], [0.0; 2], [0.0; 2]);
        let (mut q1, mut dq1, mut ddq1) = ([0.0; 1], [0.0; 1], [0.0; 1]);
        for l in 0..=200 {
            let t = 2.0 * l as f64 / 200.0;
            both.evaluate(t, &mut q, &mut dq, &mut ddq);
            ta.evaluate(t, &mut q1, &mut dq1, &mut ddq1);
            assert!((q[0] - q1[0]).abs() < 1e-12 && (dq[0] - dq1[0]).abs() < 1e-10);
            assert!((ddq[0] - ddq1[0]).abs() < 1e-8);
            // Twice the duration: same angle at twice the time, half the velocity, a quarter of
            // the acceleration.
            tb.evaluate(2.0 * t, &mut q1, &mut dq1, &mut ddq1);
            assert!((q[1] - q1[0]).abs() < 1e-12);
            assert!((dq[1] - 2.0 * dq1[0]).abs() < 1e-10);
            assert!((ddq[1] - 4.0 * ddq1[0]).abs() < 1e-8);
        }
        both.evaluate(-1.0, &mut q, &mut dq, &mut ddq);
        assert_eq!((q, dq), ([0.0, 1.0], [0.0, 0.0]));
        both.evaluate(9.0, &mut q, &mut dq, &mut ddq);
        assert_eq!((q, dq), ([0.5, 0.0], [0.0, 0.0]));
    }

    #[test]
    fn hint_never_changes_the_result() {
        let k = vec![
            [0.0, 0.0],
            [0.1, 1.0],
            [0.2, 0.5],
            [0.5, 2.0],
            [0.9, -1.0],
            [1.0, 0.0],
        ];
        let a = Trajectory::from_knots(std::slice::from_ref(&k), Interpolation::Pchip, 3.0, &[])
            .unwrap();
        let (mut q, mut dq, mut ddq) = ([0.0], [0.0], [0.0]);
        let (mut q2, mut dq2, mut ddq2) = ([0.0], [0.0], [0.0]);
        // Forward, backward, jumps and exact breakpoints, each against a fresh trajectory.
        let times = [
            0.0, 0.3, 0.31, 0.6, 1.5, 2.7, 3.0, 0.0, 2.9, 0.3, 1.5, 1.5, -1.0, 4.0, 0.6,
        ];
        for &t in &times {
            a.evaluate(t, &mut q, &mut dq, &mut ddq);
            let fresh = a.clone();
            fresh.hint.store(0, Ordering::Relaxed);
            fresh.evaluate(t, &mut q2, &mut dq2, &mut ddq2);
            assert_eq!((q, dq, ddq), (q2, dq2, ddq2), "t = {t}");
        }
    }

    #[test]
    fn extremes_are_those_of_a_dense_sampling_of_the_unclamped_curve() {
        let k = vec![[0.0, 0.0], [0.2, 1.0], [0.25, 1.0], [0.6, -0.4], [1.0, 0.3]];
        for kind in [Interpolation::ClampedSpline, Interpolation::Pchip] {
            let t = Trajectory::from_knots(std::slice::from_ref(&k), kind, 2.0, &[]).unwrap();
            let e = t.extremes(0);
            let (mut q, mut dq, mut ddq) = ([0.0], [0.0], [0.0]);
            let (mut low, mut high, mut fast) = (f64::INFINITY, f64::NEG_INFINITY, 0.0_f64);
            for l in 0..=200_000 {
                t.evaluate(2.0 * l as f64 / 200_000.0, &mut q, &mut dq, &mut ddq);
                low = low.min(q[0]);
                high = high.max(q[0]);
                fast = fast.max(dq[0].abs());
            }
            // The exact extremes bound the samples and are within a sampling step of them.
            assert!(
                e.lowest.value <= low && low - e.lowest.value < 1e-6,
                "{kind:?} {e:?}"
            );
            assert!(e.highest.value >= high && e.highest.value - high < 1e-6);
            assert!(e.fastest.value.abs() >= fast && e.fastest.value.abs() - fast < 1e-3);
            // Each is the curve's value at its time.
            for x in [e.lowest, e.highest] {
                t.evaluate(x.time, &mut q, &mut dq, &mut ddq);
                assert!((q[0] - x.value).abs() < 1e-12);
            }
            t.evaluate(e.fastest.time, &mut q, &mut dq, &mut ddq);
            assert!((dq[0] - e.fastest.value).abs() < 1e-9);
        }
        // The clamped spline overshoots 1.0 near the flat top.
        let t = Trajectory::from_knots(&[k], Interpolation::ClampedSpline, 2.0, &[]).unwrap();
        assert!(t.extremes(0).highest.value > 1.0);
    }

    #[test]
    fn clamped_to_limits() {
        // The clamped spline overshoots 1.0 between these knots; the limit holds it.
        let k = vec![[0.0, 0.0], [0.2, 1.0], [0.25, 1.0], [1.0, 0.0]];
        let t = Trajectory::from_knots(
            &[k],
            Interpolation::ClampedSpline,
            1.0,
            &[Some((-0.1, 1.0))],
        )
        .unwrap();
        let (mut q, mut dq, mut ddq) = ([0.0], [0.0], [0.0]);
        let mut hit = false;
        for l in 0..=1000 {
            t.evaluate(l as f64 / 1000.0, &mut q, &mut dq, &mut ddq);
            assert!(q[0] <= 1.0 && q[0] >= -0.1);
            hit |= q[0] == 1.0 && dq[0] == 0.0;
        }
        assert!(hit);
    }

    #[test]
    fn bad_knots_and_duration_refused() {
        let good = vec![[0.0, 0.0], [1.0, 1.0]];
        let e = Trajectory::from_knots(std::slice::from_ref(&good), Interpolation::Pchip, 0.0, &[]);
        assert_eq!(e.unwrap_err(), TrajectoryError::Duration(0.0));
        let e = Trajectory::from_knots(
            &[good, vec![[0.0, 0.0], [0.0, 1.0], [1.0, 1.0]]],
            Interpolation::Pchip,
            1.0,
            &[],
        );
        assert!(matches!(e, Err(TrajectoryError::Knots { joint: 1, .. })));
    }
}

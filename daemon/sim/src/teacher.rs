//! The simulated human teacher: where the hand wants the arm to be (a [`Guide`]) and the torque
//! it applies to get it there (an [`Impedance`]: a saturated spring and damper, tau_h =
//! K (q_h(t) - q) + D (dq_h(t) - dq)). The daemon records the arm's motion, not the intention.

use shared_types::MAX_JOINTS;

use super::human::Performance;
use super::task::Task;
use exoteach_control::minjerk::min_jerk;

/// The natural frequency of the hand on a joint of [`Impedance::scaled`], Hz.
pub const HAND_HZ: f64 = 2.0;
/// The hand's largest torque on a joint of [`Impedance::scaled`], as a fraction of its effort limit.
pub const HAND_EFFORT_FRACTION: f64 = 0.6;

/// The impedance of the human's hand at each joint, saturated.
#[derive(Debug, Clone, PartialEq)]
pub struct Impedance {
    /// Stiffness K, N m / rad.
    pub stiffness: Vec<f64>,
    /// Damping D, N m s / rad.
    pub damping: Vec<f64>,
    /// Largest torque magnitude, N m.
    pub limit: Vec<f64>,
}

impl Impedance {
    /// Gains of a human arm for the robot of `task`, below the URDF effort limits (the sources
    /// of the figures: docs/decisions.md, "Simulation and clients").
    pub fn for_robot(robot: &str) -> Self {
        match robot {
            "planar2" => Impedance {
                stiffness: vec![120.0, 30.0],
                damping: vec![12.0, 1.5],
                limit: vec![40.0, 10.0],
            },
            _ => Impedance {
                stiffness: vec![80.0, 80.0, 30.0, 40.0],
                damping: vec![8.0, 8.0, 1.5, 3.0],
                limit: vec![25.0, 25.0, 8.0, 12.0],
            },
        }
    }

    /// The hand on any robot: each joint a critically damped spring of [`HAND_HZ`] on its inertia
    /// `mass` (the mass matrix's diagonal), saturated at [`HAND_EFFORT_FRACTION`] of `effort`. On
    /// exo4's shoulder (0.55 kg m^2) this gives 87 N m/rad and 14 N m s/rad (`for_robot`: 80, 8).
    pub fn scaled(mass: &[f64], effort: &[f64]) -> Self {
        let w = std::f64::consts::TAU * HAND_HZ;
        Impedance {
            stiffness: mass.iter().map(|m| m * w * w).collect(),
            damping: mass.iter().map(|m| 2.0 * m * w).collect(),
            limit: effort.iter().map(|e| HAND_EFFORT_FRACTION * e).collect(),
        }
    }

    /// Writes the hand's torque into `tau` (one value per joint of `q`).
    pub fn torque(&self, q_h: &[f64], dq_h: &[f64], q: &[f64], dq: &[f64], tau: &mut [f64]) {
        for j in 0..tau.len() {
            let raw = self.stiffness[j] * (q_h[j] - q[j]) + self.damping[j] * (dq_h[j] - dq[j]);
            // NaN (a corrupt state) gives zero: a hand never pushes on garbage.
            tau[j] = if raw.is_finite() {
                raw.clamp(-self.limit[j], self.limit[j])
            } else {
                0.0
            };
        }
    }
}

/// The intended posture over one demonstration: rest, the task's path under the performance's
/// timing, rest; with tremor throughout.
#[derive(Debug, Clone)]
pub struct Guide<'a> {
    task: &'a Task,
    performance: &'a Performance,
}

impl<'a> Guide<'a> {
    /// The guide of `task` performed as `performance`.
    pub fn new(task: &'a Task, performance: &'a Performance) -> Self {
        Guide { task, performance }
    }

    /// Total duration of the demonstration, seconds.
    pub fn duration(&self) -> f64 {
        self.performance.duration()
    }

    /// The intended posture and velocity at time `t` since the demonstration started.
    pub fn reference(&self, t: f64, q: &mut [f64], dq: &mut [f64]) {
        let (s, ds_dt) = self.performance.phase(t);
        self.task.eval(s, q, dq);
        for v in dq.iter_mut() {
            *v *= ds_dt;
        }
        self.performance.tremor.add(t, q, dq);
    }
}

/// Moving the arm back to the start between demonstrations (not recorded): a minimum-jerk
/// segment in joint space from where the arm is to where the next demonstration starts.
#[derive(Debug, Clone, PartialEq)]
pub struct Reposition {
    from: [f64; MAX_JOINTS],
    to: [f64; MAX_JOINTS],
    count: usize,
    /// Duration, seconds.
    pub duration: f64,
}

impl Reposition {
    /// A segment from `from` to `to`, lasting long enough to stay at a comfortable joint speed
    /// (at most `speed` rad/s at the peak of the minimum-jerk profile, and at least 0.5 s).
    pub fn new(from: &[f64], to: &[f64], speed: f64) -> Self {
        let count = from.len().min(to.len()).min(MAX_JOINTS);
        let mut segment = Reposition {
            from: [0.0; MAX_JOINTS],
            to: [0.0; MAX_JOINTS],
            count,
            duration: 0.5,
        };
        segment.from[..count].copy_from_slice(&from[..count]);
        segment.to[..count].copy_from_slice(&to[..count]);
        let distance = (0..count)
            .map(|j| (to[j] - from[j]).abs())
            .fold(0.0, f64::max);
        // Peak speed of a minimum-jerk segment: 1.875 * distance / duration.
        segment.duration = segment.duration.max(1.875 * distance / speed);
        segment
    }

    /// The posture and velocity at time `t` since the segment started (held at the end).
    pub fn reference(&self, t: f64, q: &mut [f64], dq: &mut [f64]) {
        let profile = min_jerk(t / self.duration);
        let (p, dp) = (profile.position, profile.velocity);
        for j in 0..self.count {
            let delta = self.to[j] - self.from[j];
            q[j] = self.from[j] + p * delta;
            dq[j] = dp * delta / self.duration;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::human::Variation;
    use crate::prng::Rng;
    use crate::task::TaskKind;

    #[test]
    fn the_impedance_is_a_saturated_spring_and_damper() {
        let imp = Impedance::for_robot("exo4");
        let mut tau = [0.0; 4];
        let q_h = [0.1, 0.0, 0.0, 2.0];
        let dq_h = [0.0, 1.0, 0.0, 0.0];
        let q = [0.0, 0.0, 0.0, 0.0];
        let dq = [0.0, 0.0, 0.5, f64::NAN];
        imp.torque(&q_h, &dq_h, &q, &dq, &mut tau);
        assert!((tau[0] - 80.0 * 0.1).abs() < 1e-12); // spring
        assert!((tau[1] - 8.0 * 1.0).abs() < 1e-12); // damper on the velocity error
        assert!((tau[2] + 1.5 * 0.5).abs() < 1e-12);
        assert_eq!(tau[3], 0.0); // NaN in, nothing out
        let q_h = [10.0, -10.0, 10.0, -10.0];
        imp.torque(&q_h, &[0.0; 4], &q, &[0.0; 4], &mut tau);
        assert_eq!(tau, [25.0, -25.0, 8.0, -12.0]); // saturated at the hand's limits
    }

    #[test]
    fn the_guide_rests_moves_and_rests() {
        let task = Task::new(TaskKind::Reach);
        let mut rng = Rng::new(1);
        let performance = Performance::draw(&mut rng, &Variation::default(), task.nominal, 4);
        let guide = Guide::new(&task, &performance);
        let (mut q, mut dq) = ([0.0; 4], [0.0; 4]);
        let start = task.start();
        let amplitude = performance.tremor.amplitude;
        guide.reference(0.5 * performance.rest_start, &mut q, &mut dq);
        for j in 0..4 {
            // At rest: the start posture, up to the tremor.
            assert!((q[j] - start[j]).abs() <= amplitude + 1e-15);
        }
        guide.reference(
            performance.rest_start + 0.5 * performance.motion,
            &mut q,
            &mut dq,
        );
        assert!((q[0] - start[0]).abs() > 0.3);
        // The velocity is the derivative of the posture (tremor included).
        let t = performance.rest_start + 0.3 * performance.motion;
        let h = 1e-6;
        let (mut a, mut b, mut scratch) = ([0.0; 4], [0.0; 4], [0.0; 4]);
        guide.reference(t - h, &mut a, &mut scratch);
        guide.reference(t + h, &mut b, &mut scratch);
        guide.reference(t, &mut q, &mut dq);
        for j in 0..4 {
            let fd = (b[j] - a[j]) / (2.0 * h);
            assert!((fd - dq[j]).abs() < 1e-3 * (1.0 + dq[j].abs()), "joint {j}");
        }
    }

    #[test]
    fn reposition_goes_from_here_to_there_at_a_comfortable_speed() {
        let segment = Reposition::new(&[0.0, 1.0], &[1.0, 1.0], 1.0);
        assert!((segment.duration - 1.875).abs() < 1e-12);
        let (mut q, mut dq) = ([0.0; 2], [0.0; 2]);
        segment.reference(0.0, &mut q, &mut dq);
        assert_eq!(q, [0.0, 1.0]);
        segment.reference(0.5 * segment.duration, &mut q, &mut dq);
        assert!((dq[0] - 1.0).abs() < 1e-12 && dq[1] == 0.0);
        segment.reference(10.0, &mut q, &mut dq);
        assert_eq!((q, dq), ([1.0, 1.0], [0.0, 0.0]));
    }
}

//! Human-like demonstration sets: minimum-jerk segments through joint-space via-points, with a
//! random time warp, pace 0.6x-1.6x, hesitations, drifting rests, white noise and wander, scattered
//! postures, any rate; the motion as meant, and the peak accelerations the tests bound.

use exoteach_learn::demo::Demo;
use exoteach_learn::trajectory::Trajectory;

use super::{Noise, evaluate_at};

/// A motion: joints, limits, via-points (postures, rad) and nominal segment durations (s).
#[derive(Clone, Debug)]
pub struct Motion {
    /// Joint names.
    pub joints: Vec<String>,
    /// Joint limits (rad), per joint.
    pub limits: Vec<(f64, f64)>,
    /// Postures the hand passes through, stopping at each: first is the start rest, last the end rest.
    pub via: Vec<Vec<f64>>,
    /// Nominal duration of each segment (s): `via.len() - 1` of them.
    pub segments: Vec<f64>,
}

/// The exo4's reach-and-drink within the limits of config/robots/exo4.urdf: from the arm hanging
/// to a cup in front, to the mouth, back to the table, back to rest. Shoulder rotation barely moves
/// (1 mrad, the amplitude of the noise).
pub fn exo4_drink() -> Motion {
    Motion {
        joints: [
            "shoulder_flexion",
            "shoulder_abduction",
            "shoulder_rotation",
            "elbow_flexion",
        ]
        .map(String::from)
        .to_vec(),
        limits: vec![(-0.5, 2.6), (-0.3, 2.0), (-1.2, 1.2), (0.0, 2.4)],
        via: vec![
            vec![0.05, 0.10, 0.200, 0.15],
            vec![0.75, 0.25, 0.201, 0.55],
            vec![0.55, 0.35, 0.199, 1.95],
            vec![0.75, 0.25, 0.2005, 0.55],
            vec![0.05, 0.10, 0.200, 0.15],
        ],
        segments: vec![1.2, 1.0, 1.0, 1.2],
    }
}

/// A two-link planar arm's reach, over an obstacle and back (config/robots/planar2.urdf names).
pub fn planar2_reach() -> Motion {
    Motion {
        joints: ["shoulder", "elbow"].map(String::from).to_vec(),
        limits: vec![(-3.1, 3.1), (-2.6, 2.6)],
        via: vec![
            vec![0.2, 0.6],
            vec![0.9, 0.9],
            vec![1.1, 0.3],
            vec![0.2, 0.6],
        ],
        segments: vec![0.9, 0.8, 1.2],
    }
}

/// Sensor and variability settings of a demonstration set.
#[derive(Clone, Copy, Debug)]
pub struct Human {
    /// Demonstrations.
    pub demos: usize,
    /// Sampling rate (Hz).
    pub rate: f64,
    /// White noise (rad, standard deviation).
    pub white: f64,
    /// Low-frequency wander (rad, amplitude of a sum of slow sinusoids).
    pub wander: f64,
    /// Standard deviation (rad) of the start and end postures and via-points between demonstrations.
    pub posture: f64,
    /// Seed.
    pub seed: u64,
}

fn minjerk(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)
}

/// One demonstration set of `motion`.
pub fn demos(motion: &Motion, h: &Human) -> Vec<Demo> {
    (0..h.demos).map(|r| demo(motion, h, r)).collect()
}

/// Demonstration `r` of a set.
pub fn demo(motion: &Motion, h: &Human, r: usize) -> Demo {
    demo_of(motion, h, r, false)
}

/// Demonstration `r` of a set, or (`clean`) its motion alone: no white noise, wander or drift.
fn demo_of(motion: &Motion, h: &Human, r: usize, clean: bool) -> Demo {
    let mut rng = Noise::new(h.seed * 1000 + r as u64 + 1);
    let uni =
        |lo: f64, hi: f64, rng: &mut Noise| lo + (hi - lo) * (rng.gauss(1.0).tanh() * 0.5 + 0.5);
    let n = motion.joints.len();
    // This demonstration's via-points: every posture moved a little (the person is not a robot),
    // the barely moving joint included.
    let via: Vec<Vec<f64>> = motion
        .via
        .iter()
        .map(|p| {
            p.iter()
                .enumerate()
                .map(|(i, &x)| {
                    let (lo, hi) = motion.limits[i];
                    (x + rng.gauss(h.posture)).clamp(lo + 0.01, hi - 0.01)
                })
                .collect()
        })
        .collect();
    let pace = uni(0.6, 1.6, &mut rng);
    let durations: Vec<f64> = motion
        .segments
        .iter()
        .map(|&d| d / pace * uni(0.85, 1.15, &mut rng))
        .collect();
    // Hesitations: a hold of 0.1-0.5 s at some via-points, and a slow-down inside one segment.
    let holds: Vec<f64> = (0..via.len())
        .map(|k| {
            if k == 0 || k + 1 == via.len() || rng.gauss(1.0) < 0.3 {
                0.0
            } else {
                uni(0.1, 0.5, &mut rng)
            }
        })
        .collect();
    // A smooth monotone warp of each segment's phase: x + a sin(2 pi x) / (2 pi), |a| < 0.6.
    let warps: Vec<f64> = durations.iter().map(|_| uni(-0.6, 0.6, &mut rng)).collect();
    let rest = (uni(0.3, 1.5, &mut rng), uni(0.3, 1.5, &mut rng));
    let drift: Vec<[f64; 2]> = (0..n).map(|_| [rng.gauss(2e-3), rng.gauss(2e-3)]).collect();
    let wander: Vec<[f64; 6]> = (0..n)
        .map(|_| {
            let mut w = [0.0; 6];
            for k in 0..3 {
                w[2 * k] = uni(0.05, 0.5, &mut rng); // Hz
                w[2 * k + 1] = uni(0.0, 6.3, &mut rng); // phase
            }
            w
        })
        .collect();

    let motion_time: f64 = durations.iter().sum::<f64>() + holds.iter().sum::<f64>();
    let total = rest.0 + motion_time + rest.1;
    let samples = (total * h.rate).round() as usize + 1;
    let t0 = uni(0.0, 5.0, &mut rng); // the recording does not start at 0
    let mut t = Vec::with_capacity(samples);
    let mut q = vec![Vec::with_capacity(samples); n];
    let mut noise = Noise::new(h.seed * 7919 + r as u64);
    for l in 0..samples {
        let time = l as f64 / h.rate;
        // The posture at this time, without noise.
        let mut x = time - rest.0;
        let mut posture = via[0].clone();
        let mut resting = None;
        if x < 0.0 {
            resting = Some((0, -x / rest.0));
        } else {
            let mut k = 0;
            loop {
                if k == durations.len() {
                    resting = Some((1, (x / rest.1).min(1.0)));
                    posture.clone_from(&via[k]);
                    break;
                }
                if x < holds[k] {
                    posture.clone_from(&via[k]);
                    break;
                }
                x -= holds[k];
                if x < durations[k] {
                    let u = x / durations[k];
                    let a = warps[k];
                    let u = u + a * (2.0 * std::f64::consts::PI * u).sin()
                        / (2.0 * std::f64::consts::PI);
                    let s = minjerk(u);
                    for i in 0..n {
                        posture[i] = via[k][i] + s * (via[k + 1][i] - via[k][i]);
                    }
                    break;
                }
                x -= durations[k];
                k += 1;
            }
        }
        t.push(t0 + time);
        for i in 0..n {
            let mut v = posture[i];
            // Slow drift during the rests: away from the posture as the rest goes on (the arm sags).
            if clean {
                q[i].push(v);
                continue;
            }
            if let Some((end, phase)) = resting {
                v += drift[i][end] * phase;
            }
            let w = &wander[i];
            for k in 0..3 {
                v += h.wander / 3.0
                    * (2.0 * std::f64::consts::PI * w[2 * k] * time + w[2 * k + 1]).sin();
            }
            v += noise.gauss(h.white);
            q[i].push(v);
        }
    }
    Demo::new(format!("demo{r}"), motion.joints.clone(), t, q).expect("valid demo")
}

/// The peak |q''| (rad/s^2, over the joints and the motion) of demonstration `r` without its noise,
/// wander and rest drift: sampled at 2 kHz and differentiated twice (central differences; the
/// motion is C2, so the error is O(dt^2)).
pub fn true_peak_acceleration(motion: &Motion, h: &Human, r: usize) -> f64 {
    let clean = Human { rate: 2000.0, ..*h };
    let d = demo_of(motion, &clean, r, true);
    let dt = 1.0 / clean.rate;
    (0..d.joints().len())
        .flat_map(|i| {
            d.q(i)
                .windows(3)
                .map(|w| ((w[2] - 2.0 * w[1] + w[0]) / (dt * dt)).abs())
                .collect::<Vec<_>>()
        })
        .fold(0.0, f64::max)
}

/// The peak |d2q*/dt2| (rad/s^2, over the joints) of a trajectory, at `k + 1` evenly spaced times.
pub fn peak_acceleration(traj: &Trajectory, k: usize) -> f64 {
    evaluate_at(traj, k, |_, ddq| {
        ddq.iter().fold(0.0f64, |m, a| m.max(a.abs()))
    })
    .into_iter()
    .fold(0.0, f64::max)
}

/// The motion as meant: the nominal via-points joined by minimum-jerk segments, `per_segment` points
/// each, without noise, drift or the demonstrations' own postures, holds and pace (which scatter
/// around it with zero mean): the path an estimate of "the motion" should be close to.
pub fn nominal_path(motion: &Motion, per_segment: usize) -> Vec<Vec<f64>> {
    let mut out = vec![motion.via[0].clone()];
    for w in motion.via.windows(2) {
        for k in 1..=per_segment {
            let s = minjerk(k as f64 / per_segment as f64);
            out.push(
                w[0].iter()
                    .zip(&w[1])
                    .map(|(a, b)| a + s * (b - a))
                    .collect(),
            );
        }
    }
    out
}

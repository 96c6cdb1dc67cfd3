//! Shared by the learner's integration tests: a two-link planar arm (l1 = l2 = 0.26 m, like
//! config/robots/planar2.urdf), task-space paths, deterministic demonstrations with time warps,
//! pauses, rests and sensor noise, and path distances.
#![allow(dead_code)]

use exoteach::learn::demo::Demo;
use exoteach::learn::trajectory::Trajectory;

pub mod human;

/// Link lengths (m).
pub const L1: f64 = 0.26;
/// Link lengths (m).
pub const L2: f64 = 0.26;

/// Forward kinematics in the arm's plane: q = 0 hangs straight down.
pub fn fk(q: [f64; 2]) -> [f64; 2] {
    [
        L1 * q[0].sin() + L2 * (q[0] + q[1]).sin(),
        -L1 * q[0].cos() - L2 * (q[0] + q[1]).cos(),
    ]
}

/// Inverse kinematics (elbow q2 > 0), used only to make demonstrations.
pub fn ik(p: [f64; 2]) -> [f64; 2] {
    let (x, z) = (p[0], p[1]);
    let c2 = ((x * x + z * z - L1 * L1 - L2 * L2) / (2.0 * L1 * L2)).clamp(-1.0, 1.0);
    let q2 = c2.acos();
    let q1 = x.atan2(-z) - (L2 * q2.sin()).atan2(L1 + L2 * q2.cos());
    [q1, q2]
}

/// A task-space path p(s), s in [0, 1].
#[derive(Clone, Copy, Debug)]
pub enum Path {
    /// A full circle, centre (0.2, -0.25) m, radius 0.08 m, starting at its leftmost point.
    Circle,
    /// A broken line through four corners; each segment is covered with a minimum-jerk profile
    /// (the hand stops at the corners), so s is the segment index plus the segment's phase.
    BrokenLine,
}

const CORNERS: [[f64; 2]; 4] = [[0.10, -0.30], [0.25, -0.18], [0.32, -0.32], [0.18, -0.38]];

fn minjerk(x: f64) -> f64 {
    x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)
}

impl Path {
    /// The point at path parameter s in [0, 1].
    pub fn point(self, s: f64) -> [f64; 2] {
        let s = s.clamp(0.0, 1.0);
        match self {
            Path::Circle => {
                let a = std::f64::consts::PI + 2.0 * std::f64::consts::PI * minjerk(s);
                [0.2 + 0.08 * a.cos(), -0.25 + 0.08 * a.sin()]
            }
            Path::BrokenLine => {
                let segments = CORNERS.len() - 1;
                let x = s * segments as f64;
                let k = (x.floor() as usize).min(segments - 1);
                let phase = minjerk(x - k as f64);
                let (a, b) = (CORNERS[k], CORNERS[k + 1]);
                [a[0] + (b[0] - a[0]) * phase, a[1] + (b[1] - a[1]) * phase]
            }
        }
    }

    /// A dense polyline of the true path (task space).
    pub fn polyline(self, n: usize) -> Vec<[f64; 2]> {
        (0..=n).map(|l| self.point(l as f64 / n as f64)).collect()
    }
}

/// How one demonstration is timed.
#[derive(Clone, Copy, Debug)]
pub struct Timing {
    /// Motion duration (s), pause excluded.
    pub motion: f64,
    /// Rest before and after (s).
    pub rest: (f64, f64),
    /// Time warp strength in (-1, 1): s = x + w sin(pi x) / pi ... (monotone for |w| < 1).
    pub warp: f64,
    /// A pause: (path parameter, seconds).
    pub pause: Option<(f64, f64)>,
}

impl Timing {
    /// Uniform timing: no warp, no pause, the given rests.
    pub fn uniform(motion: f64) -> Timing {
        Timing {
            motion,
            rest: (0.2, 0.2),
            warp: 0.0,
            pause: None,
        }
    }
}

/// A small deterministic Gaussian noise source (xorshift + Box-Muller).
pub struct Noise(u64);

impl Noise {
    /// Seeded.
    pub fn new(seed: u64) -> Noise {
        Noise(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    /// One N(0, sigma^2) sample.
    pub fn gauss(&mut self, sigma: f64) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        sigma * (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

/// A demonstration of `path` sampled at `rate` Hz with `timing`, joint noise `sigma` (rad).
pub fn demo(path: Path, timing: Timing, rate: f64, sigma: f64, seed: u64, name: &str) -> Demo {
    let (pause_at, pause_len) = timing.pause.unwrap_or((0.0, 0.0));
    let total = timing.rest.0 + timing.motion + pause_len + timing.rest.1;
    let samples = (total * rate).round() as usize + 1;
    let w = timing.warp;
    let warp = |x: f64| x + w * (std::f64::consts::PI * x).sin() / std::f64::consts::PI;
    // The motion's phase at the pause: invert the warp by bisection.
    let pause_phase = {
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if warp(mid) < pause_at {
                lo = mid
            } else {
                hi = mid
            }
        }
        lo
    };
    let mut noise = Noise::new(seed);
    let mut t = Vec::with_capacity(samples);
    let mut q = [Vec::with_capacity(samples), Vec::with_capacity(samples)];
    for l in 0..samples {
        let time = l as f64 / rate;
        let mut x = time - timing.rest.0;
        let pause_start = pause_phase * timing.motion;
        if x > pause_start {
            x = (x - pause_len).max(pause_start);
        }
        let s = warp((x / timing.motion).clamp(0.0, 1.0));
        let qq = ik(path.point(s));
        t.push(time);
        for i in 0..2 {
            q[i].push(qq[i] + noise.gauss(sigma));
        }
    }
    Demo::new(name, vec!["shoulder".into(), "elbow".into()], t, q.to_vec()).expect("valid demo")
}

/// Samples a trajectory at `n + 1` evenly spaced times: joint-space points.
pub fn sample(traj: &Trajectory, n: usize) -> Vec<[f64; 2]> {
    let (mut q, mut dq, mut ddq) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    (0..=n)
        .map(|l| {
            traj.evaluate(
                traj.duration() * l as f64 / n as f64,
                &mut q,
                &mut dq,
                &mut ddq,
            );
            q
        })
        .collect()
}

/// The joint-space points of a demonstration.
pub fn points(demo: &Demo) -> Vec<[f64; 2]> {
    (0..demo.len())
        .map(|l| [demo.q(0)[l], demo.q(1)[l]])
        .collect()
}

fn segment_distance2(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let h = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (ex, ey) = (a[0] + h * dx - p[0], a[1] + h * dy - p[1]);
    ex * ex + ey * ey
}

/// Squared distance from `p` to the polyline `line`.
pub fn distance2_to(p: [f64; 2], line: &[[f64; 2]]) -> f64 {
    line.windows(2)
        .map(|w| segment_distance2(p, w[0], w[1]))
        .fold(f64::INFINITY, f64::min)
}

/// RMS and maximum distance from the points `x` to the polyline `line`.
pub fn path_error(x: &[[f64; 2]], line: &[[f64; 2]]) -> (f64, f64) {
    let d: Vec<f64> = x.iter().map(|&p| distance2_to(p, line)).collect();
    let rms = (d.iter().sum::<f64>() / d.len() as f64).sqrt();
    (rms, d.iter().fold(0.0f64, |m, &v| m.max(v)).sqrt())
}

/// The symmetric path distance: sqrt of the mean of the two directed mean squared closest-point
/// distances between polylines `x` and `y`. Timing-free: it compares paths, not time courses.
pub fn symmetric_path_distance(x: &[[f64; 2]], y: &[[f64; 2]]) -> f64 {
    let directed = |a: &[[f64; 2]], b: &[[f64; 2]]| {
        a.iter().map(|&p| distance2_to(p, b)).sum::<f64>() / a.len() as f64
    };
    (0.5 * (directed(x, y) + directed(y, x))).sqrt()
}

/// Decimates a long polyline to at most about `n` points (for the quadratic distance loops).
pub fn decimate(x: &[[f64; 2]], n: usize) -> Vec<[f64; 2]> {
    let step = (x.len() / n).max(1);
    let mut out: Vec<[f64; 2]> = x.iter().step_by(step).copied().collect();
    if let Some(&last) = x.last() {
        out.push(last);
    }
    out
}

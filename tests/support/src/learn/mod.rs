//! Shared by the learner's integration tests: a two-link planar arm (like config/robots/planar2.urdf),
//! task-space paths, deterministic demonstrations with warps, pauses, rests and noise, the curves
//! and distances the tests compare ([`measure`]) and the committed baseline data ([`committed`]).

use exoteach_learn::demo::Demo;

pub mod committed;
pub mod human;
pub mod measure;

pub use measure::*;

/// Link lengths (m).
pub const L1: f64 = 0.26;
/// Link lengths (m).
pub const L2: f64 = 0.26;

/// Forward kinematics in the arm's plane: q = 0 hangs straight down.
pub fn fk(q: impl AsRef<[f64]>) -> [f64; 2] {
    let q = q.as_ref();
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
    /// A timing: motion duration, rests and warp as in the fields, an optional pause.
    pub const fn new(
        motion: f64,
        rest: (f64, f64),
        warp: f64,
        pause: Option<(f64, f64)>,
    ) -> Timing {
        Timing {
            motion,
            rest,
            warp,
            pause,
        }
    }

    /// Uniform timing: no warp, no pause, the given rests.
    pub const fn uniform(motion: f64) -> Timing {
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

/// Demonstrations of `path`, one per timing, sampled at `rate` Hz with joint noise `sigma` (rad):
/// demonstration `r` is named `demo<r>` and seeded with `seed + r`.
pub fn demos(path: Path, timings: &[Timing], rate: f64, sigma: f64, seed: u64) -> Vec<Demo> {
    timings
        .iter()
        .enumerate()
        .map(|(r, &t)| demo(path, t, rate, sigma, seed + r as u64, &format!("demo{r}")))
        .collect()
}

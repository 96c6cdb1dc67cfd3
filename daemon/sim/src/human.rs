//! How a simulated human performs one demonstration: a [`Performance`] maps time to the phase of
//! the intended path (rest, motion, rest), with an overall pace, a smooth random time warp, one
//! hesitation and a tremor, so that no two demonstrations share their timing but all one path.

use super::prng::Rng;

/// Number of intervals of the phase table of a [`Warp`] (the phase is interpolated linearly).
const WARP_TABLE: usize = 2048;

/// The ranges the variations between demonstrations are drawn from (uniformly unless stated).
#[derive(Debug, Clone, PartialEq)]
pub struct Variation {
    /// Factor on the task's nominal motion duration (overall pace: > 1 is slower).
    pub pace: (f64, f64),
    /// Largest relative amplitude of each of the two harmonics of the speed (0.1 = +-10 %).
    pub speed_change: f64,
    /// How far the speed drops in the hesitation (0.8: to 20 % of the speed around it).
    pub hesitation_depth: (f64, f64),
    /// Length of the hesitation in seconds (the standard deviation of its Gaussian dip).
    pub hesitation_seconds: (f64, f64),
    /// Where in the motion the hesitation happens (fraction of the motion time).
    pub hesitation_at: (f64, f64),
    /// Rest before the motion starts, seconds.
    pub rest_start: (f64, f64),
    /// Rest after the motion ends, seconds.
    pub rest_end: (f64, f64),
    /// Frequency of the tremor, hertz (physiological tremor: 8 to 12 Hz).
    pub tremor_hz: (f64, f64),
    /// Amplitude of the tremor of the intended joint angles, radians.
    pub tremor_rad: f64,
}

impl Default for Variation {
    fn default() -> Self {
        Variation {
            pace: (0.85, 1.2),
            speed_change: 0.06,
            hesitation_depth: (0.5, 0.8),
            hesitation_seconds: (0.06, 0.12),
            hesitation_at: (0.15, 0.85),
            rest_start: (0.3, 1.0),
            rest_end: (0.3, 1.0),
            tremor_hz: (8.0, 12.0),
            tremor_rad: 0.002,
        }
    }
}

/// A strictly increasing map from the normalised motion time u in [0, 1] to the phase s in [0, 1],
/// s(0) = 0, s(1) = 1, with a smooth positive speed ds/du (harmonics times one Gaussian dip).
#[derive(Debug, Clone, PartialEq)]
pub struct Warp {
    /// Relative amplitudes and phases of the speed's harmonics k = 1, 2.
    harmonics: [(f64, f64); 2],
    /// The hesitation: centre (in u), width (in u), depth (fraction of speed lost at the centre).
    hesitation: (f64, f64, f64),
    /// Mean of the unnormalised speed over [0, 1]: s' = speed / mean.
    mean_speed: f64,
    /// s at u = i / WARP_TABLE.
    table: Vec<f64>,
}

impl Warp {
    /// A warp from explicit harmonics `(amplitude, phase)` and hesitation `(centre, width, depth)`.
    /// The speed stays positive (so the warp is strictly increasing) when the amplitudes sum to
    /// less than 1 and the depth is below 1; both are clamped to keep it so.
    pub fn new(harmonics: [(f64, f64); 2], hesitation: (f64, f64, f64)) -> Self {
        let total: f64 = harmonics.iter().map(|h| h.0.abs()).sum();
        let scale = if total > 0.9 { 0.9 / total } else { 1.0 };
        let harmonics = harmonics.map(|(a, p)| (a * scale, p));
        let (centre, width, depth) = hesitation;
        let hesitation = (centre, width.max(1e-6), depth.clamp(0.0, 0.95));
        let mut warp = Warp {
            harmonics,
            hesitation,
            mean_speed: 1.0,
            table: Vec::with_capacity(WARP_TABLE + 1),
        };
        // Cumulative trapezoid integral of the speed, then normalised to end at 1.
        let h = 1.0 / WARP_TABLE as f64;
        let mut s = 0.0;
        let mut previous = warp.raw_speed(0.0);
        warp.table.push(0.0);
        for i in 1..=WARP_TABLE {
            let v = warp.raw_speed(i as f64 * h);
            s += 0.5 * (previous + v) * h;
            previous = v;
            warp.table.push(s);
        }
        for value in &mut warp.table {
            *value /= s;
        }
        warp.mean_speed = s;
        warp
    }

    /// The identity warp (constant speed, no hesitation).
    pub fn identity() -> Self {
        Warp::new([(0.0, 0.0); 2], (0.5, 1.0, 0.0))
    }

    fn raw_speed(&self, u: f64) -> f64 {
        let tau = std::f64::consts::TAU;
        let mut v = 1.0;
        for (k, (a, p)) in self.harmonics.iter().enumerate() {
            v += a * (tau * (k + 1) as f64 * u + p).sin();
        }
        let (centre, width, depth) = self.hesitation;
        let x = (u - centre) / width;
        v * (1.0 - depth * (-0.5 * x * x).exp())
    }

    /// The mean of the speed before normalisation: below 1 when the hesitation costs time.
    pub fn mean_speed(&self) -> f64 {
        self.mean_speed
    }

    /// The phase at normalised motion time `u` (clamped to [0, 1]).
    pub fn phase(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        let x = u * WARP_TABLE as f64;
        let i = (x.floor() as usize).min(WARP_TABLE - 1);
        let f = x - i as f64;
        self.table[i] + f * (self.table[i + 1] - self.table[i])
    }

    /// ds/du at normalised motion time `u` (0 outside [0, 1]).
    pub fn speed(&self, u: f64) -> f64 {
        if !(0.0..=1.0).contains(&u) {
            return 0.0;
        }
        self.raw_speed(u) / self.mean_speed
    }

    /// The phase s and ds/dt `moving` seconds into a motion of `motion` seconds (held at 0
    /// before it and at 1 after it).
    pub fn at(&self, moving: f64, motion: f64) -> (f64, f64) {
        let u = moving / motion;
        if u <= 0.0 {
            (0.0, 0.0)
        } else if u >= 1.0 {
            (1.0, 0.0)
        } else {
            (self.phase(u), self.speed(u) / motion)
        }
    }

    /// The hesitation: centre and width (normalised motion time) and depth (fraction of speed
    /// lost at the centre).
    pub fn hesitation(&self) -> (f64, f64, f64) {
        self.hesitation
    }
}

/// One hesitation of a motion: where, how long and how deep its dip in speed is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hesitation {
    /// Centre, as a fraction of the motion time.
    pub at: f64,
    /// Length, seconds (the standard deviation of the Gaussian dip).
    pub seconds: f64,
    /// Fraction of the speed lost at the centre.
    pub depth: f64,
}

impl Hesitation {
    /// Draws a hesitation (depth, length, then centre).
    pub fn draw(rng: &mut Rng, variation: &Variation) -> Self {
        let draw = |rng: &mut Rng, (low, high): (f64, f64)| rng.range(low, high);
        let depth = draw(rng, variation.hesitation_depth);
        let seconds = draw(rng, variation.hesitation_seconds);
        let at = draw(rng, variation.hesitation_at);
        Hesitation { at, seconds, depth }
    }

    /// The `(centre, width, depth)` of [`Warp::new`] for a motion paced at `paced` seconds.
    pub fn in_motion_of(&self, paced: f64) -> (f64, f64, f64) {
        (self.at, self.seconds / paced, self.depth)
    }
}

/// A small tremor of the intended posture: one sinusoid per joint at a common frequency.
#[derive(Debug, Clone, PartialEq)]
pub struct Tremor {
    /// Frequency, hertz.
    pub hz: f64,
    /// Amplitude, radians.
    pub amplitude: f64,
    /// Phase per joint, radians.
    pub phases: Vec<f64>,
}

impl Tremor {
    /// Draws a tremor for `joints` joints (frequency, then one phase per joint).
    pub fn draw(rng: &mut Rng, variation: &Variation, joints: usize) -> Self {
        Tremor {
            hz: rng.range(variation.tremor_hz.0, variation.tremor_hz.1),
            amplitude: variation.tremor_rad,
            phases: (0..joints)
                .map(|_| rng.range(0.0, std::f64::consts::TAU))
                .collect(),
        }
    }

    /// Adds the tremor at time `t` to the intended angles and velocities.
    pub fn add(&self, t: f64, q: &mut [f64], dq: &mut [f64]) {
        let w = std::f64::consts::TAU * self.hz;
        for ((q, dq), phase) in q.iter_mut().zip(dq.iter_mut()).zip(&self.phases) {
            *q += self.amplitude * (w * t + phase).sin();
            *dq += self.amplitude * w * (w * t + phase).cos();
        }
    }
}

/// One demonstration's timing and tremor, drawn from a [`Variation`].
#[derive(Debug, Clone, PartialEq)]
pub struct Performance {
    /// Rest before the motion, seconds.
    pub rest_start: f64,
    /// Duration of the motion itself, seconds (pace and hesitation included).
    pub motion: f64,
    /// Rest after the motion, seconds.
    pub rest_end: f64,
    /// The motion's time warp.
    pub warp: Warp,
    /// The tremor.
    pub tremor: Tremor,
}

impl Performance {
    /// Draws a performance of a motion whose nominal duration is `nominal` seconds, for `joints`
    /// joints. The same generator state gives the same performance.
    pub fn draw(rng: &mut Rng, variation: &Variation, nominal: f64, joints: usize) -> Self {
        let draw = |rng: &mut Rng, (low, high): (f64, f64)| rng.range(low, high);
        let paced = nominal * draw(rng, variation.pace);
        let harmonics = [0, 1].map(|_| {
            (
                rng.range(-variation.speed_change, variation.speed_change),
                rng.range(0.0, std::f64::consts::TAU),
            )
        });
        let hesitation = Hesitation::draw(rng, variation);
        let warp = Warp::new(harmonics, hesitation.in_motion_of(paced));
        // The hesitation costs time: the rest of the motion keeps the drawn pace.
        let motion = paced / warp.mean_speed();
        let rest_start = draw(rng, variation.rest_start);
        let rest_end = draw(rng, variation.rest_end);
        let tremor = Tremor::draw(rng, variation, joints);
        Performance {
            rest_start,
            motion,
            rest_end,
            warp,
            tremor,
        }
    }

    /// Total duration: rests and motion, seconds.
    pub fn duration(&self) -> f64 {
        self.rest_start + self.motion + self.rest_end
    }

    /// The phase s and its time derivative ds/dt at time `t` since the demonstration started.
    pub fn phase(&self, t: f64) -> (f64, f64) {
        self.warp.at(t - self.rest_start, self.motion)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn draw(seed: u64) -> Performance {
        Performance::draw(&mut Rng::new(seed), &Variation::default(), 3.0, 4)
    }

    #[test]
    fn a_seed_gives_the_same_performance_and_another_seed_another() {
        assert_eq!(draw(3), draw(3));
        assert_ne!(draw(3), draw(4));
    }

    #[test]
    fn the_warp_is_strictly_increasing_from_0_to_1_and_its_speed_is_its_slope() {
        for seed in 0..50 {
            let p = draw(seed);
            let w = &p.warp;
            assert_eq!(w.phase(0.0), 0.0);
            assert!((w.phase(1.0) - 1.0).abs() < 1e-12);
            let n = 5000;
            let mut previous = 0.0;
            for i in 1..=n {
                let u = i as f64 / n as f64;
                let s = w.phase(u);
                assert!(s > previous, "seed {seed}: phase not increasing at u = {u}");
                assert!(w.speed(u) > 0.0);
                previous = s;
            }
            // The analytic speed is the slope of the tabulated phase (central difference).
            for u in [0.1, 0.33, 0.5, 0.77, 0.9] {
                let h = 1e-3;
                let slope = (w.phase(u + h) - w.phase(u - h)) / (2.0 * h);
                assert!((slope - w.speed(u)).abs() < 1e-3 * w.speed(u).max(1.0));
            }
        }
    }

    #[test]
    fn the_hesitation_slows_the_motion_where_it_is_drawn() {
        let v = Variation::default();
        for seed in 0..50 {
            let p = draw(seed);
            let (centre, width, _) = p.warp.hesitation();
            assert!((v.hesitation_at.0..=v.hesitation_at.1).contains(&centre));
            // Relative to the nominal speed (before normalisation), the speed at the centre is
            // at most (1 + 2a)(1 - depth_min); four widths away it is at least about (1 - 2a).
            let raw = |u: f64| p.warp.speed(u) * p.warp.mean_speed();
            let a = v.speed_change;
            assert!(raw(centre) <= (1.0 + 2.0 * a) * (1.0 - v.hesitation_depth.0) + 1e-12);
            for side in [centre - 4.0 * width, centre + 4.0 * width] {
                if (0.0..=1.0).contains(&side) {
                    assert!(raw(side) > (1.0 - 2.0 * a) * 0.99, "seed {seed}");
                    assert!(raw(centre) < 0.7 * raw(side), "seed {seed}");
                }
            }
            // It costs time: the motion lasts longer than the paced nominal duration.
            assert!(p.warp.mean_speed() < 1.0);
        }
    }

    #[test]
    fn rests_and_pace_are_in_their_ranges_and_differ_between_demonstrations() {
        let v = Variation::default();
        let mut rng = Rng::new(11);
        let performances: Vec<Performance> = (0..10)
            .map(|_| Performance::draw(&mut rng, &v, 3.0, 4))
            .collect();
        for p in &performances {
            assert!((v.rest_start.0..v.rest_start.1).contains(&p.rest_start));
            assert!((v.rest_end.0..v.rest_end.1).contains(&p.rest_end));
            let paced = p.motion * p.warp.mean_speed();
            assert!((3.0 * v.pace.0..3.0 * v.pace.1).contains(&paced));
            assert!((8.0..12.0).contains(&p.tremor.hz));
            // At rest the phase stands still at its end values.
            assert_eq!(p.phase(0.5 * p.rest_start), (0.0, 0.0));
            assert_eq!(p.phase(p.duration() - 0.5 * p.rest_end), (1.0, 0.0));
        }
        let first = &performances[0];
        assert!(
            performances[1..]
                .iter()
                .all(|p| p.rest_start != first.rest_start)
        );
    }

    #[test]
    fn the_phase_rate_integrates_to_the_phase() {
        let p = draw(5);
        let dt = 1e-4;
        let mut s = 0.0;
        let mut t = 0.0;
        while t < p.duration() {
            let (_, a) = p.phase(t);
            let (_, b) = p.phase(t + dt);
            s += 0.5 * (a + b) * dt;
            t += dt;
        }
        assert!((s - 1.0).abs() < 1e-3, "integral of ds/dt = {s}");
    }

    #[test]
    fn the_tremor_is_small_and_its_velocity_is_its_derivative() {
        let p = draw(9);
        let (mut q, mut dq) = ([0.0; 4], [0.0; 4]);
        let t = 0.123;
        p.tremor.add(t, &mut q, &mut dq);
        let (mut q2, mut dq2) = ([0.0; 4], [0.0; 4]);
        p.tremor.add(t + 1e-6, &mut q2, &mut dq2);
        for j in 0..4 {
            assert!(q[j].abs() <= p.tremor.amplitude);
            assert!(((q2[j] - q[j]) / 1e-6 - dq[j]).abs() < 1e-3 * (1.0 + dq[j].abs()));
        }
    }
}

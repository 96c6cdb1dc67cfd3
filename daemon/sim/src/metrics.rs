//! The figures `exoteach sim` reports: tracking errors, the distance between the generated
//! trajectory and the time-normalised demonstrations, and the digest of the tracking log.

use sha2::{Digest, Sha256};

/// Root-mean-square and largest absolute value of a set of errors.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Errors {
    /// Sum of squares.
    sum_squares: f64,
    /// Largest magnitude.
    pub max: f64,
    /// Number of values.
    pub count: usize,
}

impl Errors {
    /// Adds one error.
    pub fn add(&mut self, error: f64) {
        self.sum_squares += error * error;
        self.max = self.max.max(error.abs());
        self.count += 1;
    }

    /// The root mean square (0 when empty).
    pub fn rms(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            (self.sum_squares / self.count as f64).sqrt()
        }
    }
}

/// A recorded motion: sample times (strictly increasing) and one posture per sample.
#[derive(Debug, Clone, Copy)]
pub struct Motion<'a> {
    /// Times, seconds.
    pub t: &'a [f64],
    /// Postures, radians, one row per time.
    pub q: &'a [Vec<f64>],
}

impl Motion<'_> {
    /// The posture at normalised time `u` in [0, 1] of the span [t_first, t_last], linearly
    /// interpolated between samples.
    pub fn at_normalised(&self, u: f64, out: &mut [f64]) {
        let (first, last) = (self.t[0], self.t[self.t.len() - 1]);
        self.at(first + u.clamp(0.0, 1.0) * (last - first), out);
    }

    /// The posture at time `t` (clamped to the recorded span), linearly interpolated.
    pub fn at(&self, t: f64, out: &mut [f64]) {
        let i = self.t.partition_point(|&x| x <= t);
        if i == 0 {
            out.copy_from_slice(&self.q[0][..out.len()]);
        } else if i >= self.t.len() {
            out.copy_from_slice(&self.q[self.t.len() - 1][..out.len()]);
        } else {
            let f = (t - self.t[i - 1]) / (self.t[i] - self.t[i - 1]);
            for (j, value) in out.iter_mut().enumerate() {
                *value = self.q[i - 1][j] + f * (self.q[i][j] - self.q[i - 1][j]);
            }
        }
    }
}

/// RMS over demonstrations, joints and `points` normalised times of `reference(u)` minus each
/// demonstration normalised to [0, 1] (the generated trajectory's `generated_vs_demos_rms_rad`,
/// or, with the demonstrations' normalised mean, the baseline a time-normalised average reaches).
pub fn normalised_rms(
    demos: &[Motion<'_>],
    points: usize,
    reference: &mut dyn FnMut(f64, &mut [f64]),
) -> f64 {
    let Some(first) = demos.first() else {
        return 0.0;
    };
    let n = first.q[0].len();
    let (mut want, mut have) = (vec![0.0; n], vec![0.0; n]);
    let mut errors = Errors::default();
    for i in 0..points {
        let u = i as f64 / (points - 1).max(1) as f64;
        reference(u, &mut want);
        for demo in demos {
            demo.at_normalised(u, &mut have);
            for j in 0..n {
                errors.add(want[j] - have[j]);
            }
        }
    }
    errors.rms()
}

/// The mean of the demonstrations, each linearly normalised to [0, 1], at normalised time `u`.
pub fn normalised_mean(demos: &[Motion<'_>], u: f64, out: &mut [f64]) {
    let mut sample = vec![0.0; out.len()];
    out.fill(0.0);
    for demo in demos {
        demo.at_normalised(u, &mut sample);
        for (o, s) in out.iter_mut().zip(&sample) {
            *o += s / demos.len() as f64;
        }
    }
}

/// The digest of a log: SHA-256, lowercase hexadecimal.
pub fn digest(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_give_rms_and_max() {
        let mut e = Errors::default();
        assert_eq!(e.rms(), 0.0);
        for v in [3.0, -4.0] {
            e.add(v);
        }
        assert!((e.rms() - 12.5f64.sqrt()).abs() < 1e-15);
        assert_eq!(e.max, 4.0);
    }

    #[test]
    fn the_digest_is_sha256() {
        // FIPS 180-2 test vector.
        assert_eq!(
            digest(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn time_normalisation_removes_pace_but_not_warps() {
        // The same path at two paces: identical after normalisation.
        let make = |duration: f64, warp: f64| {
            let t: Vec<f64> = (0..=1000).map(|i| i as f64 * duration / 1000.0).collect();
            let q: Vec<Vec<f64>> = t
                .iter()
                .map(|t| {
                    let u = t / duration;
                    let s = u + warp * (std::f64::consts::PI * u).sin();
                    vec![s.sin(), 2.0 * s]
                })
                .collect();
            (t, q)
        };
        let (ta, qa) = make(2.0, 0.0);
        let (tb, qb) = make(3.0, 0.0);
        let demos = [Motion { t: &ta, q: &qa }, Motion { t: &tb, q: &qb }];
        let mut exact = |u: f64, out: &mut [f64]| {
            out[0] = u.sin();
            out[1] = 2.0 * u;
        };
        assert!(normalised_rms(&demos, 201, &mut exact) < 1e-6);
        // A warped copy is not: its RMS against the exact path is about the warp's size.
        let (tc, qc) = make(2.0, 0.05);
        let warped = [Motion { t: &tc, q: &qc }];
        let rms = normalised_rms(&warped, 201, &mut exact);
        assert!(rms > 0.02 && rms < 0.1, "{rms}");
        // The normalised mean of two demos lies between them.
        let mut mean = [0.0; 2];
        let both = [Motion { t: &ta, q: &qa }, Motion { t: &tc, q: &qc }];
        normalised_mean(&both, 0.5, &mut mean);
        let (mut a, mut c) = ([0.0; 2], [0.0; 2]);
        both[0].at_normalised(0.5, &mut a);
        both[1].at_normalised(0.5, &mut c);
        assert!((mean[1] - 0.5 * (a[1] + c[1])).abs() < 1e-12);
    }
}

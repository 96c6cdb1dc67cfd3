//! What the plant's sensors report: the simulated state plus seeded Gaussian noise, positions
//! quantised like an encoder's. The simulated state itself is never changed.

use crate::rng::SplitMix64;

/// The sensor model: per-joint noise and encoder resolution.
#[derive(Debug, Clone)]
pub struct Sensor {
    rng: SplitMix64,
    position_std: Vec<f64>,
    velocity_std: Vec<f64>,
    resolution: Vec<f64>,
}

impl Sensor {
    /// A sensor with the given per-joint standard deviations and resolutions (0: none).
    pub fn new(
        seed: u64,
        position_std: Vec<f64>,
        velocity_std: Vec<f64>,
        resolution: Vec<f64>,
    ) -> Self {
        Sensor {
            rng: SplitMix64::new(seed),
            position_std,
            velocity_std,
            resolution,
        }
    }

    /// Writes the measurement of (`q`, `dq`) into (`q_out`, `dq_out`). Allocates nothing.
    pub fn measure(&mut self, q: &[f64], dq: &[f64], q_out: &mut [f64], dq_out: &mut [f64]) {
        for i in 0..q.len() {
            let mut qi = q[i];
            if self.position_std[i] > 0.0 {
                qi += self.position_std[i] * self.rng.normal();
            }
            let res = self.resolution[i];
            if res > 0.0 {
                qi = (qi / res).round() * res;
            }
            q_out[i] = qi;
            let mut dqi = dq[i];
            if self.velocity_std[i] > 0.0 {
                dqi += self.velocity_std[i] * self.rng.normal();
            }
            dq_out[i] = dqi;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_has_the_configured_moments_and_is_reproducible() {
        let mut s = Sensor::new(7, vec![0.01, 0.0], vec![0.0, 0.5], vec![0.0, 0.0]);
        let n = 40_000;
        let (mut qs, mut dqs) = (Vec::new(), Vec::new());
        let (mut q, mut dq) = ([0.0; 2], [0.0; 2]);
        for _ in 0..n {
            s.measure(&[1.0, 2.0], &[3.0, 4.0], &mut q, &mut dq);
            assert_eq!((q[1], dq[0]), (2.0, 3.0), "a joint without noise is exact");
            qs.push(q[0]);
            dqs.push(dq[1]);
        }
        let moments = |v: &[f64]| {
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
            (mean, var.sqrt())
        };
        let (m, sd) = moments(&qs);
        // 4-sigma bounds of the sample mean and standard deviation.
        assert!((m - 1.0).abs() < 4.0 * 0.01 / (n as f64).sqrt(), "{m}");
        assert!(
            (sd - 0.01).abs() < 4.0 * 0.01 / (2.0 * n as f64).sqrt(),
            "{sd}"
        );
        let (m, sd) = moments(&dqs);
        assert!((m - 4.0).abs() < 4.0 * 0.5 / (n as f64).sqrt(), "{m}");
        assert!(
            (sd - 0.5).abs() < 4.0 * 0.5 / (2.0 * n as f64).sqrt(),
            "{sd}"
        );

        let mut a = Sensor::new(9, vec![0.1], vec![0.1], vec![0.0]);
        let mut b = Sensor::new(9, vec![0.1], vec![0.1], vec![0.0]);
        let (mut qa, mut qb, mut d) = ([0.0], [0.0], [0.0]);
        for _ in 0..100 {
            a.measure(&[0.0], &[0.0], &mut qa, &mut d);
            b.measure(&[0.0], &[0.0], &mut qb, &mut d);
            assert_eq!(qa[0].to_bits(), qb[0].to_bits());
        }
    }

    #[test]
    fn encoder_quantises_to_whole_counts() {
        let res = 2.0 * core::f64::consts::PI / 4096.0;
        let mut s = Sensor::new(0, vec![0.0], vec![0.0], vec![res]);
        let (mut q, mut dq) = ([0.0], [0.0]);
        for x in [0.0, 0.3, -1.234, 3.0] {
            s.measure(&[x], &[0.7], &mut q, &mut dq);
            let counts = q[0] / res;
            assert!((counts - counts.round()).abs() < 1e-9);
            assert!((q[0] - x).abs() <= res / 2.0 + 1e-15);
            assert_eq!(dq[0], 0.7, "velocities are not quantised");
        }
    }
}

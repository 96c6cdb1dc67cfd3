//! The modified HMM's auxiliary outputs, what Garrido, Yu & Li add to the discrete HMM: every state
//! carries the posterior-weighted means of the key-points it explains (angle, time, dwell, spread),
//! from which the trajectory is generated (the classical three tasks give none in time).

use serde::{Deserialize, Serialize};

use super::codebook::Codebook;
use super::hmm::{Hmm, Posteriors};
use super::keypoints::KeyPoint;

/// The auxiliary output of one HMM state (posterior-weighted over all key-points).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateOutput {
    /// Weighted mean angle mu_j (rad).
    pub mu: f64,
    /// Weighted mean normalised time tau_j.
    pub tau: f64,
    /// Weighted mean normalised dwell d_j.
    pub dwell: f64,
    /// Weighted variance of the key-point angles s_j^2 (rad^2).
    pub variance: f64,
    /// Expected visits per demonstration (sum of posteriors / number of demonstrations).
    pub occupancy: f64,
    /// Codeword of the state's most likely symbol (rad).
    pub codeword: f64,
}

/// Posterior-weighted sums over the key-points of one state.
#[derive(Debug, Default, Clone)]
struct Sums {
    weight: f64,
    angle: f64,
    angle2: f64,
    time: f64,
    dwell: f64,
}

/// Every state's auxiliary output, from the key-points of each demonstration (`points[r]`) and
/// their state posteriors under `hmm` (`posteriors[r]`, one row per key-point).
pub fn state_outputs(
    hmm: &Hmm,
    codebook: &Codebook,
    points: &[Vec<KeyPoint>],
    posteriors: &[Posteriors],
) -> Vec<StateOutput> {
    let mut sums = vec![Sums::default(); hmm.n_states()];
    for (pts, post) in points.iter().zip(posteriors) {
        for (point, gamma) in pts.iter().zip(&post.gamma) {
            for (s, &g) in sums.iter_mut().zip(gamma) {
                s.weight += g;
                s.angle += g * point.angle;
                s.angle2 += g * point.angle * point.angle;
                s.time += g * point.time;
                s.dwell += g * point.dwell;
            }
        }
    }
    let demos = points.len() as f64;
    sums.iter()
        .enumerate()
        .map(|(j, s)| {
            let w = s.weight.max(f64::MIN_POSITIVE);
            let mu = s.angle / w;
            let best = (0..codebook.len())
                .max_by(|&u, &v| hmm.b(j, u).total_cmp(&hmm.b(j, v)))
                .unwrap_or(0);
            StateOutput {
                mu,
                tau: s.time / w,
                dwell: s.dwell / w,
                variance: (s.angle2 / w - mu * mu).max(0.0),
                occupancy: s.weight / demos,
                codeword: codebook.codewords()[best],
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hmm::posteriors;

    fn point(symbol: usize, angle: f64, time: f64, dwell: f64) -> KeyPoint {
        KeyPoint {
            symbol,
            start: 0,
            len: 1,
            angle,
            time,
            dwell,
            turning: false,
        }
    }

    #[test]
    fn outputs_are_the_posterior_weighted_means_of_the_key_points() {
        // Two states that emit only their own symbol: the posteriors are certain, so each state's
        // output is the plain mean of its key-points over both demonstrations.
        let hmm = Hmm::new(
            vec![1.0, 0.0],
            vec![vec![0.5, 0.5], vec![0.0, 1.0]],
            vec![vec![1.0, 0.0], vec![0.0, 1.0]],
        )
        .unwrap();
        let codebook = Codebook::new(vec![0.1, 0.9]).unwrap();
        let points = vec![
            vec![point(0, 0.2, 0.0, 0.5), point(1, 0.8, 1.0, 0.5)],
            vec![
                point(0, 0.0, 0.0, 0.2),
                point(0, 0.1, 0.5, 0.2),
                point(1, 1.0, 1.0, 0.6),
            ],
        ];
        let post: Vec<Posteriors> = points
            .iter()
            .map(|p| {
                let symbols: Vec<usize> = p.iter().map(|k| k.symbol).collect();
                posteriors(&hmm, &symbols).unwrap()
            })
            .collect();
        let out = state_outputs(&hmm, &codebook, &points, &post);
        assert_eq!(out.len(), 2);
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        // State 0: angles 0.2, 0.0, 0.1 at times 0, 0, 0.5; dwells 0.5, 0.2, 0.2.
        assert!(close(out[0].mu, 0.1) && close(out[0].tau, 0.5 / 3.0));
        assert!(close(out[0].dwell, 0.3) && close(out[0].variance, 0.02 / 3.0));
        // Three visits over two demonstrations; its most likely symbol's codeword.
        assert!(close(out[0].occupancy, 1.5) && out[0].codeword == 0.1);
        assert!(close(out[1].mu, 0.9) && close(out[1].tau, 1.0) && close(out[1].occupancy, 1.0));
        assert!(close(out[1].variance, 0.01) && out[1].codeword == 0.9);
    }
}

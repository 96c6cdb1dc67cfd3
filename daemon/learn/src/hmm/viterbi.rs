//! Decoding: the most probable state path (Viterbi, in log space).

use super::forward_backward::{ScoreError, check_symbols};
use super::model::Hmm;

/// The most probable state path of `obs` and its log-probability log P(O, path), in log space
/// (ending in the end state, if any; ties to the lowest state). Errors: as [`super::score`], and
/// [`ScoreError::ZeroProbability`] when no path can produce `obs`.
pub fn decode(hmm: &Hmm, obs: &[usize]) -> Result<(Vec<usize>, f64), ScoreError> {
    check_symbols(obs, hmm.n_symbols())?;
    let n = hmm.n_states();
    let m = hmm.n_symbols();
    let len = obs.len();
    let log_a: Vec<f64> = hmm.a_flat().iter().map(|p| p.ln()).collect();
    let log_b: Vec<f64> = hmm.b_flat().iter().map(|p| p.ln()).collect();
    let mut delta: Vec<f64> = (0..n)
        .map(|i| hmm.pi()[i].ln() + log_b[i * m + obs[0]])
        .collect();
    if delta.iter().all(|d| *d == f64::NEG_INFINITY) {
        return Err(ScoreError::ZeroProbability { position: 0 });
    }
    let mut next = vec![0.0; n];
    // back[t * n + j]: the best predecessor of state j at t (t >= 1).
    let mut back = vec![0u32; len * n];
    for t in 1..len {
        let v = obs[t];
        for (j, out) in next.iter_mut().enumerate() {
            let mut best = f64::NEG_INFINITY;
            let mut arg = 0;
            for (i, &d) in delta.iter().enumerate() {
                let candidate = d + log_a[i * n + j];
                if candidate > best {
                    best = candidate;
                    arg = i;
                }
            }
            *out = best + log_b[j * m + v];
            back[t * n + j] = arg as u32;
        }
        if next.iter().all(|d| *d == f64::NEG_INFINITY) {
            return Err(ScoreError::ZeroProbability { position: t });
        }
        std::mem::swap(&mut delta, &mut next);
    }
    let (mut state, log_prob) = match hmm.end_state() {
        Some(e) => (e, delta[e]),
        None => delta
            .iter()
            .enumerate()
            .fold((0, f64::NEG_INFINITY), |(bi, bv), (i, &v)| {
                if v > bv { (i, v) } else { (bi, bv) }
            }),
    };
    if log_prob == f64::NEG_INFINITY {
        return Err(ScoreError::ZeroProbability { position: len - 1 });
    }
    let mut path = vec![0; len];
    path[len - 1] = state;
    for t in (1..len).rev() {
        state = back[t * n + state] as usize;
        path[t - 1] = state;
    }
    Ok((path, log_prob))
}

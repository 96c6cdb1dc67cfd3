//! The left-right (Bakis) initialisation the learner fits from.

use super::model::{Hmm, ModelError};

/// The share of each emission row put on the seed symbols of its state; the rest is spread
/// uniformly over all symbols, so that no symbol starts impossible.
const SEED_WEIGHT: f64 = 0.8;

impl Hmm {
    /// From state j only j..=j+band, uniformly; start in state 0, end in state n-1. Row j of B is
    /// 0.8 times the histogram of the j-th of `n_states` nearly equal segments of `seed_sequence`
    /// plus 0.2 spread uniformly (a uniform B is a saddle point where Baum-Welch stalls).
    pub fn left_right(
        n_states: usize,
        n_symbols: usize,
        band: usize,
        seed_sequence: &[usize],
    ) -> Result<Hmm, ModelError> {
        if n_states == 0 {
            return Err(ModelError::NoStates);
        }
        if n_symbols == 0 {
            return Err(ModelError::NoSymbols);
        }
        if seed_sequence.is_empty() {
            return Err(ModelError::EmptySeed);
        }
        if let Some((position, &symbol)) = seed_sequence
            .iter()
            .enumerate()
            .find(|(_, s)| **s >= n_symbols)
        {
            return Err(ModelError::SeedSymbol {
                position,
                symbol,
                n_symbols,
            });
        }
        if band == 0 && n_states > 1 {
            return Err(ModelError::ZeroBand);
        }
        let n = n_states;
        let m = n_symbols;
        let mut pi = vec![0.0; n];
        pi[0] = 1.0;
        let mut a = vec![0.0; n * n];
        for j in 0..n {
            let last = (j + band).min(n - 1);
            let p = 1.0 / (last - j + 1) as f64;
            a[j * n + j..=j * n + last].fill(p);
        }
        let len = seed_sequence.len();
        let mut counts = vec![0usize; n];
        let mut b = vec![0.0; n * m];
        if len >= n {
            for (t, &symbol) in seed_sequence.iter().enumerate() {
                let state = t * n / len;
                b[state * m + symbol] += 1.0;
                counts[state] += 1;
            }
        } else {
            for state in 0..n {
                // The nearest seed position to this state's place along the model.
                let t = ((state as f64 + 0.5) * len as f64 / n as f64) as usize;
                b[state * m + seed_sequence[t.min(len - 1)]] += 1.0;
                counts[state] = 1;
            }
        }
        let uniform = (1.0 - SEED_WEIGHT) / m as f64;
        for (row, &count) in b.chunks_mut(m).zip(&counts) {
            let scale = SEED_WEIGHT / count as f64;
            for value in row {
                *value = *value * scale + uniform;
            }
        }
        Ok(Hmm::from_flat(n, m, pi, a, b, Some(n - 1)))
    }
}

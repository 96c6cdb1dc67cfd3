//! Evaluation: the log-likelihood of a sequence and the state posteriors.

use super::forward_backward::{
    BackwardScratch, BackwardVisitor, ScoreError, Tables, backward, check_symbols, forward,
};
use super::model::Hmm;

/// The state posteriors of one sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct Posteriors {
    /// `gamma[t][i]` = P(state i at t | O), T rows of N; each row sums to 1.
    pub gamma: Vec<Vec<f64>>,
    /// log P(O) (natural log).
    pub log_likelihood: f64,
}

/// log P(O | hmm) (natural log) by the scaled forward pass; never underflows.
///
/// Errors: an empty sequence, a symbol out of range, a sequence of probability zero.
pub fn score(hmm: &Hmm, obs: &[usize]) -> Result<f64, ScoreError> {
    check_symbols(obs, hmm.n_symbols())?;
    let tables = Tables::new(hmm);
    let mut alpha = vec![0.0; obs.len() * tables.stride];
    let mut scale = vec![0.0; obs.len()];
    forward(&tables, obs, &mut alpha, &mut scale)
}

struct CollectGamma<'a> {
    gamma: &'a mut [Vec<f64>],
}

impl BackwardVisitor for CollectGamma<'_> {
    fn gamma(&mut self, t: usize, gamma: &[f64]) {
        self.gamma[t].copy_from_slice(gamma);
    }

    fn transition(&mut self, _t: usize, _w: &[f64]) {}
}

/// The state posteriors gamma_t(i) = P(state i at t | O) and log P(O), by scaled forward-backward.
///
/// Errors: as [`score`].
pub fn posteriors(hmm: &Hmm, obs: &[usize]) -> Result<Posteriors, ScoreError> {
    check_symbols(obs, hmm.n_symbols())?;
    let n = hmm.n_states();
    let tables = Tables::new(hmm);
    let mut alpha = vec![0.0; obs.len() * tables.stride];
    let mut scale = vec![0.0; obs.len()];
    let log_likelihood = forward(&tables, obs, &mut alpha, &mut scale)?;
    let mut gamma = vec![vec![0.0; n]; obs.len()];
    backward(
        &tables,
        obs,
        &alpha,
        &scale,
        &mut BackwardScratch::default(),
        &mut CollectGamma { gamma: &mut gamma },
    );
    Ok(Posteriors {
        gamma,
        log_likelihood,
    })
}

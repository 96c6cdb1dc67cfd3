//! Scaled forward-backward (Rabiner 1989 with the usual corrections), on flat row-major buffers.
//!
//! Forward: alpha_hat_t = alpha_t / P(o_0..o_t), normalised at every step by its sum s_t, so
//! c_t = 1 / s_t and log P(O) = -sum_t log c_t = sum_t log s_t. Backward is scaled with the next
//! step's coefficient, beta_hat_t(i) = c_{t+1} sum_j a_ij b_j(o_{t+1}) beta_hat_{t+1}(j), so that
//! gamma_t = alpha_hat_t * beta_hat_t exactly and
//! xi_t(i, j) = alpha_hat_t(i) a_ij w_{t+1}(j) with w_{t+1}(j) = c_{t+1} b_j(o_{t+1}) beta_hat_{t+1}(j).

use super::model::Hmm;

/// Why a sequence could not be scored, decoded or fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScoreError {
    /// The sequence has no symbols.
    #[error("the sequence is empty")]
    Empty,
    /// A symbol is not a symbol of the model.
    #[error(
        "symbol {symbol} at position {position} is out of range (the model has {n_symbols} symbols)"
    )]
    SymbolOutOfRange {
        /// Where in the sequence (0-based).
        position: usize,
        /// The symbol.
        symbol: usize,
        /// The number of symbols of the model.
        n_symbols: usize,
    },
    /// The model gives the sequence probability zero: no state path can produce it (up to
    /// `position`, or ending in the model's end state when `position` is the last one).
    #[error(
        "the model gives the sequence probability zero: no state path explains it up to position {position}"
    )]
    ZeroProbability {
        /// The first position at which no state path is possible.
        position: usize,
    },
}

/// Checks that `obs` is non-empty and that every symbol is below `n_symbols`.
pub(crate) fn check_symbols(obs: &[usize], n_symbols: usize) -> Result<(), ScoreError> {
    if obs.is_empty() {
        return Err(ScoreError::Empty);
    }
    match obs.iter().position(|&s| s >= n_symbols) {
        Some(position) => Err(ScoreError::SymbolOutOfRange {
            position,
            symbol: obs[position],
            n_symbols,
        }),
        None => Ok(()),
    }
}

/// The model laid out for the recursions: transposes and the band of non-zero entries of A.
///
/// Refreshed in place from a model ([`Tables::refresh`]), so a fit allocates it once.
#[derive(Debug, Clone, Default)]
pub(crate) struct Tables {
    pub n: usize,
    pub m: usize,
    pub end_state: Option<usize>,
    pub pi: Vec<f64>,
    /// A, row-major N x N.
    pub a: Vec<f64>,
    /// A transposed: `at[j * n + i] = a_ij`.
    pub at: Vec<f64>,
    /// B transposed, M x N: `bt[v * n + i] = b_i(v)`, so one symbol's column is contiguous.
    pub bt: Vec<f64>,
    /// Per row i of A: the columns `row_lo[i]..row_hi[i]` hold every non-zero entry.
    pub row_lo: Vec<usize>,
    pub row_hi: Vec<usize>,
    /// Per column j of A: the rows `col_lo[j]..col_hi[j]` hold every non-zero entry.
    pub col_lo: Vec<usize>,
    pub col_hi: Vec<usize>,
}

/// The range `lo..hi` of `len` indices outside which `value(k)` is zero (empty: `0..0`).
fn nonzero_range(len: usize, value: impl Fn(usize) -> f64) -> (usize, usize) {
    match (0..len).position(|k| value(k) != 0.0) {
        None => (0, 0),
        Some(lo) => {
            let hi = (0..len).rposition(|k| value(k) != 0.0).map_or(lo, |h| h) + 1;
            (lo, hi)
        }
    }
}

impl Tables {
    /// Tables for `hmm`.
    pub fn new(hmm: &Hmm) -> Tables {
        let mut tables = Tables::default();
        tables.refresh(hmm);
        tables
    }

    /// Re-lays the tables out for `hmm`, reusing the buffers when the shape is unchanged.
    pub fn refresh(&mut self, hmm: &Hmm) {
        let (n, m) = (hmm.n_states(), hmm.n_symbols());
        self.n = n;
        self.m = m;
        self.end_state = hmm.end_state();
        self.pi.clear();
        self.pi.extend_from_slice(hmm.pi());
        self.a.clear();
        self.a.extend_from_slice(hmm.a_flat());
        self.at.resize(n * n, 0.0);
        self.bt.resize(m * n, 0.0);
        for i in 0..n {
            for j in 0..n {
                self.at[j * n + i] = self.a[i * n + j];
            }
        }
        let b = hmm.b_flat();
        for i in 0..n {
            for v in 0..m {
                self.bt[v * n + i] = b[i * m + v];
            }
        }
        self.row_lo.resize(n, 0);
        self.row_hi.resize(n, 0);
        self.col_lo.resize(n, 0);
        self.col_hi.resize(n, 0);
        for k in 0..n {
            (self.row_lo[k], self.row_hi[k]) = nonzero_range(n, |j| self.a[k * n + j]);
            (self.col_lo[k], self.col_hi[k]) = nonzero_range(n, |i| self.a[i * n + k]);
        }
    }

    /// The emission probabilities of symbol `v` in every state (N entries).
    #[inline]
    pub fn b_col(&self, v: usize) -> &[f64] {
        &self.bt[v * self.n..(v + 1) * self.n]
    }
}

/// Scales `row` to sum 1, storing c = 1 / sum in `scale`; returns log(sum).
#[inline]
fn normalise(row: &mut [f64], scale: &mut f64, position: usize) -> Result<f64, ScoreError> {
    let sum: f64 = row.iter().sum();
    // Below the smallest normal f64 the reciprocal overflows: as good as impossible.
    if !(sum >= f64::MIN_POSITIVE && sum.is_finite()) {
        return Err(ScoreError::ZeroProbability { position });
    }
    let c = 1.0 / sum;
    for value in row.iter_mut() {
        *value *= c;
    }
    *scale = c;
    Ok(sum.ln())
}

/// Scaled forward pass over `obs` (symbols already checked). Fills `alpha` (T x N, row-major,
/// each row summing to 1) and `scale` (c_t); returns log P(O) (ending in the end state, if any).
pub(crate) fn forward(
    tables: &Tables,
    obs: &[usize],
    alpha: &mut [f64],
    scale: &mut [f64],
) -> Result<f64, ScoreError> {
    let n = tables.n;
    let len = obs.len();
    debug_assert!(alpha.len() >= len * n && scale.len() >= len);
    let last = len - 1;
    let restrict_end = |row: &mut [f64]| {
        if let Some(e) = tables.end_state {
            let keep = row[e];
            row.fill(0.0);
            row[e] = keep;
        }
    };
    let first = &mut alpha[..n];
    for ((out, &p), &b) in first.iter_mut().zip(&tables.pi).zip(tables.b_col(obs[0])) {
        *out = p * b;
    }
    if last == 0 {
        restrict_end(first);
    }
    let mut log_likelihood = normalise(first, &mut scale[0], 0)?;
    for t in 1..len {
        let (done, rest) = alpha.split_at_mut(t * n);
        let prev = &done[(t - 1) * n..];
        let cur = &mut rest[..n];
        cur.fill(0.0);
        for (i, &ai) in prev.iter().enumerate() {
            if ai == 0.0 {
                continue;
            }
            let (lo, hi) = (tables.row_lo[i], tables.row_hi[i]);
            let row = &tables.a[i * n + lo..i * n + hi];
            for (out, &aij) in cur[lo..hi].iter_mut().zip(row) {
                *out += ai * aij;
            }
        }
        for (out, &b) in cur.iter_mut().zip(tables.b_col(obs[t])) {
            *out *= b;
        }
        if t == last {
            restrict_end(cur);
        }
        log_likelihood += normalise(cur, &mut scale[t], t)?;
    }
    Ok(log_likelihood)
}

/// Buffers for one backward pass: two beta rows and the weights w (N each).
#[derive(Debug, Clone, Default)]
pub(crate) struct BackwardScratch {
    beta: Vec<f64>,
    beta_next: Vec<f64>,
    w: Vec<f64>,
    gamma: Vec<f64>,
}

impl BackwardScratch {
    fn prepare(&mut self, n: usize) {
        self.beta.resize(n, 0.0);
        self.beta_next.resize(n, 0.0);
        self.w.resize(n, 0.0);
        self.gamma.resize(n, 0.0);
    }
}

/// What the backward pass hands out at each step t, from the last to the first.
pub(crate) trait BackwardVisitor {
    /// `gamma_t` = P(state at t | O) (N entries).
    fn gamma(&mut self, t: usize, gamma: &[f64]);
    /// The transition weights between t and t+1: xi_t(i, j) = alpha_t(i) a_ij w(j).
    fn transition(&mut self, t: usize, alpha_t: &[f64], w: &[f64]);
}

/// Scaled backward pass after [`forward`] (same `obs`, its `alpha` and `scale`), visiting
/// gamma_t for every t and the transition weights for every t < T-1.
pub(crate) fn backward(
    tables: &Tables,
    obs: &[usize],
    alpha: &[f64],
    scale: &[f64],
    scratch: &mut BackwardScratch,
    visitor: &mut impl BackwardVisitor,
) {
    let n = tables.n;
    let len = obs.len();
    scratch.prepare(n);
    let BackwardScratch {
        beta,
        beta_next,
        w,
        gamma,
    } = scratch;
    match tables.end_state {
        Some(e) => {
            beta_next.fill(0.0);
            beta_next[e] = 1.0;
        }
        None => beta_next.fill(1.0),
    }
    // gamma_{T-1} = alpha_hat_{T-1} (beta_hat = 1, or the indicator of the end state, which
    // alpha_hat is already restricted to).
    visitor.gamma(len - 1, &alpha[(len - 1) * n..len * n]);
    for t in (0..len - 1).rev() {
        let c = scale[t + 1];
        for ((wj, &b), &bn) in w.iter_mut().zip(tables.b_col(obs[t + 1])).zip(&*beta_next) {
            *wj = c * b * bn;
        }
        let alpha_t = &alpha[t * n..(t + 1) * n];
        visitor.transition(t, alpha_t, w);
        beta.fill(0.0);
        for (j, &wj) in w.iter().enumerate() {
            if wj == 0.0 {
                continue;
            }
            let (lo, hi) = (tables.col_lo[j], tables.col_hi[j]);
            let col = &tables.at[j * n + lo..j * n + hi];
            for (out, &aij) in beta[lo..hi].iter_mut().zip(col) {
                *out += wj * aij;
            }
        }
        for ((g, &a), &bt) in gamma.iter_mut().zip(alpha_t).zip(&*beta) {
            *g = a * bt;
        }
        visitor.gamma(t, gamma);
        std::mem::swap(beta, beta_next);
    }
}

//! Scaled forward-backward (Rabiner 1989 with the usual corrections), on flat row-major buffers.

// Forward: alpha_hat_t = alpha_t / P(o_0..o_t), normalised at every step by its sum s_t, so
// c_t = 1 / s_t and log P(O) = -sum_t log c_t = sum_t log s_t. Backward is scaled with the next
// step's coefficient, beta_hat_t(i) = c_{t+1} sum_j a_ij b_j(o_{t+1}) beta_hat_{t+1}(j), so that
// gamma_t = alpha_hat_t * beta_hat_t exactly and
// xi_t(i, j) = alpha_hat_t(i) a_ij w_{t+1}(j) with w_{t+1}(j) = c_{t+1} b_j(o_{t+1}) beta_hat_{t+1}(j).

use super::model::Hmm;

/// Why a sequence could not be scored, decoded or fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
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

/// Rows handled together by [`axpy4`]: one pass over the output per four rows.
pub(crate) const BLOCK: usize = 4;

/// `out[k] += sum_r c[r] * rows[r][k]` over four rows at once (all slices as long as `out`):
/// a quarter of the loads and stores of `out` that four single-row updates would make.
#[inline]
pub(crate) fn axpy4(out: &mut [f64], c: [f64; BLOCK], rows: [&[f64]; BLOCK]) {
    let len = out.len();
    let [r0, r1, r2, r3] = rows.map(|r| &r[..len]);
    let [c0, c1, c2, c3] = c;
    for ((((o, &x0), &x1), &x2), &x3) in out.iter_mut().zip(r0).zip(r1).zip(r2).zip(r3) {
        *o += c0 * x0 + c1 * x1 + c2 * x2 + c3 * x3;
    }
}

/// A square N x N matrix, row-major, with the range of columns that holds every non-zero entry of
/// each row and of each block of [`BLOCK`] rows (a left-right model's band).
#[derive(Debug, Clone, Default)]
pub(crate) struct Banded {
    n: usize,
    values: Vec<f64>,
    lo: Vec<usize>,
    hi: Vec<usize>,
    block_lo: Vec<usize>,
    block_hi: Vec<usize>,
}

impl Banded {
    /// Refills from the row-major N x N matrix `m`, or from its transpose.
    fn refresh(&mut self, n: usize, m: &[f64], transpose: bool) {
        self.n = n;
        self.values.resize(n * n, 0.0);
        if transpose {
            for (i, row) in m.chunks_exact(n).enumerate() {
                for (column, &x) in self.values.chunks_exact_mut(n).zip(row) {
                    column[i] = x;
                }
            }
        } else {
            self.values.copy_from_slice(&m[..n * n]);
        }
        self.lo.resize(n, 0);
        self.hi.resize(n, 0);
        for (r, row) in self.values.chunks_exact(n).enumerate() {
            (self.lo[r], self.hi[r]) = match row.iter().position(|x| *x != 0.0) {
                None => (0, 0),
                Some(lo) => (
                    lo,
                    row.iter().rposition(|x| *x != 0.0).map_or(lo, |h| h) + 1,
                ),
            };
        }
        let blocks = n / BLOCK;
        self.block_lo.resize(blocks, 0);
        self.block_hi.resize(blocks, 0);
        for g in 0..blocks {
            let rows = g * BLOCK..(g + 1) * BLOCK;
            let nonempty = || rows.clone().filter(|&r| self.hi[r] > self.lo[r]);
            self.block_lo[g] = nonempty().map(|r| self.lo[r]).min().unwrap_or(0);
            self.block_hi[g] = nonempty().map(|r| self.hi[r]).max().unwrap_or(0);
        }
    }

    /// The columns of row `r` outside which it is zero.
    #[inline]
    pub fn range(&self, r: usize) -> std::ops::Range<usize> {
        self.lo[r]..self.hi[r]
    }

    /// `out += coeffs^T M`, i.e. `out[k] += sum_r coeffs[r] * m_rk`, skipping zero coefficients and
    /// the zero band outside each block of rows.
    #[inline]
    pub fn accumulate(&self, coeffs: &[f64], out: &mut [f64]) {
        let n = self.n;
        let rows = |r: usize, lo: usize, hi: usize| &self.values[r * n + lo..r * n + hi];
        for g in 0..n / BLOCK {
            let r = g * BLOCK;
            let c = [coeffs[r], coeffs[r + 1], coeffs[r + 2], coeffs[r + 3]];
            if c == [0.0; BLOCK] {
                continue;
            }
            let (lo, hi) = (self.block_lo[g], self.block_hi[g]);
            let block = [
                rows(r, lo, hi),
                rows(r + 1, lo, hi),
                rows(r + 2, lo, hi),
                rows(r + 3, lo, hi),
            ];
            axpy4(&mut out[lo..hi], c, block);
        }
        for (r, &c) in coeffs.iter().enumerate().skip(n / BLOCK * BLOCK) {
            if c == 0.0 {
                continue;
            }
            let (lo, hi) = (self.lo[r], self.hi[r]);
            for (o, &x) in out[lo..hi].iter_mut().zip(rows(r, lo, hi)) {
                *o += c * x;
            }
        }
    }
}

/// The model laid out for the recursions: A and its transpose as banded matrices, B transposed.
///
/// Refreshed in place from a model ([`Tables::refresh`]), so a fit allocates it once.
#[derive(Debug, Clone, Default)]
pub(crate) struct Tables {
    pub n: usize,
    pub m: usize,
    pub end_state: Option<usize>,
    pub pi: Vec<f64>,
    /// A: `a.range(i)` holds every possible successor of state i.
    pub a: Banded,
    /// A transposed: row j holds the probabilities of moving into j.
    pub at: Banded,
    /// B transposed, M x N: `bt[v * n + i] = b_i(v)`, so one symbol's column is contiguous.
    pub bt: Vec<f64>,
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
        self.a.refresh(n, hmm.a_flat(), false);
        self.at.refresh(n, hmm.a_flat(), true);
        self.bt.resize(m * n, 0.0);
        for (i, row) in hmm.b_flat().chunks_exact(m).enumerate() {
            for (column, &b) in self.bt.chunks_exact_mut(n).zip(row) {
                column[i] = b;
            }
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
        tables.a.accumulate(prev, cur);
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

/// Buffers for one backward pass: two beta rows, the weights w and gamma (N each).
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
    /// The transition weights between t and t+1: xi_t(i, j) = alpha_hat_t(i) a_ij w(j).
    fn transition(&mut self, t: usize, w: &[f64]);
    /// Called once after t = 0.
    fn finish(&mut self) {}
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
        visitor.transition(t, w);
        beta.fill(0.0);
        tables.at.accumulate(w, beta);
        for ((g, &a), &bt) in gamma.iter_mut().zip(alpha_t).zip(&*beta) {
            *g = a * bt;
        }
        visitor.gamma(t, gamma);
        std::mem::swap(beta, beta_next);
    }
    visitor.finish();
}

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

/// `out[k] += sum_r c[r] * rows[r * stride + k]` for every k below `out.len()`: a vector times a
/// matrix of `c.len()` rows, a chunk of up to 8 columns at a time held in registers over all rows
/// (each output loaded and stored once, each row entry loaded once).
#[inline]
pub(crate) fn add_combination(out: &mut [f64], c: &[f64], rows: &[f64], stride: usize) {
    let width = out.len();
    let mut start = 0;
    while width - start >= 8 {
        add_chunk::<8>(out, c, rows, stride, start);
        start += 8;
    }
    if width - start >= 4 {
        add_chunk::<4>(out, c, rows, stride, start);
        start += 4;
    }
    if width - start >= 2 {
        add_chunk::<2>(out, c, rows, stride, start);
        start += 2;
    }
    if width > start {
        add_chunk::<1>(out, c, rows, stride, start);
    }
}

/// [`add_combination`] over the W columns from `start`.
#[inline(always)]
fn add_chunk<const W: usize>(
    out: &mut [f64],
    c: &[f64],
    rows: &[f64],
    stride: usize,
    start: usize,
) {
    let out = &mut out[start..start + W];
    let mut acc = [0.0; W];
    acc.copy_from_slice(out);
    for (r, &cr) in c.iter().enumerate() {
        let row = &rows[r * stride + start..r * stride + start + W];
        for (a, &x) in acc.iter_mut().zip(row) {
            *a += cr * x;
        }
    }
    out.copy_from_slice(&acc);
}

/// How a transition matrix is stored for the recursions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) enum Layout {
    /// Row-major N x N, with its transpose for the backward pass: every entry is worked on.
    #[default]
    Dense,
    /// Only the diagonals that hold a non-zero entry (a left-right model's band), each N long:
    /// O(N x band) a step instead of O(N^2).
    Diagonals,
}

/// A square N x N transition matrix laid out for the recursions ([`Layout`]).
#[derive(Debug, Clone, Default)]
pub(crate) struct Transitions {
    n: usize,
    layout: Layout,
    /// Dense: row-major A. Diagonals: `values[d * n + i] = a(i, i + offsets[d])` (0 where i +
    /// offsets[d] is not a state).
    values: Vec<f64>,
    /// Dense only: A transposed, row j holding the probabilities of moving into j.
    transposed: Vec<f64>,
    /// Diagonals only: the offset j - i of each stored diagonal, increasing.
    offsets: Vec<isize>,
}

/// The states i for which i + `offset` is a state too.
#[inline]
pub(crate) fn diagonal_range(n: usize, offset: isize) -> std::ops::Range<usize> {
    let start = offset.min(0).unsigned_abs();
    let end = n - offset.max(0).unsigned_abs();
    start..end
}

impl Transitions {
    /// Refills from row-major `a` (N x N), choosing the diagonal layout when it has at most N / 4
    /// non-zero diagonals.
    fn refresh(&mut self, n: usize, a: &[f64]) {
        self.n = n;
        self.offsets.clear();
        for offset in 1 - n as isize..n as isize {
            if diagonal_range(n, offset).any(|i| a[i * n + i.wrapping_add_signed(offset)] != 0.0) {
                self.offsets.push(offset);
            }
        }
        if self.offsets.len() * 4 <= n {
            self.layout = Layout::Diagonals;
            self.values.clear();
            self.values.resize(self.offsets.len() * n, 0.0);
            for (d, &offset) in self.offsets.iter().enumerate() {
                for i in diagonal_range(n, offset) {
                    self.values[d * n + i] = a[i * n + i.wrapping_add_signed(offset)];
                }
            }
        } else {
            self.layout = Layout::Dense;
            self.offsets.clear();
            self.values.clear();
            self.values.extend_from_slice(a);
            self.transposed.resize(n * n, 0.0);
            for i in 0..n {
                for j in 0..n {
                    self.transposed[j * n + i] = a[i * n + j];
                }
            }
        }
    }

    /// How the matrix is stored.
    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// The offsets of the stored diagonals (empty for the dense layout).
    pub fn offsets(&self) -> &[isize] {
        &self.offsets
    }

    /// `out[j] = sum_i prev[i] a(i, j)` (the forward step before the emissions).
    #[inline]
    pub fn forward(&self, prev: &[f64], out: &mut [f64]) {
        let n = self.n;
        out.fill(0.0);
        match self.layout {
            Layout::Dense => add_combination(out, prev, &self.values, n),
            Layout::Diagonals => {
                for (d, &offset) in self.offsets.iter().enumerate() {
                    let r = diagonal_range(n, offset);
                    let to = r.start.wrapping_add_signed(offset)..r.end.wrapping_add_signed(offset);
                    let a = &self.values[d * n + r.start..d * n + r.end];
                    for ((o, &p), &x) in out[to].iter_mut().zip(&prev[r]).zip(a) {
                        *o += p * x;
                    }
                }
            }
        }
    }

    /// `out[i] = sum_j a(i, j) w[j]` (the backward step).
    #[inline]
    pub fn backward(&self, w: &[f64], out: &mut [f64]) {
        let n = self.n;
        out.fill(0.0);
        match self.layout {
            Layout::Dense => add_combination(out, w, &self.transposed, n),
            Layout::Diagonals => {
                for (d, &offset) in self.offsets.iter().enumerate() {
                    let r = diagonal_range(n, offset);
                    let from =
                        r.start.wrapping_add_signed(offset)..r.end.wrapping_add_signed(offset);
                    let a = &self.values[d * n + r.start..d * n + r.end];
                    for ((o, &x), &wj) in out[r].iter_mut().zip(a).zip(&w[from]) {
                        *o += x * wj;
                    }
                }
            }
        }
    }
}

/// The model laid out for the recursions: A as [`Transitions`], B transposed.
///
/// Refreshed in place from a model ([`Tables::refresh`]), so a fit allocates it once.
#[derive(Debug, Clone, Default)]
pub(crate) struct Tables {
    pub n: usize,
    pub m: usize,
    pub end_state: Option<usize>,
    pub pi: Vec<f64>,
    /// The transition matrix.
    pub a: Transitions,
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
        self.a.refresh(n, hmm.a_flat());
        let b = hmm.b_flat();
        self.bt.resize(m * n, 0.0);
        for i in 0..n {
            for v in 0..m {
                self.bt[v * n + i] = b[i * m + v];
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
        tables.a.forward(prev, cur);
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
        tables.a.backward(w, beta);
        for ((g, &a), &bt) in gamma.iter_mut().zip(alpha_t).zip(&*beta) {
            *g = a * bt;
        }
        visitor.gamma(t, gamma);
        std::mem::swap(beta, beta_next);
    }
    visitor.finish();
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A row-major n x n matrix with a_ij = 1 + i + 2j where `keep(i, j)`, 0 elsewhere.
    fn matrix(n: usize, keep: impl Fn(usize, usize) -> bool) -> Vec<f64> {
        (0..n * n)
            .map(|k| {
                let (i, j) = (k / n, k % n);
                if keep(i, j) {
                    (1 + i + 2 * j) as f64
                } else {
                    0.0
                }
            })
            .collect()
    }

    #[test]
    fn both_layouts_multiply_as_the_matrix_does() {
        let n = 13;
        let band = |i: usize, j: usize| j >= i && j <= i + 2;
        // Sub- and super-diagonals, and a dense matrix with one zero column.
        let cases = [
            (matrix(n, band), Layout::Diagonals, vec![0, 1, 2]),
            (
                matrix(n, |i, j| j + 1 >= i && j <= i + 1),
                Layout::Diagonals,
                vec![-1, 0, 1],
            ),
            (matrix(n, |_, j| j != 3), Layout::Dense, vec![]),
        ];
        let x: Vec<f64> = (0..n).map(|k| 0.5 + k as f64 * 0.25).collect();
        for (a, layout, offsets) in cases {
            let mut t = Transitions::default();
            t.refresh(n, &a);
            assert_eq!((t.layout(), t.offsets()), (layout, offsets.as_slice()));
            let (mut forward, mut backward) = (vec![7.0; n], vec![7.0; n]);
            t.forward(&x, &mut forward);
            t.backward(&x, &mut backward);
            for k in 0..n {
                // Small integers times quarters: every sum is exact, whatever its order.
                let column: f64 = (0..n).map(|i| x[i] * a[i * n + k]).sum();
                let row: f64 = (0..n).map(|j| a[k * n + j] * x[j]).sum();
                assert_eq!((forward[k], backward[k]), (column, row), "{layout:?} {k}");
            }
        }
    }

    #[test]
    fn combinations_cover_every_chunk_width() {
        // Widths 1..=19 exercise the chunks of 8, 4, 2 and 1 columns and their mixes.
        for width in 1..20 {
            let rows: Vec<f64> = (0..3 * width).map(|k| k as f64).collect();
            let c = [1.0, -2.0, 0.5];
            let mut out = vec![1.0; width];
            add_combination(&mut out, &c, &rows, width);
            for (k, o) in out.iter().enumerate() {
                let want = 1.0 + k as f64 - 2.0 * (width + k) as f64 + 0.5 * (2 * width + k) as f64;
                assert_eq!(*o, want, "width {width}, column {k}");
            }
        }
    }
}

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

/// Rows added together by the kernels: one pass over the output per four rows.
pub(crate) const BLOCK: usize = 4;

/// Output columns the kernels keep in registers while they add up rows; the tables' rows are
/// padded with zeros to a multiple of it.
pub(crate) const TILE: usize = 8;

/// `acc[k] += c0 x0[k] + c1 x1[k] + c2 x2[k] + c3 x3[k]`, summed left to right: every kernel's
/// sums, in the same order whatever the layout, so that the layouts agree to the bit.
#[inline(always)]
pub(crate) fn axpy4(acc: &mut [f64; TILE], c: &[f64; BLOCK], x: [&[f64; TILE]; BLOCK]) {
    let [c0, c1, c2, c3] = *c;
    let [x0, x1, x2, x3] = x;
    for k in 0..TILE {
        acc[k] += c0 * x0[k] + c1 * x1[k] + c2 * x2[k] + c3 * x3[k];
    }
}

/// [`axpy4`] over rows of any length (all as long as `out`), in the same order.
#[inline]
pub(crate) fn axpy4_rows(out: &mut [f64], c: [f64; BLOCK], rows: [&[f64]; BLOCK]) {
    let len = out.len();
    let [r0, r1, r2, r3] = rows.map(|r| &r[..len]);
    let [c0, c1, c2, c3] = c;
    for ((((o, &x0), &x1), &x2), &x3) in out.iter_mut().zip(r0).zip(r1).zip(r2).zip(r3) {
        *o += c0 * x0 + c1 * x1 + c2 * x2 + c3 * x3;
    }
}

/// N rounded up to whole [`TILE`]s: the length of the padded rows.
pub(crate) fn padded(n: usize) -> usize {
    n.div_ceil(TILE) * TILE
}

/// The rows that can reach one tile of output columns of [`Banded::mul_into`].
#[derive(Debug, Clone, Default)]
struct Tile {
    /// The blocks of [`BLOCK`] rows from the first to the last with a non-zero entry here.
    blocks: std::ops::Range<usize>,
    /// Where their pieces start in [`Banded::panels`].
    panel: usize,
    /// The rows after the last whole block, from the first to the last with a non-zero entry here.
    tail: std::ops::Range<usize>,
    /// Where their pieces start in [`Banded::tail`].
    tail_at: usize,
}

/// A square N x N matrix laid out for `coeffs^T M`, with the columns of each row holding its
/// non-zero entries. A dense one is cut into tiles of [`TILE`] columns (padded with zeros), each
/// with the pieces of the blocks of [`BLOCK`] rows that reach it, whose sums stay in registers; a
/// banded one (a left-right model's) stays row-major, each block of rows added over its band.
#[derive(Debug, Clone, Default)]
pub(crate) struct Banded {
    n: usize,
    lo: Vec<usize>,
    hi: Vec<usize>,
    /// The columns holding every non-zero entry of each block of [`BLOCK`] rows.
    block_lo: Vec<usize>,
    block_hi: Vec<usize>,
    /// Whether the tiles cost at most a quarter more products than the blocks' bands (a dense
    /// matrix): then `tiles`, `panels` and `tail` hold it, otherwise `values` does.
    tiled: bool,
    /// Row-major N x N, when not tiled.
    values: Vec<f64>,
    tiles: Vec<Tile>,
    /// The [`BLOCK`] x [`TILE`] pieces of every tile's blocks, tile after tile.
    panels: Vec<[[f64; TILE]; BLOCK]>,
    /// The pieces of every tile's tail rows, tile after tile.
    tail: Vec<[f64; TILE]>,
}

/// The first to the last of `items` (as a range) for which `hit` holds; empty if none.
fn span(items: std::ops::Range<usize>, hit: impl Fn(usize) -> bool) -> std::ops::Range<usize> {
    match items.clone().find(|&k| hit(k)) {
        None => items.start..items.start,
        Some(first) => first..items.rev().find(|&k| hit(k)).map_or(first, |last| last) + 1,
    }
}

impl Banded {
    /// Refills from the row-major N x N matrix `m`, or from its transpose.
    fn refresh(&mut self, n: usize, m: &[f64], transpose: bool) {
        self.n = n;
        let at = |r: usize, k: usize| {
            if transpose {
                m[k * n + r]
            } else {
                m[r * n + k]
            }
        };
        self.lo.resize(n, 0);
        self.hi.resize(n, 0);
        for r in 0..n {
            let nonzero = span(0..n, |k| at(r, k) != 0.0);
            (self.lo[r], self.hi[r]) = (nonzero.start, nonzero.end);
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
        let whole = blocks * BLOCK;
        let tile_blocks = |start: usize| {
            let reaches = |r: usize| self.lo[r] < start + TILE && self.hi[r] > start;
            let blocks = span(0..blocks, |g| (g * BLOCK..(g + 1) * BLOCK).any(reaches));
            (blocks, span(whole..n, reaches))
        };
        let tiled_width: usize = (0..padded(n))
            .step_by(TILE)
            .map(|start| tile_blocks(start).0.len() * TILE)
            .sum();
        let band_width: usize = (0..blocks)
            .map(|g| self.block_hi[g] - self.block_lo[g])
            .sum();
        self.tiled = tiled_width * 4 <= band_width * 5;
        self.tiles.clear();
        self.panels.clear();
        self.tail.clear();
        if !self.tiled {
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
            return;
        }
        for start in (0..padded(n)).step_by(TILE) {
            let (blocks, tail) = tile_blocks(start);
            let piece = |r: usize| {
                std::array::from_fn(|k| if start + k < n { at(r, start + k) } else { 0.0 })
            };
            self.tiles.push(Tile {
                blocks: blocks.clone(),
                panel: self.panels.len(),
                tail: tail.clone(),
                tail_at: self.tail.len(),
            });
            for g in blocks {
                self.panels
                    .push(std::array::from_fn(|q| piece(g * BLOCK + q)));
            }
            self.tail.extend(tail.map(piece));
        }
    }

    /// Whether it is cut into tiles (dense) rather than row-major (banded).
    #[inline]
    pub fn tiled(&self) -> bool {
        self.tiled
    }

    /// The columns of row `r` outside which it is zero.
    #[inline]
    pub fn range(&self, r: usize) -> std::ops::Range<usize> {
        self.lo[r]..self.hi[r]
    }

    /// `out = coeffs^T M` (`coeffs` of N entries or more, `out` padded): each `out[k]` the sums of
    /// the blocks of rows in order, then the remaining rows' terms one by one. The terms it skips
    /// (zero coefficients, zero pieces) are exact zeros: they would change no bit.
    #[inline]
    pub fn mul_into(&self, coeffs: &[f64], out: &mut [f64]) {
        if self.tiled {
            self.mul_tiles(coeffs, out);
        } else {
            self.mul_rows(coeffs, out);
        }
    }

    /// [`Banded::mul_into`] of a banded matrix: each block of rows added over its band.
    fn mul_rows(&self, coeffs: &[f64], out: &mut [f64]) {
        let n = self.n;
        out.fill(0.0);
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
            axpy4_rows(&mut out[lo..hi], c, block);
        }
        for (r, &c) in coeffs.iter().enumerate().take(n).skip(n / BLOCK * BLOCK) {
            if c == 0.0 {
                continue;
            }
            let (lo, hi) = (self.lo[r], self.hi[r]);
            for (o, &x) in out[lo..hi].iter_mut().zip(rows(r, lo, hi)) {
                *o += c * x;
            }
        }
    }

    /// [`Banded::mul_into`] of a dense matrix, tile by tile.
    fn mul_tiles(&self, coeffs: &[f64], out: &mut [f64]) {
        let n = self.n;
        let (blocks, _) = coeffs[..n].as_chunks::<BLOCK>();
        let tail = &coeffs[n / BLOCK * BLOCK..n];
        let (out, _) = out.as_chunks_mut::<TILE>();
        for (tile, out) in self.tiles.iter().zip(out) {
            let mut acc = [0.0; TILE];
            let panels = &self.panels[tile.panel..tile.panel + tile.blocks.len()];
            for (c, [x0, x1, x2, x3]) in blocks[tile.blocks.clone()].iter().zip(panels) {
                if *c != [0.0; BLOCK] {
                    axpy4(&mut acc, c, [x0, x1, x2, x3]);
                }
            }
            let rows = &self.tail[tile.tail_at..tile.tail_at + tile.tail.len()];
            let first = tile.tail.start - n / BLOCK * BLOCK;
            for (&c, x) in tail[first..first + rows.len()].iter().zip(rows) {
                if c != 0.0 {
                    for (a, &x) in acc.iter_mut().zip(x) {
                        *a += c * x;
                    }
                }
            }
            *out = acc;
        }
    }
}

/// The model laid out for the recursions: A and its transpose as banded matrices, B transposed,
/// every row of N padded with zeros to [`padded`]`(N)` when a matrix is tiled.
///
/// Refreshed in place from a model ([`Tables::refresh`]), so a fit allocates it once.
#[derive(Debug, Clone, Default)]
pub(crate) struct Tables {
    pub n: usize,
    /// The length of a row of alpha, beta, pi and B transposed: [`padded`]`(n)` when A or its
    /// transpose is tiled, else `n`.
    pub stride: usize,
    pub m: usize,
    pub end_state: Option<usize>,
    pub pi: Vec<f64>,
    /// A: `a.range(i)` holds every possible successor of state i.
    pub a: Banded,
    /// A transposed: row j holds the probabilities of moving into j.
    pub at: Banded,
    /// B transposed, M x stride: `bt[v * stride + i] = b_i(v)`, so one symbol's column is contiguous.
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
        self.a.refresh(n, hmm.a_flat(), false);
        self.at.refresh(n, hmm.a_flat(), true);
        // Only tiles need the padding: a banded model's rows stay N long.
        let stride = if self.a.tiled() || self.at.tiled() {
            padded(n)
        } else {
            n
        };
        self.n = n;
        self.stride = stride;
        self.m = m;
        self.end_state = hmm.end_state();
        self.pi.clear();
        self.pi.extend_from_slice(hmm.pi());
        self.pi.resize(stride, 0.0);
        self.bt.clear();
        self.bt.resize(m * stride, 0.0);
        for (i, row) in hmm.b_flat().chunks_exact(m).enumerate() {
            for (column, &b) in self.bt.chunks_exact_mut(stride).zip(row) {
                column[i] = b;
            }
        }
    }

    /// The emission probabilities of symbol `v` in every state (padded).
    #[inline]
    pub fn b_col(&self, v: usize) -> &[f64] {
        &self.bt[v * self.stride..(v + 1) * self.stride]
    }
}

/// Scales `row` (padded) so that its first `n` entries sum to 1, storing c = 1 / sum in `scale`;
/// returns log(sum).
#[inline]
fn normalise(
    row: &mut [f64],
    n: usize,
    scale: &mut f64,
    position: usize,
) -> Result<f64, ScoreError> {
    let row = &mut row[..n];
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

/// Scaled forward pass over `obs` (symbols already checked). Fills `alpha` (T rows of
/// `tables.stride`, each row's first N entries summing to 1, the padding zero) and `scale` (c_t);
/// returns log P(O) (ending in the end state, if any).
pub(crate) fn forward(
    tables: &Tables,
    obs: &[usize],
    alpha: &mut [f64],
    scale: &mut [f64],
) -> Result<f64, ScoreError> {
    let (n, stride) = (tables.n, tables.stride);
    let len = obs.len();
    debug_assert!(alpha.len() >= len * stride && scale.len() >= len);
    let last = len - 1;
    let restrict_end = |row: &mut [f64]| {
        if let Some(e) = tables.end_state {
            let keep = row[e];
            row.fill(0.0);
            row[e] = keep;
        }
    };
    let first = &mut alpha[..stride];
    for ((out, &p), &b) in first.iter_mut().zip(&tables.pi).zip(tables.b_col(obs[0])) {
        *out = p * b;
    }
    if last == 0 {
        restrict_end(first);
    }
    let mut log_likelihood = normalise(first, n, &mut scale[0], 0)?;
    for t in 1..len {
        let (done, rest) = alpha.split_at_mut(t * stride);
        let prev = &done[(t - 1) * stride..];
        let cur = &mut rest[..stride];
        tables.a.mul_into(prev, cur);
        for (out, &b) in cur.iter_mut().zip(tables.b_col(obs[t])) {
            *out *= b;
        }
        if t == last {
            restrict_end(cur);
        }
        log_likelihood += normalise(cur, n, &mut scale[t], t)?;
    }
    Ok(log_likelihood)
}

/// Buffers for one backward pass: two beta rows, the weights w and gamma (padded).
#[derive(Debug, Clone, Default)]
pub(crate) struct BackwardScratch {
    beta: Vec<f64>,
    beta_next: Vec<f64>,
    w: Vec<f64>,
    gamma: Vec<f64>,
}

impl BackwardScratch {
    fn prepare(&mut self, stride: usize) {
        self.beta.resize(stride, 0.0);
        self.beta_next.resize(stride, 0.0);
        self.w.resize(stride, 0.0);
        self.gamma.resize(stride, 0.0);
    }
}

/// What the backward pass hands out at each step t, from the last to the first.
pub(crate) trait BackwardVisitor {
    /// `gamma_t` = P(state at t | O) (N entries).
    fn gamma(&mut self, t: usize, gamma: &[f64]);
    /// The transition weights between t and t+1: xi_t(i, j) = alpha_hat_t(i) a_ij w(j) (padded).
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
    let (n, stride) = (tables.n, tables.stride);
    let len = obs.len();
    scratch.prepare(stride);
    let BackwardScratch {
        beta,
        beta_next,
        w,
        gamma,
    } = scratch;
    beta_next.fill(0.0);
    match tables.end_state {
        Some(e) => beta_next[e] = 1.0,
        None => beta_next[..n].fill(1.0),
    }
    // gamma_{T-1} = alpha_hat_{T-1} (beta_hat = 1, or the indicator of the end state, which
    // alpha_hat is already restricted to).
    visitor.gamma(len - 1, &alpha[(len - 1) * stride..][..n]);
    for t in (0..len - 1).rev() {
        let c = scale[t + 1];
        for ((wj, &b), &bn) in w.iter_mut().zip(tables.b_col(obs[t + 1])).zip(&*beta_next) {
            *wj = c * b * bn;
        }
        let alpha_t = &alpha[t * stride..(t + 1) * stride];
        visitor.transition(t, w);
        tables.at.mul_into(w, beta);
        for ((g, &a), &bt) in gamma.iter_mut().zip(alpha_t).zip(&*beta) {
            *g = a * bt;
        }
        visitor.gamma(t, &gamma[..n]);
        std::mem::swap(beta, beta_next);
    }
    visitor.finish();
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fixed pseudo-random N x N matrix with entries in (0, 1]; with `band`, zero except on the
    /// diagonal and the `band` columns right of it (a left-right model's A).
    fn matrix(n: usize, band: Option<usize>) -> Vec<f64> {
        let mut x = 0x9e37_79b9_7f4a_7c15_u64;
        (0..n * n)
            .map(|e| {
                x = x
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                let value = ((x >> 11) as f64 + 1.0) / (1u64 << 53) as f64;
                let (r, k) = (e / n, e % n);
                match band {
                    Some(b) if k < r || k > r + b => 0.0,
                    _ => value,
                }
            })
            .collect()
    }

    /// `coeffs^T M` written out in the order [`Banded::mul_into`] documents: per column the sums
    /// of the blocks of four rows in order, then the rows after the last whole block.
    fn reference(n: usize, m: &[f64], coeffs: &[f64]) -> Vec<f64> {
        let x = |r: usize, k: usize| coeffs[r] * m[r * n + k];
        (0..n)
            .map(|k| {
                let mut sum = 0.0;
                for r in (0..n / BLOCK * BLOCK).step_by(BLOCK) {
                    sum += x(r, k) + x(r + 1, k) + x(r + 2, k) + x(r + 3, k);
                }
                for r in n / BLOCK * BLOCK..n {
                    sum += x(r, k);
                }
                sum
            })
            .collect()
    }

    #[test]
    fn both_layouts_give_the_documented_sums_to_the_bit() {
        for (n, band, tiled) in [
            (20, None, true),
            (23, None, true),
            (21, Some(2), false),
            (119, Some(2), false),
        ] {
            let m = matrix(n, band);
            let transposed: Vec<f64> = (0..n * n).map(|e| m[(e % n) * n + e / n]).collect();
            // Zero coefficients (a whole block of them too), as early in a left-right sequence.
            let coeffs: Vec<f64> = (0..n)
                .map(|r| {
                    if r % 5 == 0 || (4..8).contains(&r) {
                        0.0
                    } else {
                        1.0 / (1.0 + r as f64)
                    }
                })
                .collect();
            for (layout, transpose) in [(&m, false), (&transposed, true)] {
                let mut banded = Banded::default();
                banded.refresh(n, &m, transpose);
                assert_eq!(banded.tiled(), tiled, "n = {n}, band {band:?}");
                let mut out = vec![f64::NAN; padded(n)];
                banded.mul_into(&coeffs, &mut out);
                let expected = reference(n, layout, &coeffs);
                for (k, (got, want)) in out.iter().zip(&expected).enumerate() {
                    assert_eq!(got.to_bits(), want.to_bits(), "n = {n}, column {k}");
                }
                if tiled {
                    assert!(out[n..].iter().all(|&x| x == 0.0), "padding of n = {n}");
                }
            }
        }
    }
}

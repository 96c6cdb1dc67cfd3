//! Learning: multi-sequence Baum-Welch, each iteration an E-step (every sequence of its own length,
//! the expected counts summed), an M-step (rows as their counts normalised; structural zeros and
//! unvisited rows kept, B optionally floored) and the convergence monitor, as in hmmlearn.

use super::forward_backward::{
    BLOCK, BackwardScratch, BackwardVisitor, ScoreError, TILE, Tables, axpy4, axpy4_rows, backward,
    check_symbols, forward,
};
use super::model::Hmm;

/// How to fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// At most this many re-estimations.
    pub max_iterations: usize,
    /// Stop once the total log-likelihood changes by at most this fraction of its magnitude from
    /// one iteration to the next; `None` runs exactly `max_iterations`.
    pub tolerance: Option<f64>,
    /// After each re-estimation, raise every b_i(v) below this to it and renormalise the row;
    /// must be below 1 / n_symbols. `None`: no floor.
    pub b_floor: Option<f64>,
}

impl Default for FitOptions {
    /// The learner's defaults: 100 iterations, relative tolerance 1e-6, b floored at 1e-4.
    fn default() -> Self {
        FitOptions {
            max_iterations: 100,
            tolerance: Some(1e-6),
            b_floor: Some(1e-4),
        }
    }
}

impl FitOptions {
    /// Textbook Baum-Welch as hmmlearn runs it: exactly `iterations` re-estimations, no floor, no
    /// prior, no early stop.
    pub fn textbook(iterations: usize) -> Self {
        FitOptions {
            max_iterations: iterations,
            tolerance: None,
            b_floor: None,
        }
    }
}

/// What a fit did.
#[derive(Debug, Clone, PartialEq)]
pub struct FitReport {
    /// The number of re-estimations applied to the model.
    pub iterations: usize,
    /// `log_likelihoods[k]`: the total log-likelihood of all sequences under the model before
    /// re-estimation k (the E-step of iteration k), as hmmlearn's monitor records it.
    pub log_likelihoods: Vec<f64>,
    /// Whether the tolerance stopped the fit before `max_iterations`.
    pub converged: bool,
}

/// Why a fit failed. The model is left unchanged.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FitError {
    /// No sequences were given.
    #[error("no sequences to fit")]
    NoSequences,
    /// A sequence is empty, has a symbol out of range or has probability zero under the model.
    #[error("sequence {index}: {source}")]
    Sequence {
        /// The sequence (0-based).
        index: usize,
        /// What is wrong with it.
        source: ScoreError,
    },
    /// An option is out of range.
    #[error("fit options: {0}")]
    Options(String),
}

/// Expected counts summed over sequences.
#[derive(Debug, Clone, Default)]
struct Counts {
    /// sum_r gamma^r_0(i).
    pi: Vec<f64>,
    /// N x stride: sum_r sum_t alpha_t(i) w_{t+1}(j); times a_ij it is the expected number of
    /// i -> j moves (where a_ij = 0 it holds whatever its tile added: times 0, it counts nothing).
    trans: Vec<f64>,
    /// M x N: `emit[v * n + i]` = expected number of times state i emits v.
    emit: Vec<f64>,
    /// The total log-likelihood.
    log_likelihood: f64,
}

impl Counts {
    fn reset(&mut self, n: usize, stride: usize, m: usize) {
        for (buffer, len) in [
            (&mut self.pi, n),
            (&mut self.trans, n * stride),
            (&mut self.emit, m * n),
        ] {
            buffer.clear();
            buffer.resize(len, 0.0);
        }
        self.log_likelihood = 0.0;
    }

    fn add(&mut self, other: &Counts) {
        for (mine, theirs) in [
            (&mut self.pi, &other.pi),
            (&mut self.trans, &other.trans),
            (&mut self.emit, &other.emit),
        ] {
            for (x, y) in mine.iter_mut().zip(theirs) {
                *x += y;
            }
        }
        self.log_likelihood += other.log_likelihood;
    }
}

/// The buffers of one worker: forward variables of its longest sequence and its counts.
#[derive(Debug, Clone, Default)]
struct Worker {
    alpha: Vec<f64>,
    scale: Vec<f64>,
    backward: BackwardScratch,
    transitions: Transitions,
    counts: Counts,
    /// The indices of the sequences this worker handles, in order.
    sequences: Vec<usize>,
}

/// Steps of transition weights kept before they are added to the counts: a multiple of
/// [`BLOCK`], small enough for the weights to stay in the first-level cache (N = 20: 11 KiB).
const CHUNK: usize = 32;

/// The transition weights of up to [`CHUNK`] steps, in the order the backward pass visits them,
/// added to the transition counts in groups of [`BLOCK`] steps when full and when the pass ends.
#[derive(Debug, Clone, Default)]
struct Transitions {
    /// The steps kept so far.
    used: usize,
    /// Whether A is tiled (dense): the weights are then kept per tile of columns.
    tiled: bool,
    /// `alpha[i * CHUNK + u]` = alpha_hat_t(i) of the u-th step kept: steps contiguous.
    alpha: Vec<f64>,
    /// Tiled: `w[(k * CHUNK + u) * TILE + q]` = w_{t+1}(k TILE + q), steps contiguous per tile;
    /// otherwise `w[u * stride + j]` = w_{t+1}(j), one padded row a step.
    w: Vec<f64>,
}

impl Transitions {
    /// Room for the steps of a model of these tables, none kept.
    fn prepare(&mut self, tables: &Tables) {
        self.used = 0;
        self.tiled = tables.a.tiled();
        self.alpha.resize(tables.n * CHUNK, 0.0);
        self.w.resize(tables.stride * CHUNK, 0.0);
    }

    /// Keeps a step's alpha_hat_t (N entries) and weights w_{t+1} (padded); adds the chunk to
    /// `trans` when it is full.
    #[inline]
    fn keep(&mut self, tables: &Tables, alpha: &[f64], w: &[f64], trans: &mut [f64]) {
        let u = self.used;
        for (column, &a) in self.alpha[u..].iter_mut().step_by(CHUNK).zip(alpha) {
            *column = a;
        }
        if self.tiled {
            for (k, tile) in w.chunks_exact(TILE).enumerate() {
                self.w[(k * CHUNK + u) * TILE..(k * CHUNK + u + 1) * TILE].copy_from_slice(tile);
            }
        } else {
            self.w[u * w.len()..(u + 1) * w.len()].copy_from_slice(w);
        }
        self.used += 1;
        if self.used == CHUNK {
            self.flush(tables, trans);
        }
    }

    /// Adds the steps kept to `trans`, the last group of [`BLOCK`] completed by zero steps.
    fn flush(&mut self, tables: &Tables, trans: &mut [f64]) {
        let (used, steps, stride) = (self.used, self.used.div_ceil(BLOCK) * BLOCK, tables.stride);
        for i in 0..tables.n {
            self.alpha[i * CHUNK + used..i * CHUNK + steps].fill(0.0);
        }
        if self.tiled {
            for k in 0..stride / TILE {
                self.w[(k * CHUNK + used) * TILE..(k * CHUNK + steps) * TILE].fill(0.0);
            }
            self.add_to(tables, steps / BLOCK, trans);
        } else {
            self.w[used * stride..steps * stride].fill(0.0);
            self.add_band(tables, steps / BLOCK, trans);
        }
        self.used = 0;
    }

    /// trans[i][j] += sum_u alpha_u(i) w_u(j) within A's band, group of [`BLOCK`] steps after
    /// group, skipping a row whose four coefficients are zero.
    fn add_band(&self, tables: &Tables, groups: usize, trans: &mut [f64]) {
        let (n, stride) = (tables.n, tables.stride);
        for g in 0..groups {
            let w = &self.w[g * BLOCK * stride..(g + 1) * BLOCK * stride];
            for i in 0..n {
                let at = i * CHUNK + g * BLOCK;
                let c = [0, 1, 2, 3].map(|s| self.alpha[at + s]);
                if c == [0.0; BLOCK] {
                    continue;
                }
                let range = tables.a.range(i);
                let rows =
                    [0, 1, 2, 3].map(|s| &w[s * stride + range.start..s * stride + range.end]);
                axpy4_rows(
                    &mut trans[i * stride + range.start..i * stride + range.end],
                    c,
                    rows,
                );
            }
        }
    }

    /// trans[i][j] += sum_u alpha_u(i) w_u(j) of a tiled A over the tiles of columns that hold its band, in
    /// groups of [`BLOCK`] steps in visiting order (the order every layout of this sum keeps),
    /// two rows at a time with their sums in registers.
    fn add_to(&self, tables: &Tables, groups: usize, trans: &mut [f64]) {
        let (n, stride) = (tables.n, tables.stride);
        for i in (0..n).step_by(2) {
            let range = tables.a.range(i);
            if i + 1 < n {
                let next = tables.a.range(i + 1);
                let tiles =
                    range.start.min(next.start) / TILE..range.end.max(next.end).div_ceil(TILE);
                self.add_rows::<2>(i, tiles, groups, stride, trans);
            } else {
                let tiles = range.start / TILE..range.end.div_ceil(TILE);
                self.add_rows::<1>(i, tiles, groups, stride, trans);
            }
        }
    }

    /// [`Transitions::add_to`] for the `R` rows from `i`, over the tiles of columns `tiles`.
    #[inline(always)]
    fn add_rows<const R: usize>(
        &self,
        i: usize,
        tiles: std::ops::Range<usize>,
        groups: usize,
        stride: usize,
        trans: &mut [f64],
    ) {
        let steps = groups * BLOCK;
        let coeffs: [&[[f64; BLOCK]]; R] = std::array::from_fn(|r| {
            self.alpha[(i + r) * CHUNK..(i + r) * CHUNK + steps]
                .as_chunks()
                .0
        });
        for k in tiles {
            let (w, _) = self.w[k * CHUNK * TILE..(k * CHUNK + steps) * TILE].as_chunks::<TILE>();
            let (groups, _) = w.as_chunks::<BLOCK>();
            let at = |r: usize| (i + r) * stride + k * TILE;
            let mut acc: [[f64; TILE]; R] = std::array::from_fn(|r| {
                let mut tile = [0.0; TILE];
                tile.copy_from_slice(&trans[at(r)..at(r) + TILE]);
                tile
            });
            for (g, [x0, x1, x2, x3]) in groups.iter().enumerate() {
                for (acc, c) in acc.iter_mut().zip(coeffs) {
                    axpy4(acc, &c[g], [x0, x1, x2, x3]);
                }
            }
            for (r, acc) in acc.iter().enumerate() {
                trans[at(r)..at(r) + TILE].copy_from_slice(acc);
            }
        }
    }
}

/// The backward visitor of the E-step: adds gamma to the emission and start counts, and keeps the
/// transition weights for the transition counts, added when the pass ends.
struct Accumulate<'a> {
    tables: &'a Tables,
    obs: &'a [usize],
    alpha: &'a [f64],
    counts: &'a mut Counts,
    transitions: &'a mut Transitions,
}

impl BackwardVisitor for Accumulate<'_> {
    #[inline]
    fn gamma(&mut self, t: usize, gamma: &[f64]) {
        let n = self.tables.n;
        let v = self.obs[t];
        for (e, &g) in self.counts.emit[v * n..(v + 1) * n].iter_mut().zip(gamma) {
            *e += g;
        }
        if t == 0 {
            for (p, &g) in self.counts.pi.iter_mut().zip(gamma) {
                *p += g;
            }
        }
    }

    #[inline]
    fn transition(&mut self, t: usize, w: &[f64]) {
        let (n, stride) = (self.tables.n, self.tables.stride);
        let alpha = &self.alpha[t * stride..t * stride + n];
        self.transitions
            .keep(self.tables, alpha, w, &mut self.counts.trans);
    }

    fn finish(&mut self) {
        self.transitions.flush(self.tables, &mut self.counts.trans);
    }
}

impl Worker {
    /// The E-step over this worker's sequences; stops at the first failing one.
    fn e_step(&mut self, tables: &Tables, sequences: &[Vec<usize>]) -> Result<(), FitError> {
        let stride = tables.stride;
        self.counts.reset(tables.n, stride, tables.m);
        // Each sequence's flush leaves it empty again.
        self.transitions.prepare(tables);
        for &index in &self.sequences {
            let obs = &sequences[index];
            let len = obs.len();
            if self.alpha.len() < len * stride {
                self.alpha.resize(len * stride, 0.0);
            }
            if self.scale.len() < len {
                self.scale.resize(len, 0.0);
            }
            let log_likelihood = forward(tables, obs, &mut self.alpha, &mut self.scale)
                .map_err(|source| FitError::Sequence { index, source })?;
            self.counts.log_likelihood += log_likelihood;
            backward(
                tables,
                obs,
                &self.alpha,
                &self.scale,
                &mut self.backward,
                &mut Accumulate {
                    tables,
                    obs,
                    alpha: &self.alpha,
                    counts: &mut self.counts,
                    transitions: &mut self.transitions,
                },
            );
        }
        Ok(())
    }
}

/// A move between two workers: sequence `give` (an index into `from`'s list) to `to`, and if
/// `take` is set, `to`'s sequence `take` to `from`.
#[derive(Debug, Clone, Copy)]
struct Rebalance {
    from: usize,
    to: usize,
    give: usize,
    take: Option<usize>,
}

/// Preallocated buffers for [`fit_with`], reused across iterations and fits (nothing is allocated
/// per iteration once they have grown to the longest sequence).
#[derive(Debug, Clone)]
pub struct FitWorkspace {
    tables: Tables,
    workers: Vec<Worker>,
}

impl Default for FitWorkspace {
    /// A single-threaded workspace, what [`fit`] uses.
    fn default() -> Self {
        FitWorkspace::with_threads(1)
    }
}

impl FitWorkspace {
    /// A workspace whose E-step runs on `threads` threads (at least 1; sequences are divided
    /// between them by length, deterministically, so results do not depend on timing).
    pub fn with_threads(threads: usize) -> Self {
        FitWorkspace {
            tables: Tables::default(),
            workers: vec![Worker::default(); threads.max(1)],
        }
    }

    /// The number of threads of the E-step.
    pub fn threads(&self) -> usize {
        self.workers.len()
    }

    /// Deals the sequences to the workers: longest first, each to the least-loaded worker; then,
    /// while moving one sequence from the busiest worker to another or swapping two between them
    /// lowers the busiest's load (and the other stays below it), the best such move.
    fn assign(&mut self, sequences: &[Vec<usize>]) {
        let mut order: Vec<usize> = (0..sequences.len()).collect();
        order.sort_by_key(|&k| std::cmp::Reverse(sequences[k].len()));
        let mut load = vec![0usize; self.workers.len()];
        for worker in &mut self.workers {
            worker.sequences.clear();
        }
        for k in order {
            let (w, _) = load
                .iter()
                .enumerate()
                .min_by_key(|(_, l)| **l)
                .unwrap_or((0, &0));
            load[w] += sequences[k].len();
            self.workers[w].sequences.push(k);
        }
        // Each move lowers the busiest load without raising another to it: the sorted loads
        // decrease, so this ends.
        while let Some(better) = self.best_move(sequences, &load) {
            let Rebalance {
                from,
                to,
                give,
                take,
            } = better;
            let moved = self.workers[from].sequences.swap_remove(give);
            load[from] -= sequences[moved].len();
            load[to] += sequences[moved].len();
            if let Some(take) = take {
                let back = self.workers[to].sequences.swap_remove(take);
                load[to] -= sequences[back].len();
                load[from] += sequences[back].len();
                self.workers[from].sequences.push(back);
            }
            self.workers[to].sequences.push(moved);
        }
        for worker in &mut self.workers {
            worker.sequences.sort_unstable();
        }
    }

    /// The move of [`FitWorkspace::assign`] that leaves the busiest worker and the other the
    /// smallest larger load of the two, if it is below the busiest's load now.
    fn best_move(&self, sequences: &[Vec<usize>], load: &[usize]) -> Option<Rebalance> {
        let (from, &busiest) = load
            .iter()
            .enumerate()
            .max_by_key(|&(w, l)| (*l, std::cmp::Reverse(w)))?;
        let len = |k: usize| sequences[k].len();
        let mut best: Option<(usize, Rebalance)> = None;
        for (to, other) in self
            .workers
            .iter()
            .enumerate()
            .filter(|&(to, _)| to != from)
        {
            for (give, &g) in self.workers[from].sequences.iter().enumerate() {
                let takes = std::iter::once(None).chain((0..other.sequences.len()).map(Some));
                for take in takes {
                    let back = take.map_or(0, |t| len(other.sequences[t]));
                    let (mine, theirs) = (busiest - len(g) + back, load[to] + len(g) - back);
                    let worst = mine.max(theirs);
                    if worst < busiest && best.as_ref().is_none_or(|(b, _)| worst < *b) {
                        best = Some((
                            worst,
                            Rebalance {
                                from,
                                to,
                                give,
                                take,
                            },
                        ));
                    }
                }
            }
        }
        best.map(|(_, rebalance)| rebalance)
    }

    /// The E-step over all sequences: the summed counts end up in `workers[0].counts`.
    fn e_step(&mut self, hmm: &Hmm, sequences: &[Vec<usize>]) -> Result<f64, FitError> {
        self.tables.refresh(hmm);
        let tables = &self.tables;
        let results: Vec<Result<(), FitError>> = if self.workers.len() == 1 {
            vec![self.workers[0].e_step(tables, sequences)]
        } else {
            // Worker 0 on the calling thread, the others on their own.
            let (first, rest) = self.workers.split_at_mut(1);
            std::thread::scope(|scope| {
                let handles: Vec<_> = rest
                    .iter_mut()
                    .map(|worker| scope.spawn(move || worker.e_step(tables, sequences)))
                    .collect();
                let mut results = vec![first[0].e_step(tables, sequences)];
                results.extend(handles.into_iter().map(|h| match h.join() {
                    Ok(result) => result,
                    Err(panic) => std::panic::resume_unwind(panic),
                }));
                results
            })
        };
        // The lowest failing sequence, whichever worker had it.
        let failure = results
            .into_iter()
            .filter_map(Result::err)
            .min_by_key(|e| match e {
                FitError::Sequence { index, .. } => *index,
                _ => usize::MAX,
            });
        if let Some(error) = failure {
            return Err(error);
        }
        let (first, rest) = self.workers.split_at_mut(1);
        for worker in rest {
            first[0].counts.add(&worker.counts);
        }
        Ok(first[0].counts.log_likelihood)
    }

    /// The M-step from the counts of the last E-step.
    fn m_step(&self, hmm: &mut Hmm, b_floor: Option<f64>) {
        let (n, m) = (hmm.n_states(), hmm.n_symbols());
        let stride = self.tables.stride;
        let counts = &self.workers[0].counts;
        let (pi, a, b) = hmm.parts_mut();
        normalise_or_keep(pi, |k, _| counts.pi[k]);
        for i in 0..n {
            let trans = &counts.trans[i * stride..i * stride + n];
            // The expected number of i -> j moves is a_ij * trans_ij, from the old a_ij.
            normalise_or_keep(&mut a[i * n..(i + 1) * n], |j, old| old * trans[j]);
        }
        for i in 0..n {
            let row = &mut b[i * m..(i + 1) * m];
            if normalise_or_keep(row, |v, _| counts.emit[v * n + i])
                && let Some(floor) = b_floor
            {
                for p in row.iter_mut() {
                    *p = p.max(floor);
                }
                let sum: f64 = row.iter().sum();
                for p in row.iter_mut() {
                    *p /= sum;
                }
            }
        }
    }
}

/// Replaces `row[k]` by `expected(k, row[k])` normalised to sum 1, unless the expected counts sum
/// to (nearly) zero (a state no sequence visits): then `row` keeps its values. Returns whether it
/// was replaced.
fn normalise_or_keep(row: &mut [f64], expected: impl Fn(usize, f64) -> f64) -> bool {
    let sum: f64 = row.iter().enumerate().map(|(k, &p)| expected(k, p)).sum();
    if !(sum >= f64::MIN_POSITIVE && sum.is_finite()) {
        return false;
    }
    for (k, p) in row.iter_mut().enumerate() {
        *p = expected(k, *p) / sum;
    }
    true
}

fn check(hmm: &Hmm, sequences: &[Vec<usize>], options: &FitOptions) -> Result<(), FitError> {
    if sequences.is_empty() {
        return Err(FitError::NoSequences);
    }
    for (index, obs) in sequences.iter().enumerate() {
        check_symbols(obs, hmm.n_symbols())
            .map_err(|source| FitError::Sequence { index, source })?;
    }
    if let Some(tol) = options.tolerance
        && !(tol.is_finite() && tol >= 0.0)
    {
        return Err(FitError::Options(format!(
            "tolerance is {tol}; it must be finite and >= 0"
        )));
    }
    if let Some(floor) = options.b_floor
        && !(floor.is_finite() && floor >= 0.0 && floor * (hmm.n_symbols() as f64) < 1.0)
    {
        return Err(FitError::Options(format!(
            "b_floor is {floor}; it must be >= 0 and below 1 / n_symbols = {}",
            1.0 / hmm.n_symbols() as f64
        )));
    }
    Ok(())
}

/// Fits `hmm` to `sequences` by Baum-Welch (see the module documentation), on the calling thread
/// (training shares the machine with the control loop; [`FitWorkspace::with_threads`] and
/// [`fit_with`] spread the E-step over more threads). On error the model is unchanged.
pub fn fit(
    hmm: &mut Hmm,
    sequences: &[Vec<usize>],
    options: &FitOptions,
) -> Result<FitReport, FitError> {
    fit_with(hmm, sequences, options, &mut FitWorkspace::default())
}

/// [`fit`] in a caller's workspace (reuse it to fit repeatedly without allocating).
pub fn fit_with(
    hmm: &mut Hmm,
    sequences: &[Vec<usize>],
    options: &FitOptions,
    workspace: &mut FitWorkspace,
) -> Result<FitReport, FitError> {
    check(hmm, sequences, options)?;
    workspace.assign(sequences);
    let mut model = hmm.clone();
    let mut report = FitReport {
        iterations: 0,
        log_likelihoods: Vec::with_capacity(options.max_iterations),
        converged: false,
    };
    for _ in 0..options.max_iterations {
        let log_likelihood = workspace.e_step(&model, sequences)?;
        workspace.m_step(&mut model, options.b_floor);
        report.iterations += 1;
        if monitor(&mut report, log_likelihood, options.tolerance) {
            break;
        }
    }
    *hmm = model;
    Ok(report)
}

/// The convergence monitor (hmmlearn's): records the log-likelihood of the E-step just run and
/// says whether it changed by at most `tolerance` times its magnitude since the previous one.
fn monitor(report: &mut FitReport, log_likelihood: f64, tolerance: Option<f64>) -> bool {
    if let (Some(tol), Some(&previous)) = (tolerance, report.log_likelihoods.last())
        && (log_likelihood - previous).abs() <= tol * previous.abs()
    {
        report.converged = true;
    }
    report.log_likelihoods.push(log_likelihood);
    report.converged
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The symbols each worker carries after [`FitWorkspace::assign`], checking that every
    /// sequence went to exactly one worker.
    fn loads(threads: usize, lengths: &[usize]) -> Vec<usize> {
        let sequences: Vec<Vec<usize>> = lengths.iter().map(|&n| vec![0; n]).collect();
        let mut workspace = FitWorkspace::with_threads(threads);
        workspace.assign(&sequences);
        let mut dealt: Vec<usize> = workspace
            .workers
            .iter()
            .flat_map(|w| w.sequences.iter().copied())
            .collect();
        dealt.sort_unstable();
        assert_eq!(dealt, (0..lengths.len()).collect::<Vec<_>>());
        let mut loads: Vec<usize> = (workspace.workers.iter())
            .map(|w| w.sequences.iter().map(|&k| lengths[k]).sum())
            .collect();
        loads.sort_unstable();
        loads
    }

    #[test]
    fn two_workers_get_the_best_split_of_the_bench_sequences() {
        // Any two of them sum to at most 7,400 < 17,000 / 2 and any three to at least 9,600: the
        // best split is the three shortest against the two longest (longest-first alone gives
        // 10,000 and 7,000).
        assert_eq!(loads(2, &[3000, 3200, 3400, 3600, 3800]), [7400, 9600]);
        assert_eq!(loads(1, &[3000, 3200, 3400]), [9600]);
        // Three workers, 20 symbols: no worker can stay at 7 (a 5 would need a 2), 8 is possible.
        assert_eq!(loads(3, &[5, 5, 4, 3, 3]).last(), Some(&8));
    }
}

//! The codebook stage: a one-dimensional Lloyd quantiser per joint. A cell of a sorted codebook is
//! a contiguous run of the sorted samples (bounds by binary search over the midpoints, sums from
//! prefix sums), so an iteration costs O(N log M) for N codewords and M samples.

use serde::{Deserialize, Serialize};

/// A sorted codebook: strictly increasing, finite codewords.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Vec<f64>", into = "Vec<f64>")]
pub struct Codebook {
    codewords: Vec<f64>,
}

/// A codebook that cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CodebookError {
    /// No codeword.
    #[error("a codebook needs at least one codeword")]
    Empty,
    /// Codewords not finite or not strictly increasing.
    #[error("codewords must be finite and strictly increasing (codeword {0})")]
    NotSorted(usize),
    /// More codewords than distinct sample values.
    #[error("codebook of {size} codewords is larger than the {distinct} distinct sample values")]
    TooLarge {
        /// Requested size.
        size: usize,
        /// Distinct values among the samples.
        distinct: usize,
    },
}

impl TryFrom<Vec<f64>> for Codebook {
    type Error = CodebookError;
    fn try_from(codewords: Vec<f64>) -> Result<Self, Self::Error> {
        Codebook::new(codewords)
    }
}

impl From<Codebook> for Vec<f64> {
    fn from(codebook: Codebook) -> Self {
        codebook.codewords
    }
}

impl Codebook {
    /// A codebook from strictly increasing finite codewords.
    pub fn new(codewords: Vec<f64>) -> Result<Codebook, CodebookError> {
        if codewords.is_empty() {
            return Err(CodebookError::Empty);
        }
        for (j, &c) in codewords.iter().enumerate() {
            if !c.is_finite() || (j > 0 && c <= codewords[j - 1]) {
                return Err(CodebookError::NotSorted(j));
            }
        }
        Ok(Codebook { codewords })
    }

    /// The codewords, increasing.
    pub fn codewords(&self) -> &[f64] {
        &self.codewords
    }

    /// Number of codewords.
    pub fn len(&self) -> usize {
        self.codewords.len()
    }

    /// Always false (a codebook has at least one codeword).
    pub fn is_empty(&self) -> bool {
        self.codewords.is_empty()
    }

    /// Index of the nearest codeword (binary search over the midpoints; a tie goes to the lower).
    pub fn nearest(&self, x: f64) -> usize {
        let c = &self.codewords;
        // Number of midpoints strictly below x.
        let (mut lo, mut hi) = (0, c.len() - 1);
        while lo < hi {
            let mid = (lo + hi) / 2;
            if 0.5 * (c[mid] + c[mid + 1]) < x {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        lo
    }
}

/// What a Lloyd run did.
#[derive(Debug, Clone, PartialEq)]
pub struct LloydReport {
    /// Iterations run (assignment steps).
    pub iterations: usize,
    /// Mean squared quantisation error of the result (rad^2).
    pub distortion: f64,
    /// Whether a stopping rule fired before the iteration limit.
    pub converged: bool,
    /// Empty cells re-seeded.
    pub reseeds: usize,
}

impl LloydReport {
    /// RMS quantisation error (rad).
    pub fn rms(&self) -> f64 {
        self.distortion.sqrt()
    }
}

/// Samples prepared for quantisation: sorted, with prefix sums of the centred values.
#[derive(Debug, Clone)]
pub struct Samples {
    x: Vec<f64>,
    mean: f64,
    s1: Vec<f64>,
    s2: Vec<f64>,
    distinct: usize,
}

impl Samples {
    /// Sorts the (finite) samples and precomputes what Lloyd needs.
    pub fn new(mut x: Vec<f64>) -> Samples {
        x.sort_by(f64::total_cmp);
        let mean = if x.is_empty() {
            0.0
        } else {
            x.iter().sum::<f64>() / x.len() as f64
        };
        let mut s1 = Vec::with_capacity(x.len() + 1);
        let mut s2 = Vec::with_capacity(x.len() + 1);
        let (mut a, mut b) = (0.0, 0.0);
        s1.push(0.0);
        s2.push(0.0);
        for &v in &x {
            let y = v - mean;
            a += y;
            b += y * y;
            s1.push(a);
            s2.push(b);
        }
        let distinct = x.windows(2).filter(|w| w[1] != w[0]).count() + usize::from(!x.is_empty());
        Samples {
            x,
            mean,
            s1,
            s2,
            distinct,
        }
    }

    /// Number of distinct values.
    pub fn distinct(&self) -> usize {
        self.distinct
    }

    /// Smallest minus largest value (0 when empty).
    pub fn range(&self) -> f64 {
        match (self.x.first(), self.x.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }

    /// Squared error of cell `[a, b)` around centred codeword `y`.
    #[inline]
    fn cell_error(&self, a: usize, b: usize, y: f64) -> f64 {
        let n = (b - a) as f64;
        let s1 = self.s1[b] - self.s1[a];
        let s2 = self.s2[b] - self.s2[a];
        (s2 - 2.0 * y * s1 + n * y * y).max(0.0)
    }

    /// Cell bounds of codebook `c` (sorted): cell j is `x[bounds[j]..bounds[j + 1]]`. The bounds
    /// it is given are where each search starts (any values give the same result; the previous
    /// iteration's, which the codewords barely move from, make each search a few steps). Returns
    /// whether any inner bound moved (the outer ones are always 0 and the number of samples).
    fn assign(&self, c: &[f64], bounds: &mut [usize]) -> bool {
        let mut moved = false;
        bounds[0] = 0;
        for (pair, bound) in c.windows(2).zip(&mut bounds[1..]) {
            let found = count_at_most(&self.x, 0.5 * (pair[0] + pair[1]), *bound);
            moved |= found != *bound;
            *bound = found;
        }
        bounds[c.len()] = self.x.len();
        moved
    }

    fn distortion(&self, c: &[f64], bounds: &[usize]) -> f64 {
        let total: f64 = (0..c.len())
            .map(|j| self.cell_error(bounds[j], bounds[j + 1], c[j] - self.mean))
            .sum();
        total / self.x.len() as f64
    }
}

/// Entries on each side of its guess that [`count_at_most`] counts without a branch.
const WINDOW: usize = 8;

/// The number of entries of sorted `x` that are <= `v` (`x.partition_point(|&y| y <= v)`): most
/// cell bounds move by a sample or two an iteration, so first the entries <= `v` among the
/// [`WINDOW`] on each side of `guess` are counted without a branch (where the bound moves is data
/// a branch predictor cannot learn); only an answer outside them takes an exponential search
/// outwards from the guess, O(log d) for an answer d away.
fn count_at_most(x: &[f64], v: f64, guess: usize) -> usize {
    let at_most = |y: &f64| *y <= v;
    let m = x.len();
    let g = guess.min(m);
    if let Some(window) = g.checked_sub(WINDOW).and_then(|lo| x.get(lo..g + WINDOW)) {
        let count = window
            .iter()
            .map(|y| usize::from(at_most(y)))
            .sum::<usize>();
        // Sorted: the entries <= v are a prefix of the window; one on each side pins the answer.
        if 0 < count && count < 2 * WINDOW {
            return g - WINDOW + count;
        }
    }
    let mut step = 1;
    if g < m && at_most(&x[g]) {
        // The answer is in (g, m]: every entry before `lo` is <= v.
        let mut lo = g + 1;
        loop {
            let probe = lo + step;
            if probe >= m {
                return lo + x[lo..].partition_point(at_most);
            }
            if !at_most(&x[probe]) {
                return lo + x[lo..probe].partition_point(at_most);
            }
            lo = probe + 1;
            step *= 2;
        }
    }
    // The answer is in [0, g]: no entry from `hi` on is <= v.
    let mut hi = g;
    loop {
        if hi < step {
            return x[..hi].partition_point(at_most);
        }
        let probe = hi - step;
        if at_most(&x[probe]) {
            return probe + 1 + x[probe + 1..hi].partition_point(at_most);
        }
        hi = probe;
        step *= 2;
    }
}

/// Lloyd's algorithm with `n` codewords from the (j - 1/2)/n quantiles, an empty cell re-seeded at
/// the sample with the largest error; stops when no assignment changes, when the mean squared
/// distortion falls by less than `tolerance` relatively, or after `max_iterations`.
pub fn lloyd(
    samples: &Samples,
    n: usize,
    tolerance: f64,
    max_iterations: usize,
) -> Result<(Codebook, LloydReport), CodebookError> {
    let mut run = Run::new(samples, n, tolerance, max_iterations)?;
    while run.iterate().is_some() {}
    run.finish()
}

/// One run of [`lloyd`], an iteration at a time.
struct Run<'a> {
    samples: &'a Samples,
    tolerance: f64,
    max_iterations: usize,
    /// The codewords, increasing.
    c: Vec<f64>,
    /// The cells of the last assignment.
    bounds: Vec<usize>,
    /// No previous assignment to compare with: at the start and after a re-seed.
    fresh: bool,
    previous_distortion: f64,
    report: LloydReport,
}

impl<'a> Run<'a> {
    fn new(
        samples: &'a Samples,
        n: usize,
        tolerance: f64,
        max_iterations: usize,
    ) -> Result<Run<'a>, CodebookError> {
        if n == 0 {
            return Err(CodebookError::Empty);
        }
        if n > samples.distinct {
            return Err(CodebookError::TooLarge {
                size: n,
                distinct: samples.distinct,
            });
        }
        let x = &samples.x;
        let m = x.len();
        Ok(Run {
            samples,
            tolerance,
            max_iterations,
            c: (0..n)
                .map(|j| x[((((j as f64) + 0.5) / n as f64 * m as f64) as usize).min(m - 1)])
                .collect(),
            bounds: vec![0; n + 1],
            fresh: true,
            previous_distortion: f64::INFINITY,
            report: LloydReport {
                iterations: 0,
                distortion: f64::INFINITY,
                converged: false,
                reseeds: 0,
            },
        })
    }

    /// One iteration: the mean squared distortion of the new centroids over the cells (infinite
    /// after a re-seed), or `None` once the run has stopped. The distortion never rises from one
    /// iteration to the next, and the run ends at most at it (assignment and centroids each
    /// lower it; a re-seeded codeword had no samples).
    fn iterate(&mut self) -> Option<f64> {
        let Run {
            samples,
            c,
            bounds,
            report,
            ..
        } = self;
        if report.converged || report.iterations >= self.max_iterations {
            return None;
        }
        let x = &samples.x;
        report.iterations += 1;
        let moved = samples.assign(c, bounds);
        if let Some(empty) = bounds.windows(2).position(|cell| cell[0] == cell[1]) {
            // The sample with the largest error lies at an end of a non-empty cell.
            let mut worst = (0.0, x[0]);
            for j in (0..c.len()).filter(|&j| bounds[j] < bounds[j + 1]) {
                for v in [x[bounds[j]], x[bounds[j + 1] - 1]] {
                    let e = (v - c[j]).abs();
                    if e > worst.0 {
                        worst = (e, v);
                    }
                }
            }
            c[empty] = worst.1;
            c.sort_by(f64::total_cmp);
            report.reseeds += 1;
            self.fresh = true;
            self.previous_distortion = f64::INFINITY;
            return Some(f64::INFINITY);
        }
        if !moved && !self.fresh {
            report.converged = true;
            return None;
        }
        self.fresh = false;
        // The centroids, and the distortion around them summed in the same order as
        // `Samples::distortion` sums it (one pass instead of two).
        let d = c
            .iter_mut()
            .zip(bounds.windows(2))
            .map(|(cj, cell)| {
                let (a, b) = (cell[0], cell[1]);
                *cj = samples.mean + (samples.s1[b] - samples.s1[a]) / (b - a) as f64;
                samples.cell_error(a, b, *cj - samples.mean)
            })
            .sum::<f64>()
            / x.len() as f64;
        let previous = self.previous_distortion;
        if previous.is_finite() && previous - d <= self.tolerance * previous {
            report.converged = true;
            return None;
        }
        self.previous_distortion = d;
        Some(d)
    }

    /// The codebook where the run stopped, and its report.
    fn finish(self) -> Result<(Codebook, LloydReport), CodebookError> {
        let Run {
            samples,
            mut c,
            mut bounds,
            mut report,
            ..
        } = self;
        // Centroids of distinct non-empty cells are strictly increasing; guard against rounding.
        c.dedup();
        samples.assign(&c, &mut bounds[..c.len() + 1]);
        report.distortion = samples.distortion(&c, &bounds[..c.len() + 1]);
        Ok((Codebook::new(c)?, report))
    }
}

/// How far below the target's squared error a run's distortion must fall for [`choose_size`] to
/// know, before the run ends, that the run meets it (a margin for rounding: the prefix sums'
/// errors are orders of magnitude smaller).
const KNOWN_MARGIN: f64 = 1e-3;

/// The RMS-fraction rule: the smallest size (up to `max_size` and the distinct values) whose RMS
/// error is at most `fraction` of the samples' range (the largest when none is), by binary search:
/// where a local optimum breaks the decrease with size, the result still meets the target. The
/// largest size's run stops as soon as it is known to meet the target (it is finished only when
/// it is the answer).
pub fn choose_size(
    samples: &Samples,
    fraction: f64,
    max_size: usize,
    tolerance: f64,
    max_iterations: usize,
) -> Result<(Codebook, LloydReport), CodebookError> {
    let target = fraction * samples.range();
    let enough = (1.0 - KNOWN_MARGIN) * target * target;
    let last = max_size.min(samples.distinct).max(1);
    let mut largest = Run::new(samples, last, tolerance, max_iterations)?;
    let mut known = false;
    while let Some(d) = largest.iterate() {
        if d <= enough {
            known = true;
            break;
        }
    }
    // Invariant: size `hi` meets the target: `best` holds its result, or, for `last` when it is
    // known to meet it, the run stopped early; sizes below `lo` do not.
    let mut best = if known {
        Err(largest)
    } else {
        let result = largest.finish()?;
        if result.1.rms() > target {
            return Ok(result);
        }
        Ok(result)
    };
    let (mut lo, mut hi) = (1, last);
    while lo < hi {
        let mid = (lo + hi) / 2;
        let result = lloyd(samples, mid, tolerance, max_iterations)?;
        if result.1.rms() <= target {
            hi = mid;
            best = Ok(result);
        } else {
            lo = mid + 1;
        }
    }
    match best {
        Ok(best) => Ok(best),
        // The largest is the answer: its run goes on from where it stopped.
        Err(mut run) => {
            while run.iterate().is_some() {}
            run.finish()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_is_binary_search_over_midpoints() {
        let cb = Codebook::new(vec![-1.0, 0.0, 2.0]).unwrap();
        assert_eq!(cb.nearest(-5.0), 0);
        assert_eq!(cb.nearest(-0.5), 0); // tie goes to the lower
        assert_eq!(cb.nearest(-0.49), 1);
        assert_eq!(cb.nearest(1.0), 1);
        assert_eq!(cb.nearest(1.01), 2);
        assert_eq!(cb.nearest(9.0), 2);
        for x in [-3.0, -0.7, 0.3, 0.99, 1.5, 4.0] {
            let brute = (0..3)
                .min_by(|&a, &b| {
                    (x - cb.codewords()[a])
                        .abs()
                        .total_cmp(&(x - cb.codewords()[b]).abs())
                })
                .unwrap();
            assert_eq!(cb.nearest(x), brute, "x = {x}");
        }
    }

    #[test]
    fn searches_from_any_guess_count_what_a_full_search_counts() {
        // Repeated values, both ends and values between, above and below every entry; a longer
        // run, so that answers lie inside, at the edges of and beyond the counted window.
        let short = vec![0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 2.0, 3.5, 3.5, 7.0];
        let long: Vec<f64> = (0..40).map(|k| (k / 3) as f64 * 0.25).collect();
        for x in [short, long] {
            for v in (-4..=44).map(|k| k as f64 * 0.125) {
                let expected = x.iter().filter(|&&y| y <= v).count();
                for guess in 0..=x.len() + 2 {
                    assert_eq!(
                        count_at_most(&x, v, guess),
                        expected,
                        "v {v}, guess {guess}"
                    );
                }
            }
        }
        assert_eq!(count_at_most(&[], 1.0, 3), 0);
    }

    #[test]
    fn two_clusters_found_exactly() {
        let x = vec![0.0, 0.1, 0.2, 5.0, 5.1, 5.2, 5.3];
        let (cb, report) = lloyd(&Samples::new(x), 2, 1e-9, 500).unwrap();
        assert!((cb.codewords()[0] - 0.1).abs() < 1e-12);
        assert!((cb.codewords()[1] - 5.15).abs() < 1e-12);
        assert!(report.converged);
        let expected = (0.01 + 0.0 + 0.01 + 0.0225 + 0.0025 + 0.0025 + 0.0225) / 7.0;
        assert!((report.distortion - expected).abs() < 1e-12);
    }

    #[test]
    fn uniform_samples_give_uniform_quantiser() {
        // Lloyd's fixed point for a uniform density is the uniform quantiser: RMS = step / sqrt(12).
        let m = 10_000;
        let x: Vec<f64> = (0..m).map(|l| (l as f64 + 0.5) / m as f64).collect();
        let (cb, report) = lloyd(&Samples::new(x), 8, 1e-12, 500).unwrap();
        for (j, &c) in cb.codewords().iter().enumerate() {
            assert!((c - (j as f64 + 0.5) / 8.0).abs() < 1e-3, "{j}: {c}");
        }
        let ideal = (1.0 / 8.0) / 12f64.sqrt();
        assert!((report.rms() - ideal).abs() < 1e-4 * ideal.max(1.0));
    }

    #[test]
    fn duplicate_quantiles_are_reseeded() {
        // 90 % of the samples at one value: the quantile initialisation duplicates codewords.
        let mut x = vec![0.0; 90];
        x.extend((1..=10).map(|k| k as f64));
        let (cb, report) = lloyd(&Samples::new(x), 4, 1e-9, 500).unwrap();
        assert_eq!(cb.len(), 4);
        assert!(report.reseeds > 0);
        assert!(cb.codewords()[0] < 0.05, "{:?}", cb.codewords());
    }

    #[test]
    fn larger_than_distinct_is_an_error() {
        let s = Samples::new(vec![1.0, 1.0, 2.0, 2.0, 3.0]);
        assert_eq!(s.distinct(), 3);
        assert_eq!(
            lloyd(&s, 4, 1e-9, 500).unwrap_err(),
            CodebookError::TooLarge {
                size: 4,
                distinct: 3
            }
        );
        assert!(lloyd(&s, 3, 1e-9, 500).unwrap().1.distortion < 1e-15);
    }

    #[test]
    fn size_rule_is_smallest_meeting_the_fraction() {
        let m = 4000;
        let x: Vec<f64> = (0..m).map(|l| (l as f64 + 0.5) / m as f64).collect();
        let s = Samples::new(x);
        // Uniform: RMS = 1 / (N sqrt 12) <= 0.02 needs N >= 14.43, so N = 15.
        let (cb, report) = choose_size(&s, 0.02, 64, 1e-12, 500).unwrap();
        assert_eq!(cb.len(), 15);
        assert!(report.rms() <= 0.02);
        let (below, _) = lloyd(&s, 14, 1e-12, 500).unwrap();
        assert!(below.len() == 14);
        assert!(lloyd(&s, 14, 1e-12, 500).unwrap().1.rms() > 0.02);
        // Unreachable target: the largest size.
        assert_eq!(choose_size(&s, 1e-6, 40, 1e-12, 500).unwrap().0.len(), 40);
    }

    /// The size rule as a binary search over finished runs only (every run to its end).
    fn choose_size_by_finished_runs(
        s: &Samples,
        fraction: f64,
        max_size: usize,
    ) -> (Codebook, LloydReport) {
        let target = fraction * s.range();
        let last = max_size.min(s.distinct()).max(1);
        let mut best = lloyd(s, last, 1e-9, 500).unwrap();
        if best.1.rms() > target {
            return best;
        }
        let (mut lo, mut hi) = (1, last);
        while lo < hi {
            let mid = (lo + hi) / 2;
            let result = lloyd(s, mid, 1e-9, 500).unwrap();
            if result.1.rms() <= target {
                (hi, best) = (mid, result);
            } else {
                lo = mid + 1;
            }
        }
        best
    }

    #[test]
    fn stopping_the_largest_run_early_changes_no_size_and_no_bit() {
        // A noisy swing (slow at its ends, as a reach is), clusters, and a uniform spread; targets
        // met only by the largest size, by sizes below it, and by none.
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        let mut noise = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let swing: Vec<f64> = (0..6000)
            .map(|l| (l as f64 * 1e-3).sin() + 1e-3 * noise())
            .collect();
        let clusters: Vec<f64> = (0..3000).map(|l| (l % 7) as f64 + 0.05 * noise()).collect();
        let uniform: Vec<f64> = (0..4000).map(|l| l as f64 / 4000.0).collect();
        for x in [swing, clusters, uniform] {
            let s = Samples::new(x);
            for fraction in [0.05, 0.01, 0.005, 0.00485, 0.00455, 0.0045, 1e-4] {
                let expected = choose_size_by_finished_runs(&s, fraction, 64);
                assert_eq!(
                    choose_size(&s, fraction, 64, 1e-9, 500).unwrap(),
                    expected,
                    "fraction {fraction}"
                );
            }
        }
    }

    #[test]
    fn serde_refuses_unsorted() {
        #[derive(Deserialize)]
        struct W {
            #[allow(dead_code)]
            c: Codebook,
        }
        assert!(toml::from_str::<W>("c = [1.0, 0.5]").is_err());
        assert!(toml::from_str::<W>("c = [0.5, 1.0]").is_ok());
    }
}

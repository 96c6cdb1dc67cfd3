//! The model type: a discrete HMM with row-stochastic `pi`, `a`, `b` and an optional fixed final state.

use serde::{Deserialize, Serialize};

/// How far a row of probabilities may sum away from 1 and still be accepted (absolute): loose
/// enough for hand-written models rounded to a few digits, tight enough to catch a wrong row.
pub const ROW_SUM_TOLERANCE: f64 = 1e-6;

/// A discrete HMM: `pi[i]`, `a(i, j)` = P(j next | i), `b(i, v)` = P(symbol v | i), and an optional
/// `end_state` every state path must finish in; always valid (constructors and deserialisation
/// check every rule). Serialised as `{"pi", "a", "b"}` plus `"end_state"` when set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawHmm", into = "RawHmm")]
pub struct Hmm {
    n: usize,
    m: usize,
    pi: Vec<f64>,
    /// Row-major N x N.
    a: Vec<f64>,
    /// Row-major N x M.
    b: Vec<f64>,
    end_state: Option<usize>,
}

/// The serialised form, checked by [`Hmm::try_from`] on the way in.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHmm {
    pi: Vec<f64>,
    a: Vec<Vec<f64>>,
    b: Vec<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    end_state: Option<usize>,
}

/// Why a model (or a left-right initialisation) was refused. Names the field, the row and the rule.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// `pi` is empty: a model needs at least one state.
    #[error("pi: a model needs at least one state (pi is empty)")]
    NoStates,
    /// `b` has rows of no symbols.
    #[error("b: a model needs at least one symbol (b's rows are empty)")]
    NoSymbols,
    /// A matrix does not have one row per state.
    #[error("{field}: expected {expected} rows (one per state, as pi has), found {found}")]
    RowCount {
        /// `a` or `b`.
        field: &'static str,
        /// The number of states.
        expected: usize,
        /// The number of rows given.
        found: usize,
    },
    /// A row has the wrong number of entries.
    #[error("{field}[{row}]: expected {expected} entries, found {found}")]
    RowLength {
        /// `a` or `b`.
        field: &'static str,
        /// The row.
        row: usize,
        /// The expected length (N for `a`, the length of `b[0]` for `b`).
        expected: usize,
        /// The length given.
        found: usize,
    },
    /// An entry is negative, NaN or infinite.
    #[error("{field}: entry {index} is {value}; a probability must be finite and >= 0")]
    BadProbability {
        /// `pi`, `a[i]` or `b[i]`.
        field: String,
        /// The entry's index within the row.
        index: usize,
        /// The value given.
        value: f64,
    },
    /// A row does not sum to 1.
    #[error(
        "{field}: sums to {sum}, but a row of probabilities must sum to 1 (within {ROW_SUM_TOLERANCE:e})"
    )]
    RowSum {
        /// `pi`, `a[i]` or `b[i]`.
        field: String,
        /// The sum found.
        sum: f64,
    },
    /// `end_state` is not a state.
    #[error("end_state: {end_state} is not a state (the model has {n_states} states)")]
    EndState {
        /// The value given.
        end_state: usize,
        /// The number of states.
        n_states: usize,
    },
    /// A left-right initialisation was asked for an empty seed sequence.
    #[error("seed sequence: empty; a left-right initialisation needs at least one symbol")]
    EmptySeed,
    /// A seed symbol is not a symbol of the model.
    #[error(
        "seed sequence: symbol {symbol} at position {position} is out of range (n_symbols = {n_symbols})"
    )]
    SeedSymbol {
        /// Where in the seed.
        position: usize,
        /// The symbol.
        symbol: usize,
        /// The number of symbols.
        n_symbols: usize,
    },
    /// A left-right model with more than one state and band 0 can never reach its end state.
    #[error("band: 0 allows no move from a state to the next, so the end state is unreachable")]
    ZeroBand,
}

fn check_row(field: impl Fn() -> String, row: &[f64]) -> Result<(), ModelError> {
    for (index, &value) in row.iter().enumerate() {
        if !value.is_finite() || value < 0.0 {
            return Err(ModelError::BadProbability {
                field: field(),
                index,
                value,
            });
        }
    }
    let sum: f64 = row.iter().sum();
    if (sum - 1.0).abs() > ROW_SUM_TOLERANCE {
        return Err(ModelError::RowSum {
            field: field(),
            sum,
        });
    }
    Ok(())
}

impl Hmm {
    /// A model from `pi` (N), `a` (N rows of N) and `b` (N rows of M), every row a probability
    /// distribution (entries finite, >= 0, summing to 1 within [`ROW_SUM_TOLERANCE`]); no end state.
    pub fn new(pi: Vec<f64>, a: Vec<Vec<f64>>, b: Vec<Vec<f64>>) -> Result<Hmm, ModelError> {
        let n = pi.len();
        if n == 0 {
            return Err(ModelError::NoStates);
        }
        check_row(|| "pi".to_string(), &pi)?;
        for (field, rows) in [("a", &a), ("b", &b)] {
            if rows.len() != n {
                return Err(ModelError::RowCount {
                    field,
                    expected: n,
                    found: rows.len(),
                });
            }
        }
        let m = b[0].len();
        if m == 0 {
            return Err(ModelError::NoSymbols);
        }
        let mut flat_a = Vec::with_capacity(n * n);
        let mut flat_b = Vec::with_capacity(n * m);
        for (field, rows, width, flat) in [("a", &a, n, &mut flat_a), ("b", &b, m, &mut flat_b)] {
            for (row, values) in rows.iter().enumerate() {
                if values.len() != width {
                    return Err(ModelError::RowLength {
                        field,
                        row,
                        expected: width,
                        found: values.len(),
                    });
                }
                check_row(|| format!("{field}[{row}]"), values)?;
                flat.extend_from_slice(values);
            }
        }
        Ok(Hmm {
            n,
            m,
            pi,
            a: flat_a,
            b: flat_b,
            end_state: None,
        })
    }

    /// The same model, constrained (or not, with `None`) to end every sequence in `end_state`.
    pub fn with_end_state(mut self, end_state: Option<usize>) -> Result<Hmm, ModelError> {
        if let Some(e) = end_state
            && e >= self.n
        {
            return Err(ModelError::EndState {
                end_state: e,
                n_states: self.n,
            });
        }
        self.end_state = end_state;
        Ok(self)
    }

    /// The number of states N.
    pub fn n_states(&self) -> usize {
        self.n
    }

    /// The number of symbols M.
    pub fn n_symbols(&self) -> usize {
        self.m
    }

    /// The entries of its two matrices, N^2 + N M (what a skill file's budget counts).
    pub fn matrix_entries(&self) -> usize {
        self.n * (self.n + self.m)
    }

    /// The initial distribution (N entries).
    pub fn pi(&self) -> &[f64] {
        &self.pi
    }

    /// P(state j next | state i). Panics if `i` or `j` is not a state.
    pub fn a(&self, i: usize, j: usize) -> f64 {
        assert!(j < self.n, "state {j} out of range");
        self.a[i * self.n + j]
    }

    /// P(symbol v | state i). Panics if `i` is not a state or `v` not a symbol.
    pub fn b(&self, i: usize, v: usize) -> f64 {
        assert!(v < self.m, "symbol {v} out of range");
        self.b[i * self.m + v]
    }

    /// Row `i` of the transition matrix (N entries).
    pub fn a_row(&self, i: usize) -> &[f64] {
        &self.a[i * self.n..(i + 1) * self.n]
    }

    /// Row `i` of the emission matrix (M entries).
    pub fn b_row(&self, i: usize) -> &[f64] {
        &self.b[i * self.m..(i + 1) * self.m]
    }

    /// The state every sequence must end in, if the model has one.
    pub fn end_state(&self) -> Option<usize> {
        self.end_state
    }

    /// The transition matrix, row-major N x N.
    pub(crate) fn a_flat(&self) -> &[f64] {
        &self.a
    }

    /// The emission matrix, row-major N x M.
    pub(crate) fn b_flat(&self) -> &[f64] {
        &self.b
    }

    /// Mutable access to (pi, a, b) for re-estimation, which keeps every row stochastic.
    pub(crate) fn parts_mut(&mut self) -> (&mut [f64], &mut [f64], &mut [f64]) {
        (&mut self.pi, &mut self.a, &mut self.b)
    }

    /// A model from already-checked flat parts (used by the left-right initialisation).
    pub(crate) fn from_flat(
        n: usize,
        m: usize,
        pi: Vec<f64>,
        a: Vec<f64>,
        b: Vec<f64>,
        end_state: Option<usize>,
    ) -> Hmm {
        debug_assert!(pi.len() == n && a.len() == n * n && b.len() == n * m);
        Hmm {
            n,
            m,
            pi,
            a,
            b,
            end_state,
        }
    }
}

impl TryFrom<RawHmm> for Hmm {
    type Error = ModelError;

    fn try_from(raw: RawHmm) -> Result<Hmm, ModelError> {
        Hmm::new(raw.pi, raw.a, raw.b)?.with_end_state(raw.end_state)
    }
}

impl From<Hmm> for RawHmm {
    fn from(hmm: Hmm) -> RawHmm {
        RawHmm {
            a: hmm.a.chunks(hmm.n).map(<[f64]>::to_vec).collect(),
            b: hmm.b.chunks(hmm.m).map(<[f64]>::to_vec).collect(),
            pi: hmm.pi,
            end_state: hmm.end_state,
        }
    }
}

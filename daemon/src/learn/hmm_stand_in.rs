//! TEMPORARY stand-in for `learn::hmm` (stream hmm), with the signatures of CONTRACTS.md, so the
//! pipeline can be built and measured before the real module lands. Removed at the merge.
#![allow(missing_docs, clippy::needless_range_loop)]

#[derive(Debug, Clone, PartialEq)]
pub struct Hmm {
    pi: Vec<f64>,
    a: Vec<Vec<f64>>,
    b: Vec<Vec<f64>>,
    end_state: Option<usize>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct ScoreError(pub String);

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct FitError(pub String);

#[derive(Debug, Clone)]
pub struct FitOptions {
    pub max_iterations: usize,
    pub tolerance: Option<f64>,
    pub b_floor: Option<f64>,
}

#[derive(Debug, Clone)]
pub struct FitReport {
    pub iterations: usize,
    pub log_likelihoods: Vec<f64>,
    pub converged: bool,
}

#[derive(Debug, Clone)]
pub struct Posteriors {
    pub gamma: Vec<Vec<f64>>,
    pub log_likelihood: f64,
}

impl Hmm {
    pub fn left_right(n: usize, v: usize, band: usize, seed: &[usize]) -> Hmm {
        let mut pi = vec![0.0; n];
        pi[0] = 1.0;
        let a = (0..n)
            .map(|i| {
                let hi = (i + band).min(n - 1);
                let w = 1.0 / (hi - i + 1) as f64;
                (0..n)
                    .map(|j| if j >= i && j <= hi { w } else { 0.0 })
                    .collect()
            })
            .collect();
        let b = (0..n)
            .map(|j| {
                let mut row = vec![1e-2 / v as f64; v];
                if !seed.is_empty() {
                    let k = if n > 1 {
                        j * (seed.len() - 1) / (n - 1)
                    } else {
                        0
                    };
                    row[seed[k].min(v - 1)] += 1.0;
                }
                let s: f64 = row.iter().sum();
                row.iter().map(|x| x / s).collect()
            })
            .collect();
        Hmm {
            pi,
            a,
            b,
            end_state: Some(n - 1),
        }
    }
    pub fn n_states(&self) -> usize {
        self.pi.len()
    }
    pub fn n_symbols(&self) -> usize {
        self.b[0].len()
    }
    pub fn pi(&self) -> &[f64] {
        &self.pi
    }
    pub fn a(&self, i: usize, j: usize) -> f64 {
        self.a[i][j]
    }
    pub fn b(&self, i: usize, v: usize) -> f64 {
        self.b[i][v]
    }
    pub fn end_state(&self) -> Option<usize> {
        self.end_state
    }
}

struct Pass {
    alpha: Vec<Vec<f64>>,
    beta: Vec<Vec<f64>>,
    ll: f64,
}

fn pass(h: &Hmm, o: &[usize]) -> Result<Pass, ScoreError> {
    let n = h.n_states();
    let t_len = o.len();
    let mut alpha = vec![vec![0.0; n]; t_len];
    let mut c = vec![0.0; t_len];
    for t in 0..t_len {
        for j in 0..n {
            let prior = if t == 0 {
                h.pi[j]
            } else {
                (0..n).map(|i| alpha[t - 1][i] * h.a[i][j]).sum()
            };
            alpha[t][j] = prior * h.b[j][o[t]];
        }
        if t + 1 == t_len
            && let Some(e) = h.end_state
        {
            for j in 0..n {
                if j != e {
                    alpha[t][j] = 0.0;
                }
            }
        }
        let s: f64 = alpha[t].iter().sum();
        if s <= 0.0 || !s.is_finite() {
            return Err(ScoreError("sequence has zero probability".into()));
        }
        c[t] = 1.0 / s;
        for x in &mut alpha[t] {
            *x *= c[t];
        }
    }
    let mut beta = vec![vec![0.0; n]; t_len];
    for j in 0..n {
        beta[t_len - 1][j] = if h.end_state.is_none_or(|e| e == j) {
            c[t_len - 1]
        } else {
            0.0
        };
    }
    for t in (0..t_len - 1).rev() {
        for i in 0..n {
            beta[t][i] = c[t]
                * (0..n)
                    .map(|j| h.a[i][j] * h.b[j][o[t + 1]] * beta[t + 1][j])
                    .sum::<f64>();
        }
    }
    let ll = -c.iter().map(|x| x.ln()).sum::<f64>();
    Ok(Pass { alpha, beta, ll })
}

pub fn score(h: &Hmm, o: &[usize]) -> Result<f64, ScoreError> {
    Ok(pass(h, o)?.ll)
}

pub fn posteriors(h: &Hmm, o: &[usize]) -> Result<Posteriors, ScoreError> {
    let p = pass(h, o)?;
    let gamma = (0..o.len())
        .map(|t| {
            let row: Vec<f64> = (0..h.n_states())
                .map(|j| p.alpha[t][j] * p.beta[t][j])
                .collect();
            let s: f64 = row.iter().sum();
            row.iter().map(|x| x / s).collect()
        })
        .collect();
    Ok(Posteriors {
        gamma,
        log_likelihood: p.ll,
    })
}

pub fn fit(h: &mut Hmm, seqs: &[Vec<usize>], opt: &FitOptions) -> Result<FitReport, FitError> {
    let n = h.n_states();
    let v = h.n_symbols();
    let mut report = FitReport {
        iterations: 0,
        log_likelihoods: Vec::new(),
        converged: false,
    };
    for _ in 0..opt.max_iterations {
        let mut an = vec![vec![0.0; n]; n];
        let mut ad = vec![0.0; n];
        let mut bn = vec![vec![0.0; v]; n];
        let mut bd = vec![0.0; n];
        let mut total = 0.0;
        for o in seqs {
            let p = pass(h, o).map_err(|e| FitError(e.0))?;
            total += p.ll;
            for t in 0..o.len() {
                let g: Vec<f64> = (0..n).map(|j| p.alpha[t][j] * p.beta[t][j]).collect();
                let gs: f64 = g.iter().sum();
                for j in 0..n {
                    bn[j][o[t]] += g[j] / gs;
                    bd[j] += g[j] / gs;
                }
                if t + 1 < o.len() {
                    for i in 0..n {
                        for j in 0..n {
                            let x = p.alpha[t][i] * h.a[i][j] * h.b[j][o[t + 1]] * p.beta[t + 1][j];
                            an[i][j] += x;
                            ad[i] += x;
                        }
                    }
                }
            }
        }
        report.iterations += 1;
        let previous = report.log_likelihoods.last().copied();
        report.log_likelihoods.push(total);
        for i in 0..n {
            if ad[i] > 0.0 {
                for j in 0..n {
                    h.a[i][j] = an[i][j] / ad[i];
                }
            }
            if bd[i] > 0.0 {
                for s in 0..v {
                    h.b[i][s] = (bn[i][s] / bd[i]).max(opt.b_floor.unwrap_or(0.0));
                }
                let z: f64 = h.b[i].iter().sum();
                for s in 0..v {
                    h.b[i][s] /= z;
                }
            }
        }
        if let (Some(p), Some(tol)) = (previous, opt.tolerance)
            && ((total - p) / p.abs().max(1e-300)).abs() < tol
        {
            report.converged = true;
            break;
        }
    }
    Ok(report)
}

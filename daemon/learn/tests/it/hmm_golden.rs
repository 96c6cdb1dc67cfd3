//! The discrete HMM against hmmlearn 0.3.3's CategoricalHMM on tests/data/hmm_categorical.json:
//! log-likelihoods, posteriors, Viterbi paths, Baum-Welch re-estimates.

use exoteach_learn::hmm::{
    FitError, FitOptions, FitReport, FitWorkspace, Hmm, decode, fit, fit_with, posteriors, score,
};
use serde::Deserialize;

#[derive(Deserialize)]
struct Golden {
    cases: Vec<Case>,
}

#[derive(Deserialize)]
struct Case {
    name: String,
    n_states: usize,
    n_symbols: usize,
    init: Hmm,
    sequences: Vec<Vec<usize>>,
    log_likelihood: Vec<f64>,
    viterbi: Vec<Viterbi>,
    posteriors_first_sequence: Vec<Vec<f64>>,
    baum_welch: BaumWelch,
}

#[derive(Deserialize)]
struct Viterbi {
    log_prob: f64,
    path: Vec<usize>,
}

#[derive(Deserialize)]
struct BaumWelch {
    iterations: usize,
    fitted: Hmm,
    total_log_likelihood_after: f64,
}

fn golden() -> Vec<Case> {
    let text = include_str!("../data/hmm_categorical.json");
    let golden: Golden = serde_json::from_str(text).expect("the golden file parses as models");
    assert_eq!(golden.cases.len(), 4);
    golden.cases
}

fn assert_close(what: &str, got: f64, want: f64, rel: f64) {
    let tol = rel * want.abs().max(1.0);
    assert!(
        (got - want).abs() <= tol,
        "{what}: got {got}, want {want} (|diff| {} > {tol})",
        (got - want).abs()
    );
}

#[test]
fn log_likelihood_of_every_sequence() {
    for case in golden() {
        assert_eq!(case.init.n_states(), case.n_states);
        assert_eq!(case.init.n_symbols(), case.n_symbols);
        for (k, (obs, want)) in case.sequences.iter().zip(&case.log_likelihood).enumerate() {
            let got = score(&case.init, obs).expect("golden sequences have non-zero probability");
            assert_close(&format!("{} seq {k}", case.name), got, *want, 1e-9);
        }
    }
}

#[test]
fn posteriors_of_the_first_sequence() {
    for case in golden() {
        let post = posteriors(&case.init, &case.sequences[0]).expect("scorable");
        assert_close(
            &case.name,
            post.log_likelihood,
            case.log_likelihood[0],
            1e-9,
        );
        assert_eq!(post.gamma.len(), case.posteriors_first_sequence.len());
        for (t, (got, want)) in post
            .gamma
            .iter()
            .zip(&case.posteriors_first_sequence)
            .enumerate()
        {
            for (i, (g, w)) in got.iter().zip(want).enumerate() {
                assert!(
                    (g - w).abs() <= 1e-9,
                    "{} gamma[{t}][{i}]: got {g}, want {w}",
                    case.name
                );
            }
        }
    }
}

#[test]
fn viterbi_paths_and_log_probabilities() {
    for case in golden() {
        for (k, (obs, want)) in case.sequences.iter().zip(&case.viterbi).enumerate() {
            let (path, log_prob) = decode(&case.init, obs).expect("decodable");
            assert_eq!(path, want.path, "{} seq {k}: Viterbi path", case.name);
            assert_close(
                &format!("{} seq {k} Viterbi", case.name),
                log_prob,
                want.log_prob,
                1e-9,
            );
        }
    }
}

type FitFn<'a> =
    dyn FnMut(&mut Hmm, &[Vec<usize>], &FitOptions) -> Result<FitReport, FitError> + 'a;

#[test]
fn baum_welch_reestimates() {
    check_baum_welch(&mut |model, seqs, options| fit(model, seqs, options));
}

#[test]
fn baum_welch_reestimates_on_two_threads() {
    let mut workspace = FitWorkspace::with_threads(2);
    check_baum_welch(&mut |model, seqs, options| fit_with(model, seqs, options, &mut workspace));
}

fn check_baum_welch(fit: &mut FitFn) {
    for case in golden() {
        let mut model = case.init.clone();
        let bw = &case.baum_welch;
        let report = fit(
            &mut model,
            &case.sequences,
            &FitOptions::textbook(bw.iterations),
        )
        .expect("fit succeeds");
        assert_eq!(report.iterations, bw.iterations);
        assert!(!report.converged);
        // The first recorded likelihood is the one under init.
        let init_total: f64 = case.log_likelihood.iter().sum();
        assert_close(&case.name, report.log_likelihoods[0], init_total, 1e-9);
        let (n, m) = (case.n_states, case.n_symbols);
        let want = &bw.fitted;
        for i in 0..n {
            assert!(
                (model.pi()[i] - want.pi()[i]).abs() <= 1e-8,
                "{} pi[{i}]",
                case.name
            );
            for j in 0..n {
                let (g, w) = (model.a(i, j), want.a(i, j));
                assert!(
                    (g - w).abs() <= 1e-8,
                    "{} a[{i}][{j}]: got {g}, want {w}",
                    case.name
                );
            }
            for v in 0..m {
                let (g, w) = (model.b(i, v), want.b(i, v));
                assert!(
                    (g - w).abs() <= 1e-8,
                    "{} b[{i}][{v}]: got {g}, want {w}",
                    case.name
                );
            }
        }
        let total: f64 = case
            .sequences
            .iter()
            .map(|obs| score(&model, obs).expect("scorable"))
            .sum();
        assert_close(&case.name, total, bw.total_log_likelihood_after, 1e-9);
    }
}

/// The textbook unscaled forward pass, as an independent check of what scaling buys.
fn unscaled_probability(hmm: &Hmm, obs: &[usize]) -> f64 {
    let n = hmm.n_states();
    let mut alpha: Vec<f64> = (0..n).map(|i| hmm.pi()[i] * hmm.b(i, obs[0])).collect();
    for &v in &obs[1..] {
        alpha = (0..n)
            .map(|j| (0..n).map(|i| alpha[i] * hmm.a(i, j)).sum::<f64>() * hmm.b(j, v))
            .collect();
    }
    alpha.iter().sum()
}

#[test]
fn unscaled_forward_underflows_on_the_long_case_and_ours_does_not() {
    let cases = golden();
    let case = cases
        .iter()
        .find(|c| c.name == "ergodic-long-underflow")
        .expect("the long case is in the golden file");
    let obs = &case.sequences[0];
    // On a short prefix both agree: the unscaled pass is a valid reference there.
    let prefix = &obs[..50];
    assert_close(
        "prefix",
        score(&case.init, prefix).expect("scorable"),
        unscaled_probability(&case.init, prefix).ln(),
        1e-12,
    );
    // On the whole sequence, P(O) ~ e^-6930 is far below f64's smallest subnormal (~e^-745).
    assert_eq!(unscaled_probability(&case.init, obs), 0.0);
    assert_close(
        "scaled",
        score(&case.init, obs).expect("scorable"),
        case.log_likelihood[0],
        1e-9,
    );
}

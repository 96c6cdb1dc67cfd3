//! Properties of the discrete HMM on random models and sequences (proptest with a fixed seed, so
//! every run checks the same cases).

use exoteach_learn::hmm::{FitOptions, Hmm, fit, score};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

/// Rows of positive weights normalised to sum 1.
fn stochastic(rows: Vec<Vec<f64>>) -> Vec<Vec<f64>> {
    rows.into_iter()
        .map(|r| {
            let sum: f64 = r.iter().sum();
            r.into_iter().map(|x| x / sum).collect()
        })
        .collect()
}

fn weights(len: usize) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(0.05f64..1.0, len)
}

/// An ergodic model (every entry positive, so every sequence has non-zero probability) with
/// 2..=5 states and 2..=5 symbols, and 1..=4 sequences of 1..=40 symbols.
fn model_and_sequences() -> impl Strategy<Value = (Hmm, Vec<Vec<usize>>)> {
    (2usize..=5, 2usize..=5).prop_flat_map(|(n, m)| {
        (
            weights(n),
            prop::collection::vec(weights(n), n),
            prop::collection::vec(weights(m), n),
            prop::collection::vec(prop::collection::vec(0..m, 1..=40), 1..=4),
        )
            .prop_map(|(pi, a, b, seqs)| {
                let pi = stochastic(vec![pi]).remove(0);
                let hmm =
                    Hmm::new(pi, stochastic(a), stochastic(b)).expect("valid by construction");
                (hmm, seqs)
            })
    })
}

/// An independent reference: the forward pass in log space with log-sum-exp.
fn log_space_forward(hmm: &Hmm, obs: &[usize]) -> f64 {
    let n = hmm.n_states();
    let lse = |xs: &mut dyn Iterator<Item = f64>| {
        let xs: Vec<f64> = xs.collect();
        let max = xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        max + xs.iter().map(|x| (x - max).exp()).sum::<f64>().ln()
    };
    let mut log_alpha: Vec<f64> = (0..n)
        .map(|i| hmm.pi()[i].ln() + hmm.b(i, obs[0]).ln())
        .collect();
    for &v in &obs[1..] {
        log_alpha = (0..n)
            .map(|j| lse(&mut (0..n).map(|i| log_alpha[i] + hmm.a(i, j).ln())) + hmm.b(j, v).ln())
            .collect();
    }
    lse(&mut log_alpha.into_iter())
}

fn total(hmm: &Hmm, seqs: &[Vec<usize>]) -> f64 {
    seqs.iter().map(|s| score(hmm, s).expect("scorable")).sum()
}

fn assert_stochastic(hmm: &Hmm) {
    let check = |row: &[f64], what: String| {
        assert!(
            row.iter().all(|p| p.is_finite() && *p >= 0.0),
            "{what}: {row:?}"
        );
        let sum: f64 = row.iter().sum();
        assert!((sum - 1.0).abs() <= 1e-12, "{what} sums to {sum}");
    };
    check(hmm.pi(), "pi".into());
    for i in 0..hmm.n_states() {
        check(hmm.a_row(i), format!("a[{i}]"));
        check(hmm.b_row(i), format!("b[{i}]"));
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 64,
        rng_seed: RngSeed::Fixed(0x4d4d_2016),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn scaled_forward_agrees_with_log_space_forward((hmm, seqs) in model_and_sequences()) {
        for obs in &seqs {
            let got = score(&hmm, obs).expect("scorable");
            let want = log_space_forward(&hmm, obs);
            prop_assert!((got - want).abs() <= 1e-10 * want.abs().max(1.0), "{} vs {}", got, want);
        }
    }

    #[test]
    fn baum_welch_never_decreases_the_likelihood((hmm, seqs) in model_and_sequences()) {
        let mut model = hmm.clone();
        let report = fit(&mut model, &seqs, &FitOptions::textbook(6)).expect("fit");
        let mut history = report.log_likelihoods.clone();
        history.push(total(&model, &seqs));
        prop_assert!(history.iter().all(|l| l.is_finite()));
        for pair in history.windows(2) {
            prop_assert!(pair[1] >= pair[0] - 1e-9 * pair[0].abs().max(1.0), "{:?}", history);
        }
        assert_stochastic(&model);
    }

    #[test]
    fn rows_stay_stochastic_with_a_floor((hmm, seqs) in model_and_sequences(), floor in 1e-6f64..0.05) {
        let mut model = hmm.clone();
        let options = FitOptions { max_iterations: 5, tolerance: None, b_floor: Some(floor) };
        fit(&mut model, &seqs, &options).expect("fit");
        assert_stochastic(&model);
        let m = model.n_symbols() as f64;
        for i in 0..model.n_states() {
            // Raised to the floor, then divided by a row sum of at most 1 + m * floor.
            prop_assert!(model.b_row(i).iter().all(|&p| p >= floor / (1.0 + m * floor) * (1.0 - 1e-12)));
        }
    }

    #[test]
    fn structural_zeros_of_a_left_right_model_stay_zero(
        (n, m, band, seqs) in (2usize..=6, 2usize..=5, 1usize..=2).prop_flat_map(|(n, m, band)| {
            (Just(n), Just(m), Just(band),
             prop::collection::vec(prop::collection::vec(0..m, n..=n + 30), 1..=4))
        })
    ) {
        let mut model = Hmm::left_right(n, m, band, &seqs[0]).expect("valid");
        prop_assert_eq!(model.end_state(), Some(n - 1));
        fit(&mut model, &seqs, &FitOptions::default()).expect("every sequence is long enough to reach the end");
        assert_stochastic(&model);
        prop_assert_eq!(model.pi()[0], 1.0);
        for i in 0..n {
            for j in 0..n {
                if j < i || j > i + band {
                    prop_assert_eq!(model.a(i, j), 0.0, "a[{}][{}]", i, j);
                }
            }
        }
    }

    #[test]
    fn an_unvisited_state_keeps_its_rows((hmm, seqs) in model_and_sequences(), pick in 0usize..5) {
        // Make state k unreachable: no start in it and no move into it from another state.
        let n = hmm.n_states();
        let k = pick % n;
        let mut pi = hmm.pi().to_vec();
        pi[k] = 0.0;
        let mut a: Vec<Vec<f64>> = (0..n).map(|i| hmm.a_row(i).to_vec()).collect();
        for (i, row) in a.iter_mut().enumerate() {
            if i != k {
                row[k] = 0.0;
            }
        }
        let b: Vec<Vec<f64>> = (0..n).map(|i| hmm.b_row(i).to_vec()).collect();
        let start = Hmm::new(stochastic(vec![pi]).remove(0), stochastic(a), b).expect("valid");
        let mut model = start.clone();
        fit(&mut model, &seqs, &FitOptions::textbook(3)).expect("fit");
        assert_stochastic(&model);
        prop_assert_eq!(model.a_row(k), start.a_row(k));
        prop_assert_eq!(model.b_row(k), start.b_row(k));
        prop_assert_eq!(model.pi()[k], 0.0);
    }
}

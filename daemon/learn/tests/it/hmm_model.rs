//! The model type, its validation and serde form, the left-right initialisation, the end state
//! (against brute-force enumeration of every state path) and the errors of score/decode/fit.

use exoteach_learn::hmm::{
    FitError, FitOptions, Hmm, ModelError, ScoreError, decode, fit, posteriors, score,
};

fn small() -> Hmm {
    Hmm::new(
        vec![0.6, 0.3, 0.1],
        vec![
            vec![0.5, 0.3, 0.2],
            vec![0.1, 0.6, 0.3],
            vec![0.25, 0.25, 0.5],
        ],
        vec![
            vec![0.7, 0.2, 0.1],
            vec![0.1, 0.5, 0.4],
            vec![0.3, 0.3, 0.4],
        ],
    )
    .expect("valid")
}

#[test]
fn constructor_refuses_each_broken_rule_naming_the_field() {
    let ok_a = || vec![vec![0.5, 0.5], vec![0.5, 0.5]];
    let ok_b = || vec![vec![1.0], vec![1.0]];
    let cases: Vec<(Result<Hmm, ModelError>, &str)> = vec![
        (Hmm::new(vec![], vec![], vec![]), "at least one state"),
        (Hmm::new(vec![0.5, 0.6], ok_a(), ok_b()), "pi: sums to 1.1"),
        (
            Hmm::new(vec![1.5, -0.5], ok_a(), ok_b()),
            "pi: entry 1 is -0.5",
        ),
        (
            Hmm::new(vec![f64::NAN, 1.0], ok_a(), ok_b()),
            "pi: entry 0 is NaN",
        ),
        (
            Hmm::new(vec![0.5, 0.5], vec![vec![1.0, 0.0]], ok_b()),
            "a: expected 2 rows",
        ),
        (
            Hmm::new(vec![0.5, 0.5], vec![vec![1.0, 0.0], vec![1.0]], ok_b()),
            "a[1]: expected 2 entries, found 1",
        ),
        (
            Hmm::new(vec![0.5, 0.5], vec![vec![1.0, 0.0], vec![0.3, 0.3]], ok_b()),
            "a[1]: sums to 0.6",
        ),
        (
            Hmm::new(vec![0.5, 0.5], ok_a(), vec![vec![1.0]]),
            "b: expected 2 rows",
        ),
        (
            Hmm::new(vec![0.5, 0.5], ok_a(), vec![vec![], vec![]]),
            "at least one symbol",
        ),
        (
            Hmm::new(vec![0.5, 0.5], ok_a(), vec![vec![1.0], vec![0.5, 0.5]]),
            "b[1]: expected 1 entries, found 2",
        ),
        (
            Hmm::new(vec![0.5, 0.5], ok_a(), vec![vec![1.0], vec![0.9]]),
            "b[1]: sums to 0.9",
        ),
        (
            Hmm::new(vec![0.5, 0.5], ok_a(), ok_b()).and_then(|h| h.with_end_state(Some(2))),
            "end_state: 2 is not a state",
        ),
    ];
    for (result, message) in cases {
        let error = result.expect_err(message);
        assert!(
            error.to_string().contains(message),
            "{error} should say {message:?}"
        );
    }
    // Within the tolerance: accepted as given.
    let hmm = Hmm::new(vec![0.3333333, 0.6666667], ok_a(), ok_b()).expect("rounded rows are fine");
    assert_eq!(hmm.pi(), [0.3333333, 0.6666667]);
}

#[test]
fn serde_form_round_trips_and_is_validated() {
    let hmm = small().with_end_state(Some(2)).expect("valid");
    let json = serde_json::to_string(&hmm).expect("serialises");
    assert!(
        json.starts_with(r#"{"pi":[0.6,0.3,0.1],"a":[[0.5,0.3,0.2]"#),
        "{json}"
    );
    assert!(json.ends_with(r#""end_state":2}"#), "{json}");
    let back: Hmm = serde_json::from_str(&json).expect("parses");
    assert_eq!(back, hmm);
    let without: Hmm =
        serde_json::from_str(&serde_json::to_string(&small()).expect("ser")).expect("de");
    assert_eq!(without.end_state(), None);
    assert!(
        !serde_json::to_string(&small())
            .expect("ser")
            .contains("end_state")
    );

    let bad = r#"{"pi":[1.0,0.0],"a":[[1.0,0.0],[0.2,0.2]],"b":[[1.0],[1.0]]}"#;
    let error = serde_json::from_str::<Hmm>(bad).expect_err("row 1 of a sums to 0.4");
    assert!(error.to_string().contains("a[1]: sums to 0.4"), "{error}");
    let unknown = r#"{"pi":[1.0],"a":[[1.0]],"b":[[1.0]],"extra":0}"#;
    assert!(
        serde_json::from_str::<Hmm>(unknown)
            .expect_err("unknown")
            .to_string()
            .contains("unknown field")
    );
}

#[test]
fn left_right_initialisation_follows_method_step_4() {
    let seed = [3, 3, 1, 1, 4, 4, 0, 0, 2, 2];
    let hmm = Hmm::left_right(5, 6, 2, &seed).expect("valid");
    assert_eq!(
        (hmm.n_states(), hmm.n_symbols(), hmm.end_state()),
        (5, 6, Some(4))
    );
    assert_eq!(hmm.pi(), [1.0, 0.0, 0.0, 0.0, 0.0]);
    for i in 0..5 {
        let allowed = i..=(i + 2).min(4);
        let p = 1.0 / allowed.clone().count() as f64;
        for j in 0..5 {
            let want = if allowed.contains(&j) { p } else { 0.0 };
            assert_eq!(hmm.a(i, j), want, "a[{i}][{j}]");
        }
        // State i covers seed positions 2i, 2i+1 (both the same symbol): 0.8 + 0.2 / 6 there.
        let peak = seed[2 * i];
        for v in 0..6 {
            let want = if v == peak {
                0.8 + 0.2 / 6.0
            } else {
                0.2 / 6.0
            };
            assert!(
                (hmm.b(i, v) - want).abs() < 1e-15,
                "b[{i}][{v}] = {}",
                hmm.b(i, v)
            );
        }
    }
    // A seed shorter than the model: each state takes the nearest seed symbol.
    let short = Hmm::left_right(4, 3, 1, &[2, 0]).expect("valid");
    let argmax = |i: usize| {
        (0..3)
            .max_by(|&u, &v| short.b(i, u).total_cmp(&short.b(i, v)))
            .expect("symbols")
    };
    assert_eq!((0..4).map(argmax).collect::<Vec<_>>(), [2, 2, 0, 0]);

    assert_eq!(Hmm::left_right(3, 2, 1, &[]), Err(ModelError::EmptySeed));
    assert_eq!(Hmm::left_right(3, 2, 0, &[0]), Err(ModelError::ZeroBand));
    assert_eq!(
        Hmm::left_right(3, 2, 1, &[0, 2]),
        Err(ModelError::SeedSymbol {
            position: 1,
            symbol: 2,
            n_symbols: 2
        })
    );
}

/// Every state path of `obs` with its joint probability P(O, path), by enumeration.
fn all_paths(hmm: &Hmm, obs: &[usize]) -> Vec<(Vec<usize>, f64)> {
    let n = hmm.n_states();
    let mut out = Vec::new();
    for code in 0..n.pow(obs.len() as u32) {
        let path: Vec<usize> = (0..obs.len()).map(|t| code / n.pow(t as u32) % n).collect();
        if let Some(e) = hmm.end_state()
            && path[obs.len() - 1] != e
        {
            continue;
        }
        let mut p = hmm.pi()[path[0]] * hmm.b(path[0], obs[0]);
        for t in 1..obs.len() {
            p *= hmm.a(path[t - 1], path[t]) * hmm.b(path[t], obs[t]);
        }
        out.push((path, p));
    }
    out
}

#[test]
fn score_posteriors_and_decode_agree_with_enumeration_with_and_without_end_state() {
    let obs = [0, 2, 1, 1, 0];
    for end in [None, Some(1)] {
        let hmm = small().with_end_state(end).expect("valid");
        let paths = all_paths(&hmm, &obs);
        let total: f64 = paths.iter().map(|(_, p)| p).sum();
        let got = score(&hmm, &obs).expect("scorable");
        assert!(
            (got - total.ln()).abs() < 1e-12,
            "{end:?}: {got} vs {}",
            total.ln()
        );

        let post = posteriors(&hmm, &obs).expect("scorable");
        for t in 0..obs.len() {
            for i in 0..3 {
                let want: f64 = paths
                    .iter()
                    .filter(|(q, _)| q[t] == i)
                    .map(|(_, p)| p)
                    .sum::<f64>()
                    / total;
                assert!(
                    (post.gamma[t][i] - want).abs() < 1e-12,
                    "{end:?} gamma[{t}][{i}]"
                );
            }
        }

        let (best_path, best_p) = paths
            .iter()
            .max_by(|x, y| x.1.total_cmp(&y.1))
            .expect("some path");
        let (path, log_prob) = decode(&hmm, &obs).expect("decodable");
        assert_eq!(&path, best_path, "{end:?}");
        assert!((log_prob - best_p.ln()).abs() < 1e-12);
    }
}

#[test]
fn bad_sequences_are_errors_not_nan() {
    let hmm = small();
    let out_of_range = ScoreError::SymbolOutOfRange {
        position: 2,
        symbol: 3,
        n_symbols: 3,
    };
    assert_eq!(score(&hmm, &[0, 1, 3]), Err(out_of_range.clone()));
    assert_eq!(posteriors(&hmm, &[0, 1, 3]), Err(out_of_range.clone()));
    assert_eq!(decode(&hmm, &[0, 1, 3]), Err(out_of_range));
    assert_eq!(score(&hmm, &[]), Err(ScoreError::Empty));

    // State 1 must follow state 0 and cannot emit symbol 0; state 1 is absorbing.
    let strict = Hmm::new(
        vec![1.0, 0.0],
        vec![vec![0.0, 1.0], vec![0.0, 1.0]],
        vec![vec![0.5, 0.5], vec![0.0, 1.0]],
    )
    .expect("valid");
    let zero = ScoreError::ZeroProbability { position: 2 };
    assert_eq!(score(&strict, &[0, 1, 0]), Err(zero.clone()));
    assert_eq!(posteriors(&strict, &[0, 1, 0]), Err(zero.clone()));
    assert_eq!(decode(&strict, &[0, 1, 0]), Err(zero));
    // Ending in state 0 is impossible after the first step.
    let ending = strict.clone().with_end_state(Some(0)).expect("valid");
    assert_eq!(
        score(&ending, &[0, 1]),
        Err(ScoreError::ZeroProbability { position: 1 })
    );
    assert_eq!(
        decode(&ending, &[0, 1]),
        Err(ScoreError::ZeroProbability { position: 1 })
    );

    // A failing fit names the sequence and leaves the model as it was.
    let mut model = strict.clone();
    let error = fit(
        &mut model,
        &[vec![0, 1, 1], vec![0, 1, 0]],
        &FitOptions::default(),
    )
    .expect_err("zero probability");
    assert_eq!(
        error,
        FitError::Sequence {
            index: 1,
            source: ScoreError::ZeroProbability { position: 2 }
        }
    );
    assert_eq!(model, strict);
    assert_eq!(
        fit(&mut model, &[], &FitOptions::default()),
        Err(FitError::NoSequences)
    );
    let floor = FitOptions {
        b_floor: Some(0.5),
        ..FitOptions::default()
    };
    assert!(matches!(
        fit(&mut model, &[vec![0]], &floor),
        Err(FitError::Options(_))
    ));
    let tol = FitOptions {
        tolerance: Some(f64::NAN),
        ..FitOptions::default()
    };
    assert!(matches!(
        fit(&mut model, &[vec![0]], &tol),
        Err(FitError::Options(_))
    ));
    assert_eq!(model, strict);
}

#[test]
fn default_fit_of_a_left_right_model_stops_on_the_relative_tolerance() {
    let seqs: Vec<Vec<usize>> = vec![
        vec![0, 0, 1, 1, 1, 2, 3, 3, 4, 4],
        vec![0, 1, 1, 2, 2, 3, 4],
        vec![0, 0, 0, 1, 2, 2, 3, 3, 3, 4, 4],
    ];
    let mut model = Hmm::left_right(5, 5, 2, &seqs[0]).expect("valid");
    let report = fit(&mut model, &seqs, &FitOptions::default()).expect("fit");
    assert!(report.converged && report.iterations < 100, "{report:?}");
    assert_eq!(report.log_likelihoods.len(), report.iterations);
    let l = &report.log_likelihoods;
    let (prev, last) = (l[l.len() - 2], l[l.len() - 1]);
    assert!((last - prev).abs() <= 1e-6 * prev.abs());
    // Earlier steps did not meet the tolerance.
    for pair in l[..l.len() - 1].windows(2) {
        assert!((pair[1] - pair[0]).abs() > 1e-6 * pair[0].abs());
    }
    assert!(l.windows(2).all(|p| p[1] >= p[0] - 1e-12), "{l:?}");
    assert_eq!(model.end_state(), Some(4));
    for i in 0..5 {
        assert!(
            model.b_row(i).iter().all(|&p| p >= 1e-4 / (1.0 + 5e-4)),
            "floored"
        );
    }
}

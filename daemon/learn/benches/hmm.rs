//! One Baum-Welch iteration (20 states, 32 symbols, 5 sequences of 17,000 symbols), ergodic and
//! left-right (band 2): `cargo bench -p exoteach-learn --bench hmm`, then compare with hmmlearn by
//! `python3 tests/python/hmmlearn_bench.py target/hmm_bench_data.json` (the data this bench writes).

// The ergodic model (dense A) is the same arithmetic for both implementations; the left-right one
// is the learner's topology, whose structural zeros this implementation skips. HMM_BENCH_DATA
// changes the data file's path.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use exoteach_learn::hmm::{FitOptions, FitWorkspace, Hmm, fit_with, score};
use sim_plant::rng::SplitMix64;

const N_STATES: usize = 20;
const N_SYMBOLS: usize = 32;
const LENGTHS: [usize; 5] = [3000, 3200, 3400, 3600, 3800];

/// `rows` random stochastic rows of `cols` entries, none below about 0.05 / cols.
fn stochastic_rows(rng: &mut SplitMix64, rows: usize, cols: usize) -> Vec<Vec<f64>> {
    (0..rows)
        .map(|_| {
            let row: Vec<f64> = (0..cols).map(|_| 0.05 + rng.next_f64()).collect();
            let sum: f64 = row.iter().sum();
            row.into_iter().map(|x| x / sum).collect()
        })
        .collect()
}

/// An index drawn from the distribution `p`.
fn sample(rng: &mut SplitMix64, p: impl Iterator<Item = f64>) -> usize {
    let u = rng.next_f64();
    let mut acc = 0.0;
    let mut last = 0;
    for (k, pk) in p.enumerate() {
        acc += pk;
        last = k;
        if u < acc {
            return k;
        }
    }
    last
}

struct Case {
    name: &'static str,
    init: Hmm,
    sequences: Vec<Vec<usize>>,
}

/// The sequences are sampled from a random "true" ergodic model; the initial models differ.
fn cases() -> Vec<Case> {
    let mut rng = SplitMix64::new(2016);
    let truth = Hmm::new(
        stochastic_rows(&mut rng, 1, N_STATES).remove(0),
        stochastic_rows(&mut rng, N_STATES, N_STATES),
        stochastic_rows(&mut rng, N_STATES, N_SYMBOLS),
    )
    .expect("valid by construction");
    let sequences: Vec<Vec<usize>> = LENGTHS
        .iter()
        .map(|&len| {
            let mut state = sample(&mut rng, truth.pi().iter().copied());
            (0..len)
                .map(|_| {
                    let symbol = sample(&mut rng, truth.b_row(state).iter().copied());
                    state = sample(&mut rng, truth.a_row(state).iter().copied());
                    symbol
                })
                .collect()
        })
        .collect();
    let ergodic = Hmm::new(
        stochastic_rows(&mut rng, 1, N_STATES).remove(0),
        stochastic_rows(&mut rng, N_STATES, N_STATES),
        stochastic_rows(&mut rng, N_STATES, N_SYMBOLS),
    )
    .expect("valid by construction");
    // hmmlearn has no end state: drop it, so both compute the same thing.
    let left_right = Hmm::left_right(N_STATES, N_SYMBOLS, 2, &sequences[0])
        .and_then(|h| h.with_end_state(None))
        .expect("valid by construction");
    vec![
        Case {
            name: "ergodic",
            init: ergodic,
            sequences: sequences.clone(),
        },
        Case {
            name: "left-right",
            init: left_right,
            sequences,
        },
    ]
}

fn write_data(cases: &[Case]) {
    let path = std::env::var("HMM_BENCH_DATA").unwrap_or_else(|_| {
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../target/hmm_bench_data.json"
        )
        .to_string()
    });
    let json = serde_json::json!({
        "produced_by": "daemon/learn/benches/hmm.rs (splitmix64 seed 2016)",
        "cases": cases.iter().map(|c| serde_json::json!({
            "name": c.name,
            "init": &c.init,
            "sequences": &c.sequences,
        })).collect::<Vec<_>>(),
    });
    match std::fs::write(&path, json.to_string()) {
        Ok(()) => eprintln!("hmm bench data written to {path}"),
        Err(e) => eprintln!("could not write the hmm bench data to {path}: {e}"),
    }
}

fn baum_welch_iteration(c: &mut Criterion) {
    let cases = cases();
    write_data(&cases);
    let options = FitOptions::textbook(1);
    let mut group = c.benchmark_group("baum_welch_iteration");
    group.sample_size(30);
    for case in &cases {
        for threads in [1, 2] {
            let mut workspace = FitWorkspace::with_threads(threads);
            // The cross-check printed next to hmmlearn's: the total log-likelihood after 1 iteration.
            let mut model = case.init.clone();
            fit_with(&mut model, &case.sequences, &options, &mut workspace).expect("fit");
            let total: f64 = case
                .sequences
                .iter()
                .map(|s| score(&model, s).expect("scorable"))
                .sum();
            eprintln!(
                "{} ({threads} thread(s)): log-likelihood after 1 iteration {total}",
                case.name
            );
            group.bench_function(format!("{}/{threads}-thread", case.name), |b| {
                b.iter(|| {
                    let mut model = case.init.clone();
                    fit_with(
                        &mut model,
                        black_box(&case.sequences),
                        &options,
                        &mut workspace,
                    )
                    .expect("fit");
                    model
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, baum_welch_iteration);
criterion_main!(benches);

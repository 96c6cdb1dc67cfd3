//! `exoteach hmm fit|score`: the plain textbook discrete HMM, for comparison with other implementations.

use std::fs;
use std::path::{Path, PathBuf};

use super::{CliError, CliResult, outln};
use exoteach_learn::hmm::{self, FitError, FitOptions, FitWorkspace, Hmm};
use exoteachd::storage;

/// Arguments of `exoteach hmm`.
#[derive(Debug, clap::Subcommand)]
pub enum Args {
    /// Baum-Welch re-estimation (no floors, no priors) of an initial model on sequences.
    Fit {
        /// Initial model: {"pi": [..], "a": [[..]], "b": [[..]]}.
        #[arg(long)]
        model: PathBuf,
        /// Sequences: [[symbol, ...], ...], 0-based symbols.
        #[arg(long)]
        sequences: PathBuf,
        /// Number of re-estimations.
        #[arg(long, default_value_t = 10)]
        iterations: usize,
        /// Threads of the E-step, the sequences dealt between them (the counts are summed in a
        /// fixed order, so a run gives the same model every time for the same number).
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=256))]
        threads: u16,
        /// Where to write the fitted model (JSON).
        #[arg(long)]
        out: PathBuf,
    },
    /// Log-likelihood of sequences under a model.
    Score {
        /// The model: {"pi": [..], "a": [[..]], "b": [[..]]}.
        #[arg(long)]
        model: PathBuf,
        /// Sequences: [[symbol, ...], ...], 0-based symbols.
        #[arg(long)]
        sequences: PathBuf,
    },
}

/// Runs `exoteach hmm`.
pub fn run(args: Args) -> CliResult {
    match args {
        Args::Fit {
            model,
            sequences,
            iterations,
            threads,
            out,
        } => run_fit(&model, &sequences, iterations, threads.into(), &out),
        Args::Score { model, sequences } => run_score(&model, &sequences),
    }
}

fn read(path: &Path) -> Result<String, String> {
    fs::read_to_string(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))
}

fn read_model(path: &Path) -> Result<Hmm, String> {
    serde_json::from_str(&read(path)?).map_err(|e| {
        format!(
            "{}: not a valid model ({{\"pi\": [..], \"a\": [[..]], \"b\": [[..]]}}): {e}",
            path.display()
        )
    })
}

/// Reads the sequences and checks every symbol against the model.
fn read_sequences(path: &Path, model: &Hmm) -> Result<Vec<Vec<usize>>, String> {
    let sequences: Vec<Vec<usize>> = serde_json::from_str(&read(path)?).map_err(|e| {
        format!(
            "{}: not a list of sequences of 0-based symbols ([[symbol, ...], ...]): {e}",
            path.display()
        )
    })?;
    if sequences.is_empty() {
        return Err(format!("{}: contains no sequences", path.display()));
    }
    for (index, obs) in sequences.iter().enumerate() {
        if obs.is_empty() {
            return Err(format!("{}: sequence {index} is empty", path.display()));
        }
        if let Some(position) = obs.iter().position(|&s| s >= model.n_symbols()) {
            return Err(format!(
                "{}: sequence {index}: symbol {} at position {position} is out of range (the model has {} symbols, 0..{})",
                path.display(),
                obs[position],
                model.n_symbols(),
                model.n_symbols() - 1
            ));
        }
    }
    Ok(sequences)
}

/// The total log-likelihood, one line per sequence on stdout; errors name both files.
fn score_all(
    model: &Hmm,
    sequences: &[Vec<usize>],
    model_path: &Path,
    sequences_path: &Path,
    print_each: bool,
) -> Result<f64, CliError> {
    let mut total = 0.0;
    for (index, obs) in sequences.iter().enumerate() {
        let log_likelihood = hmm::score(model, obs).map_err(|e| {
            format!(
                "{}: sequence {index}: under the model {}: {e}",
                sequences_path.display(),
                model_path.display()
            )
        })?;
        if print_each {
            outln!("sequence {index} log_likelihood {log_likelihood}");
        }
        total += log_likelihood;
    }
    Ok(total)
}

fn run_score(model_path: &Path, sequences_path: &Path) -> CliResult {
    let model = read_model(model_path)?;
    let sequences = read_sequences(sequences_path, &model)?;
    let total = score_all(&model, &sequences, model_path, sequences_path, true)?;
    outln!("log_likelihood {total}");
    Ok(())
}

fn run_fit(
    model_path: &Path,
    sequences_path: &Path,
    iterations: usize,
    threads: usize,
    out: &Path,
) -> CliResult {
    let mut model = read_model(model_path)?;
    let sequences = read_sequences(sequences_path, &model)?;
    let mut workspace = FitWorkspace::with_threads(threads);
    let options = FitOptions::textbook(iterations);
    let report =
        hmm::fit_with(&mut model, &sequences, &options, &mut workspace).map_err(|e| match e {
            FitError::Sequence { index, source } => format!(
                "{}: sequence {index}: under the model {}: {source}",
                sequences_path.display(),
                model_path.display()
            ),
            other => format!("{}: {other}", sequences_path.display()),
        })?;
    for (k, log_likelihood) in report.log_likelihoods.iter().enumerate() {
        outln!("iteration {k} log_likelihood {log_likelihood}");
    }
    let total = score_all(&model, &sequences, out, sequences_path, false)?;
    let mut json = serde_json::to_string_pretty(&model)?;
    json.push('\n');
    // Temporary file, fsync, rename, fsync of the folder: readers see the old file or the new
    // one, never a part; on failure nothing changes.
    storage::write_atomic(out, json.as_bytes())
        .map_err(|e| format!("{}: cannot write: {e}", out.display()))?;
    outln!("log_likelihood {total}");
    Ok(())
}

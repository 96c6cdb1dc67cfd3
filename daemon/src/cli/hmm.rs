//! `exoteach hmm fit|score`: the plain textbook discrete HMM, for comparison with other implementations.

use std::path::PathBuf;

use super::CliResult;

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
pub fn run(_args: Args) -> CliResult {
    Err("hmm is not implemented yet".into())
}

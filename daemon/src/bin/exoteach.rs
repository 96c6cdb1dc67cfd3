//! `exoteach`: the command-line client (offline learning commands and the daemon's client).

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use exoteach::cli;

/// exoteach: learn joint-space motions from human demonstrations and replay them.
#[derive(Debug, Parser)]
#[command(name = "exoteach", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Learn a skill from demonstrations (CSV) and write it (TOML).
    Train(cli::train::Args),
    /// Generate the desired joint trajectory of a skill as CSV.
    Generate(cli::generate::Args),
    /// The plain discrete HMM (fit, score), for comparison with other implementations.
    #[command(subcommand)]
    Hmm(cli::hmm::Args),
    /// A readable summary of a skill.
    Inspect(cli::inspect::Args),
    /// Write the daemon's tracking stream to CSV until interrupted; report lost samples.
    Record(cli::record::Args),
}

fn main() -> ExitCode {
    let parsed = Cli::parse();
    let result = match parsed.command {
        Command::Train(args) => cli::train::run(args),
        Command::Generate(args) => cli::generate::run(args),
        Command::Hmm(args) => cli::hmm::run(args),
        Command::Inspect(args) => cli::inspect::run(args),
        Command::Record(args) => cli::record::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("exoteach: {}", error.message);
            ExitCode::FAILURE
        }
    }
}

//! `exoteach`: the command-line client (offline learning commands and the daemon's client).

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use exoteach as cli;

/// exoteach: learn joint-space motions from human demonstrations and replay them.
#[derive(Debug, Parser)]
#[command(name = "exoteach", version)]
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
    /// Draw a tracking log (exoteach record, exoteach sim) as SVG: joints over time, hand path.
    Plot(cli::plot::Args),
    /// The running daemon's mode, fault, skills, cycles and timing.
    Status(cli::online::StatusArgs),
    /// Upload demonstrations (CSV) of a skill to the running daemon.
    Upload(cli::online::UploadArgs),
    /// Record a demonstration of a skill (gravity compensation), or finish it with --stop.
    Teach(cli::online::TeachArgs),
    /// Train a skill from its stored demonstrations on the daemon.
    TrainSkill(cli::online::TrainSkillArgs),
    /// Play a trained skill (approach, track, hold the end).
    Play(cli::online::PlayArgs),
    /// Hold the current posture.
    Hold(cli::online::PlainArgs),
    /// Stop (idle).
    Stop(cli::online::PlainArgs),
    /// Leave fault.
    Reset(cli::online::PlainArgs),
    /// Emergency stop over the daemon's Unix socket (works when shared memory does not).
    Estop(cli::online::PlainArgs),
    /// The daemon's skills and their demonstration counts.
    Skills(cli::online::PlainArgs),
    /// The whole system on the simulated exoskeleton: teach, learn, play, report.
    Sim(cli::sim::Args),
    /// The operator's console in the browser (a gateway to the running daemon).
    Console(cli::console::Args),
}

fn main() -> ExitCode {
    let parsed = Cli::parse();
    shared_types::log::init();
    let result = match parsed.command {
        Command::Train(args) => cli::train::run(args),
        Command::Generate(args) => cli::generate::run(args),
        Command::Hmm(args) => cli::hmm::run(args),
        Command::Inspect(args) => cli::inspect::run(args),
        Command::Record(args) => cli::record::run(args),
        Command::Plot(args) => cli::plot::run(args),
        Command::Status(args) => cli::online::status(args),
        Command::Upload(args) => cli::online::upload(args),
        Command::Teach(args) => cli::online::teach(args),
        Command::TrainSkill(args) => cli::online::train_skill(args),
        Command::Play(args) => cli::online::play(args),
        Command::Hold(args) => cli::online::hold(args),
        Command::Stop(args) => cli::online::stop(args),
        Command::Reset(args) => cli::online::reset(args),
        Command::Skills(args) => cli::online::skills(args),
        Command::Estop(args) => cli::online::estop(args),
        Command::Sim(args) => cli::sim::run(args),
        Command::Console(args) => cli::console::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            if !error.message.is_empty() {
                eprintln!("exoteach: {}", error.message);
            }
            ExitCode::FAILURE
        }
    }
}

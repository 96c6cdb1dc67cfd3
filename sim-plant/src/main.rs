//! `exoteach-plant`: the simulated exoskeleton's command line.

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use sim_plant::{cli, process};

/// exoteach-plant: a simulated exoskeleton (rigid-body dynamics from a URDF) for exoteach.
#[derive(Debug, Parser)]
#[command(name = "exoteach-plant", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Integrate the dynamics offline under a torque profile (CSV in, CSV out).
    Simulate(cli::simulate::Args),
    /// Run the 1 kHz plant process on the iceoryx2 services of an instance.
    Run(process::Args),
}

fn main() -> ExitCode {
    shared_types::log::init();
    let parsed = Cli::parse();
    let result: Result<(), Box<dyn std::error::Error>> = match parsed.command {
        Command::Simulate(args) => cli::simulate::run(args).map_err(Into::into),
        Command::Run(args) => process::run(args).map_err(Into::into),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            tracing::error!("{error}");
            ExitCode::FAILURE
        }
    }
}

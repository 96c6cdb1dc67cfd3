//! `exoteachd`: the control daemon.

use std::process::ExitCode;

use clap::Parser;
use exoteach::runtime::daemon::{Args, run};

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("exoteachd: {message}");
            ExitCode::FAILURE
        }
    }
}

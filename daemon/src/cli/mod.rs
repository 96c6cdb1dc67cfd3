//! The subcommands of the `exoteach` command line. Each module has its clap `Args` and a `run`.

use std::fmt::Display;

pub mod generate;
pub mod hmm;
pub mod inspect;
pub mod online;
pub mod plot;
pub mod record;
pub mod sim;
pub mod train;

/// A failed subcommand: the message printed to stderr, after `exoteach: `, before a non-zero exit.
///
/// Any error that can be displayed converts into it, so subcommands use `?` and the error's own
/// message (which names the file, line or field and the rule) reaches the user unchanged.
#[derive(Debug)]
pub struct CliError {
    /// What failed, and why.
    pub message: String,
}

impl<E: Display> From<E> for CliError {
    fn from(error: E) -> Self {
        CliError {
            message: error.to_string(),
        }
    }
}

/// What every subcommand returns.
pub type CliResult = Result<(), CliError>;

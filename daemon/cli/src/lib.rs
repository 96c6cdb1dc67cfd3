//! The subcommands of the `exoteach` command line. Each module has its clap `Args` and a `run`.

use std::fmt::Display;

pub mod console;
pub mod generate;
pub mod hmm;
pub mod inspect;
pub mod online;
pub mod plot;
pub mod record;
pub mod sim;
pub mod train;

/// A failed subcommand: the message printed to stderr after `exoteach: `, then a non-zero exit.
/// Any displayable error converts into it, so its own message reaches the user unchanged.
#[derive(Debug)]
pub struct CliError {
    /// What failed, and why; empty when there is nothing to tell: the reader of standard output
    /// went away (`exoteach inspect m.toml | head`), and the command stops without a message,
    /// its resources released on the way out.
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

/// Writes to standard output (what [`out!`] and [`outln!`] expand to). A closed pipe is a quiet
/// [`CliError`], so that `| head` ends the command instead of panicking as `print!` does.
pub fn write_out(text: std::fmt::Arguments) -> CliResult {
    use std::io::Write;
    let mut stdout = std::io::stdout().lock();
    match stdout.write_fmt(text).and_then(|()| stdout.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Err(CliError {
            message: String::new(),
        }),
        Err(e) => Err(format!("standard output: {e}").into()),
    }
}

/// `print!` to standard output for a subcommand: `?`-propagates a closed pipe ([`write_out`]).
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::write_out(format_args!($($arg)*))?
    };
}

/// `println!` to standard output for a subcommand ([`out!`] with a newline).
macro_rules! outln {
    ($($arg:tt)*) => {
        $crate::write_out(format_args!("{}\n", format_args!($($arg)*)))?
    };
}

pub(crate) use {out, outln};

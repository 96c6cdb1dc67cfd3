//! `exoteach inspect MODEL.toml`: a readable summary of a skill.

use std::path::PathBuf;

use super::CliResult;

/// Arguments of `exoteach inspect`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A trained skill (TOML).
    pub model: PathBuf,
}

/// Runs `exoteach inspect`.
pub fn run(_args: Args) -> CliResult {
    Err("inspect is not implemented yet".into())
}

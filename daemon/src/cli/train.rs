//! `exoteach train DEMO.csv... --out MODEL.toml [--codebook N] [--robot URDF] [--config FILE]`.

use std::path::PathBuf;

use super::CliResult;

/// Arguments of `exoteach train`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Demonstrations: CSV files with header `t,<joint names>` (seconds, radians).
    #[arg(required = true)]
    pub demos: Vec<PathBuf>,
    /// Where to write the trained skill (TOML).
    #[arg(long)]
    pub out: PathBuf,
    /// Codebook size for every joint (default: chosen per joint by the configured rule).
    #[arg(long)]
    pub codebook: Option<usize>,
    /// Robot description (URDF): joint limits are checked and the trajectory clamped to them.
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Learner configuration (TOML).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// Runs `exoteach train`.
pub fn run(_args: Args) -> CliResult {
    Err("train is not implemented yet".into())
}

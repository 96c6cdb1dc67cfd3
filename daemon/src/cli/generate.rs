//! `exoteach generate MODEL.toml --out TRAJ.csv [--rate HZ] [--duration S]`.

use std::path::PathBuf;

use super::CliResult;

/// Arguments of `exoteach generate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A trained skill (TOML).
    pub model: PathBuf,
    /// Where to write the trajectory (CSV: t, angles, velocities, accelerations).
    #[arg(long)]
    pub out: PathBuf,
    /// Samples per second.
    #[arg(long, default_value_t = 1000.0)]
    pub rate: f64,
    /// Duration in seconds (default: the skill's own duration).
    #[arg(long)]
    pub duration: Option<f64>,
}

/// Runs `exoteach generate`.
pub fn run(_args: Args) -> CliResult {
    Err("generate is not implemented yet".into())
}

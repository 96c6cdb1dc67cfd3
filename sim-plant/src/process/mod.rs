//! The plant process: `exoteach-plant run`, the 1 kHz simulated exoskeleton on iceoryx2.

use std::path::PathBuf;

/// Arguments of `exoteach-plant run`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The plant's configuration (TOML).
    #[arg(long)]
    pub config: PathBuf,
    /// The iceoryx2 instance (service prefix); overrides the configuration.
    #[arg(long)]
    pub instance: Option<String>,
}

/// Runs the plant process; the error is the message for the user.
pub fn run(_args: Args) -> Result<(), String> {
    Err("run is not implemented yet".into())
}

//! `exoteach-plant simulate --urdf ROBOT.urdf --torques TAU.csv --out STATES.csv [..]`.

use std::path::PathBuf;

/// Arguments of `exoteach-plant simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The robot (URDF).
    #[arg(long)]
    pub urdf: PathBuf,
    /// Torques: CSV `t,<joint names>`, each row held until the next.
    #[arg(long)]
    pub torques: PathBuf,
    /// Where to write the states: CSV `t,<joints>,<joint>.vel...`, one row per step.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `exoteach-plant simulate`; the error is the message for the user.
pub fn run(_args: Args) -> Result<(), String> {
    Err("simulate is not implemented yet".into())
}

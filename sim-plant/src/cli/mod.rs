//! The offline subcommands of `exoteach-plant`.

pub mod atomic;
pub mod simulate;
pub mod torques;

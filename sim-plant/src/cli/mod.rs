//! The offline subcommands of `exoteach-plant`.

pub mod simulate;

//! exoteach: learning joint-space trajectories from human demonstrations (Garrido, Yu & Li 2016)
//! and tracking them on an exoskeleton.
//!
//! - [`learn`]: the learner, a pure library (no I/O in the algorithms, no clock, no iceoryx2).
//! - [`control`]: the control laws and safety checks, pure and allocation-free.
//! - [`runtime`]: the daemon's wiring of learning and control to time, shared memory and disk.
//! - [`cli`]: the subcommands of the `exoteach` command line.

pub mod cli;
pub mod control;
pub mod learn;
pub mod runtime;
pub mod sim;

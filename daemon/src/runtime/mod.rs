//! The daemon's runtime: clock, control loop, shared memory, modes, storage.

pub mod clock;
pub mod config;
pub mod modes;
pub mod rt;
pub mod storage;

//! The daemon's runtime: clock, control loop, shared memory, modes, storage.

pub mod modes;
pub mod notify;
pub mod storage;

//! The daemon's runtime: clock, control loop, shared memory, modes, storage.

pub mod clock;
pub mod config;
pub mod daemon;
pub mod handoff;
pub mod loop_thread;
pub mod notify;
pub mod requests;
pub mod rt;
pub mod rt_alloc;
pub mod skills;
pub mod storage;
pub mod training;
pub mod upload;

//! The daemon's runtime: clock, control loop, shared memory, modes, storage.

pub mod clock;
pub mod config;
pub mod daemon;
pub mod handoff;
pub mod loop_thread;
pub mod notify;
pub mod ports;
pub mod requests;
#[allow(unsafe_code)]
pub mod rt;
#[allow(unsafe_code)]
pub mod rt_alloc;
pub mod skills;
pub mod storage;
#[allow(unsafe_code)]
pub mod training;
pub mod upload;

//! The daemon's runtime: the control thread ([`loop_thread`], its clocks and its [`ports`]),
//! the request thread ([`requests`]), training, storage, configuration and the real-time set-up.

pub mod config;
pub mod daemon;
#[allow(unsafe_code)]
pub mod estop;
pub mod handoff;
pub mod loop_thread;
pub mod notify;
pub mod ports;
pub mod requests;
#[allow(unsafe_code)]
pub mod rt_alloc;
pub mod skills;
pub mod storage;
#[allow(unsafe_code)]
pub mod training;
pub mod upload;

pub use config::{ConfigError, DaemonConfig, FileConfig, Overrides};
pub use daemon::{Args, BuildError, RunError, build_loop, run};
pub use loop_thread::{LoopOptions, LoopQueues, LoopShared};
pub use ports::{PlantPort, TrackingPort};
pub use skills::{BookError, Playable, SkillBook};
pub use storage::{Storage, StorageError};

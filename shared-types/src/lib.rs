//! The wire contract of exoteach: the `#[repr(C)]` messages exchanged over iceoryx2, the service
//! names under an instance prefix, the limits and the codes. No logic beyond validation helpers.
//!
//! # Layout rules (also what the Python ctypes mirror relies on)
//! - Every message is `#[repr(C)]` and made only of `u64`, `i32`, `u32`, `f64` and `u8` arrays, in an
//!   order that needs no implicit padding; where a field would leave a hole, an explicit `pad*`
//!   field fills it (writers set it to 0, readers ignore it). No `bool`, no Rust enum: every bit
//!   pattern is a valid value, so copying a message another process wrote is always sound, and the
//!   `validate()` of each message decides whether its content is usable.
//! - Codes are `u32` fields whose meaning is one of the enums in [`codes`] (explicit values, 0 is
//!   never valid so that a zeroed message is rejected).
//! - Text is a fixed `[u8; N]` array holding UTF-8 terminated by NUL ([`text`]).
//! - Joint data is a fixed `[f64; MAX_JOINTS]` array plus the `count` of joints used; entries at
//!   and beyond `count` are ignored (writers set them to 0).
//! - `seq` counts the messages of one sender (starting at 0 or 1, +1 per message) and `stamp_ns` is
//!   `CLOCK_MONOTONIC` in nanoseconds ([`time::monotonic_ns`]) when the message was written. The
//!   daemon's command and tracking sample in lockstep are the exception: they carry the simulated
//!   time of the state they answer, so that a lockstep run is bit-identical on any machine.
//!
//! Layout tests (`tests/layout.rs`) pin the size, alignment and field offsets of every message.

#![warn(missing_docs)]

// Without the `ipc` and `os` features this crate is plain data: the messages, codes, limits
// and validation, for the pure libraries (control) that must not depend on iceoryx2 or libc.

pub mod codes;
pub mod control;
pub mod demo;
#[cfg(feature = "ipc")]
#[allow(unsafe_code)]
pub mod ipc;
#[cfg(feature = "log")]
pub mod log;
pub mod plant;
#[cfg(feature = "os")]
#[allow(unsafe_code)]
pub mod rt;
#[cfg(feature = "os")]
#[allow(unsafe_code)]
pub mod runtime;
pub mod services;
#[cfg(feature = "os")]
pub mod signals;
pub mod status;
pub mod text;
#[cfg(feature = "os")]
#[allow(unsafe_code)]
pub mod time;
pub mod validate;

pub use codes::{
    Clock, FaultRule, FollowStatus, Mode, RequestKind, ResponseCode, SchedMode, TrainingState,
};
pub use control::{ControlRequest, ControlResponse, PlayOptions, Request};
pub use demo::{DemoAck, DemoChunk, Fnv1a64};
pub use plant::{InteractionTorque, JointCommand, JointState};
pub use status::{DaemonStatus, TrackingSample};
pub use validate::{Validate, ValidationError};

/// Largest number of joints any message can carry. Messages carry a count of the joints used.
pub const MAX_JOINTS: usize = 8;
/// Capacity in bytes of a skill name field, NUL terminator included (so names have at most 31 bytes).
pub const SKILL_NAME_CAP: usize = 32;
/// Capacity in bytes of a joint name field, NUL terminator included.
pub const JOINT_NAME_CAP: usize = 32;
/// Capacity in bytes of a human-readable reason, NUL terminator included.
pub const REASON_CAP: usize = 128;
/// Number of samples a [`DemoChunk`] carries at most.
pub const DEMO_CHUNK_SAMPLES: usize = 128;
/// Largest number of samples one uploaded demonstration may have (10 minutes at 1 kHz).
pub const MAX_DEMO_SAMPLES: u32 = 600_000;
/// Smallest play speed a `Play` request may ask for (fraction of the taught speed).
pub const PLAY_SPEED_MIN: f64 = 0.05;
/// Largest play speed a `Play` request may ask for.
pub const PLAY_SPEED_MAX: f64 = 4.0;
/// `ControlRequest::flags` bit of `Play`: follow the wearer (estimate the phase, adapt the pace).
pub const PLAY_FLAG_FOLLOW: u32 = 1;
/// Every defined bit of `ControlRequest::flags`; a request with any other bit is refused.
pub const PLAY_FLAGS: u32 = PLAY_FLAG_FOLLOW;
/// Most phases the grid of a skill's phase model may have (the control loop's fixed capacity).
pub const MAX_PHASE_CELLS: usize = 512;

//! `exoteach sim`: plant and daemon as children on a private instance, a simulated human who
//! teaches a task a few times, the daemon's training and playback, and what happened on disk.
//!
//! - [`prng`]: the seeded generator every variation comes from.
//! - [`task`]: the motions the human has in mind (joint space, or task space through IK).
//! - [`human`]: how one demonstration is performed (pace, time warp, hesitation, rests, tremor).
//! - [`teacher`]: the human's hand as a saturated impedance towards the intended posture.
//! - [`script`]: what the teacher does at every cycle of a session.
//! - [`patient`]: the simulated patient of `--patient-pace`, its true phase and its figures.
//! - [`patient_report`]: the patient's log, figure and report section.
//! - [`metrics`]: tracking errors, the distance to the demonstrations, the log's digest.
//! - [`svg`]: the plotting module; [`plots`]: the figures drawn with it.
//! - [`report`]: the SUMMARY line and report.md.
//! - [`children`]: child processes, Ctrl-C, cleanup.
//! - [`config`]: the children's configurations, from the shipped files.
//! - [`link`]: the teacher's side of the shared memory (the lockstep and realtime loops).
//! - [`session`]: one run from start to end, and what it writes.

#[allow(unsafe_code)]
pub mod children;
pub mod config;
pub mod human;
pub mod link;
pub mod metrics;
pub mod patient;
pub mod patient_report;
pub mod plots;
pub mod prng;
pub mod report;
pub mod script;
pub mod session;
pub mod svg;
pub mod task;
pub mod teacher;

pub use children::{ChildDied, ChildError};
pub use config::ConfigError;
pub use link::{Outcome, SessionError};
pub use report::Summary;
pub use script::ScriptError;
pub use session::{Options, SimError, run};
pub use task::TaskKind;

//! The simulated exoskeleton: URDF serial chains, rigid-body dynamics (Pinocchio-style: an immutable
//! [`model::Model`], a preallocated [`data::Data`], one algorithm per module), friction, joint
//! limits, integrators and, with the default feature `process`, the plant process and its command
//! line. A dependent that needs only the dynamics takes the crate with `default-features = false`.
#![warn(missing_docs)]
// Index loops over joints read like the algorithms they implement.
#![allow(clippy::needless_range_loop)]

pub mod aba;
pub mod cholesky;
#[cfg(feature = "process")]
pub mod cli;
pub mod crba;
pub mod data;
pub mod energy;
pub mod friction;
pub mod integrator;
pub mod kinematics;
pub mod limits;
pub mod model;
#[cfg(feature = "process")]
pub mod process;
pub mod rnea;
pub mod rng;
pub mod simulator;
pub mod spatial;
pub mod urdf;

//! The simulated exoskeleton: URDF serial chains, rigid-body dynamics (Pinocchio-style: an immutable
//! `Model`, a preallocated `Data`), friction, joint limits, integrators and the plant process.

pub mod cli;
pub mod process;

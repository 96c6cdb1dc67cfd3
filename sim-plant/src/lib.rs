//! The simulated exoskeleton's dynamics, Pinocchio-style: an immutable [`Model`] that parsers fill
//! ([`urdf::parse`]), a preallocated [`Data`], one algorithm per module; with the default feature
//! `process`, the `exoteach-plant` program (`default-features = false`: the dynamics alone).
//!
//! ```
//! use sim_plant::{Data, energy, gravity, urdf};
//!
//! let model = urdf::parse(include_str!("../../config/robots/exo4.urdf"), "exo4.urdf")?;
//! let mut data = Data::new(&model);
//! let q = [0.3, 0.2, -0.1, 0.8];
//! let g = gravity(&model, &mut data, &q).to_vec();
//! // The gravity torques are the gradient of the potential energy (central differences).
//! for i in 0..model.nv() {
//!     let (mut up, mut down) = (q, q);
//!     up[i] += 1e-6;
//!     down[i] -= 1e-6;
//!     let slope = (energy::potential(&model, &mut data, &up)
//!         - energy::potential(&model, &mut data, &down))
//!         / 2e-6;
//!     assert!((g[i] - slope).abs() < 1e-6, "joint {i}: {} N m, dV/dq {slope}", g[i]);
//! }
//! assert!(g.iter().any(|t| t.abs() > 1.0), "the arm is held against gravity: {g:?}");
//! # Ok::<(), sim_plant::UrdfError>(())
//! ```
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

pub use aba::aba;
pub use cholesky::{effective_inertia, forward_dynamics};
pub use crba::crba;
pub use data::Data;
pub use friction::FrictionMode;
pub use integrator::Integrator;
pub use kinematics::{forward_kinematics, tip_position};
pub use model::{Body, Joint, Limits, Model, Tip};
pub use rnea::{gravity, nonlinear_effects, rnea};
pub use simulator::{SimError, SimOptions, Simulator, State, StepError};
pub use spatial::{Inertia, Placement};
pub use urdf::UrdfError;

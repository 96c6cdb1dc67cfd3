//! The simulated plant's tests, one binary: dynamics against Pinocchio and physical laws, the
//! URDF rules, `exoteach-plant simulate`, and the plant process over iceoryx2.

mod cli_simulate;
mod common;
mod damping;
mod equivalence;
mod invariants;
mod physics;
mod pinocchio;
mod process_lockstep;
mod process_realtime;
mod real_robots;
mod shipped_robots;
mod urdf_errors;

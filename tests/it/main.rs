//! The system tests: daemon, plant and clients as real processes, one binary.

mod faults;
mod follow;
mod python_client;
mod restart;
mod security;
mod skill_limits;
mod storage;
mod system;
mod systemd_units;

//! The system tests: daemon, plant and clients as real processes, one binary.

mod faults;
mod python_client;
mod restart;
mod storage;
mod system;
mod systemd_units;

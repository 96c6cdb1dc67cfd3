//! The integration tests of the command line, one binary: each module is one former test file.

mod console_cli;
mod hmm_cli;
mod learn_cli;
#[allow(unsafe_code)]
mod record;
mod sim_patient;
#[allow(unsafe_code)]
mod sim_system;

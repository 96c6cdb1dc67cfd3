//! The integration tests of the command line, one binary: each module is one former test file.

mod hmm_cli;
mod learn_cli;
mod record;
mod sim_system;

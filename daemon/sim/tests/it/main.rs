//! The integration tests of `exoteach sim`, one binary: each module is one former test file.

mod sim_teacher;

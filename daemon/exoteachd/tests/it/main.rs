//! The integration tests of the daemon runtime, one binary: each module is one former test file.

mod loop_thread;
mod robot_limits;
mod storage_files;

//! The integration tests of the daemon runtime, one binary: each module is one former test file.

mod storage_files;

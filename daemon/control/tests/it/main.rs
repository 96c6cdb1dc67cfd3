//! The integration tests of the control library, one binary: each module is one former test file.

mod control_minjerk;
mod control_pid;
mod control_safety;
mod fault_hold;
mod modes_table;

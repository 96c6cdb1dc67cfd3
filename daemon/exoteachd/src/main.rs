//! `exoteachd`: the control daemon.

use std::process::ExitCode;

use clap::Parser;
use exoteachd::daemon::{Args, run};
use exoteachd::rt_alloc::RtAllocator;

/// The control thread's small allocations (iceoryx2's, per published sample) from a static pool.
#[global_allocator]
static GLOBAL: RtAllocator<std::alloc::System> = RtAllocator::new(std::alloc::System);

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("exoteachd: {message}");
            ExitCode::FAILURE
        }
    }
}

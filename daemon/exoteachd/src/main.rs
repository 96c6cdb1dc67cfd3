//! `exoteachd`: the control daemon.

use std::process::ExitCode;

use clap::Parser;
use exoteachd::daemon::{Args, run};
use exoteachd::rt_alloc::RtAllocator;

/// The control thread's small allocations (iceoryx2's, per published sample) from a static pool.
#[global_allocator]
static GLOBAL: RtAllocator<std::alloc::System> = RtAllocator::new(std::alloc::System);

fn main() -> ExitCode {
    // Before any thread: what each thread locks under mlockall (docs/decisions.md, Memory).
    shared_types::rt::tune_malloc();
    shared_types::rt::small_default_stacks();
    let args = Args::parse();
    shared_types::log::init();
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            tracing::error!("{error}");
            ExitCode::FAILURE
        }
    }
}

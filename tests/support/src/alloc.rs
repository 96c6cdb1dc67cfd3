//! A global allocator that counts, per thread, the calls that reach it, for the tests that prove
//! code allocation-free. A test binary installs it (or wraps it, as the daemon's pool does):
//! `#[global_allocator] static GLOBAL: Counting = Counting;`.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
    static IS_WATCHED: Cell<bool> = const { Cell::new(false) };
}

/// The allocations, reallocations and frees of every watched thread ([`watch_this_thread`]).
static WATCHED: AtomicU64 = AtomicU64::new(0);

fn count() {
    // `try_with`: the allocator may run while the thread-locals are being destroyed.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
    if IS_WATCHED.try_with(Cell::get).unwrap_or(false) {
        WATCHED.fetch_add(1, Ordering::Relaxed);
    }
}

/// Counts every allocation, reallocation and free, then lets the system allocator do it.
pub struct Counting;

// SAFETY: every call is forwarded unchanged to the system allocator; counting touches only
// const-initialised thread-local Cells and a static atomic, whose access never allocates.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: forwarded with the caller's layout.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: forwarded with the caller's layout.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: forwarded unchanged.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        count();
        // SAFETY: forwarded with the caller's pointer and layout.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// This thread's calls of the allocator so far (other threads do not disturb it).
pub fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

/// From now on, this thread's calls also count in [`watched`] (for a thread the test does not
/// run itself, such as the daemon's control thread).
pub fn watch_this_thread() {
    IS_WATCHED.with(|w| w.set(true));
}

/// The calls of every watched thread so far.
pub fn watched() -> u64 {
    WATCHED.load(Ordering::Relaxed)
}

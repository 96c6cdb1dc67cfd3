//! The daemon's global allocator: on the threads that ask for it (the control thread) blocks of
//! up to [`SLOT_BYTES`] come from [`POOL_SLOTS`] static slots, one atomic operation each;
//! everything else goes to the inner allocator unchanged (why: docs/decisions.md, Runtime).

use std::alloc::{GlobalAlloc, Layout};
use std::cell::{Cell, UnsafeCell};
use std::sync::atomic::{AtomicU64, Ordering};

/// Bytes per slot: the largest allocation the pool serves.
pub const SLOT_BYTES: usize = 256;
/// Slots in the pool (one bit each in the free mask).
pub const POOL_SLOTS: usize = 64;
/// The strictest alignment the pool serves (every slot starts on it).
const SLOT_ALIGN: usize = 64;

#[repr(C, align(64))]
struct Slots([UnsafeCell<[u8; SLOT_BYTES]>; POOL_SLOTS]);

// SAFETY: a slot is only ever accessed through the pointer handed out by `take`, and the free
// mask hands each slot to one owner at a time (a bit is cleared by exactly one successful
// compare-exchange and set again only by the owner's dealloc).
unsafe impl Sync for Slots {}

static SLOTS: Slots = Slots([const { UnsafeCell::new([0; SLOT_BYTES]) }; POOL_SLOTS]);
/// Bit i set: slot i is free.
static FREE: AtomicU64 = AtomicU64::new(u64::MAX);
/// Allocations the pool could not serve on a pooled thread (full, too large, too aligned).
static MISSES: AtomicU64 = AtomicU64::new(0);

thread_local! {
    static POOLED: Cell<bool> = const { Cell::new(false) };
}

/// Serves this thread's small allocations from the pool from now on (the control thread calls
/// it first thing). Without [`RtAllocator`] as the global allocator it changes nothing.
pub fn pool_this_thread() {
    POOLED.with(|p| p.set(true));
}

/// Allocations on pooled threads that went to the inner allocator, since the start.
pub fn misses() -> u64 {
    MISSES.load(Ordering::Relaxed)
}

/// The pool in front of an inner allocator (the system's in exoteachd).
pub struct RtAllocator<A> {
    inner: A,
}

impl<A> RtAllocator<A> {
    /// The pool in front of `inner`.
    pub const fn new(inner: A) -> Self {
        RtAllocator { inner }
    }
}

fn base() -> usize {
    SLOTS.0.as_ptr() as usize
}

/// The slot `ptr` points to, if it is one of the pool's.
fn slot_of(ptr: *mut u8) -> Option<usize> {
    let offset = (ptr as usize).wrapping_sub(base());
    (offset < SLOT_BYTES * POOL_SLOTS).then_some(offset / SLOT_BYTES)
}

/// Takes a free slot, if any.
fn take() -> Option<*mut u8> {
    let mut free = FREE.load(Ordering::Acquire);
    while free != 0 {
        let i = free.trailing_zeros() as usize;
        match FREE.compare_exchange_weak(
            free,
            free & !(1u64 << i),
            Ordering::AcqRel,
            Ordering::Acquire,
        ) {
            Ok(_) => return Some(SLOTS.0[i].get().cast::<u8>()),
            Err(now) => free = now,
        }
    }
    None
}

fn fits(layout: &Layout) -> bool {
    layout.size() <= SLOT_BYTES && layout.align() <= SLOT_ALIGN
}

// SAFETY: pool pointers are distinct, live slots of a static (never freed), aligned to
// SLOT_ALIGN and SLOT_BYTES long, handed out only for layouts that fit; each is returned by
// dealloc exactly once (the caller's contract) and then marked free. Every other request is
// forwarded unchanged to `inner`, whose pointers never lie inside the static pool.
unsafe impl<A: GlobalAlloc> GlobalAlloc for RtAllocator<A> {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if POOLED.with(Cell::get) {
            if fits(&layout)
                && let Some(ptr) = take()
            {
                return ptr;
            }
            MISSES.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded with the caller's layout.
        unsafe { self.inner.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if POOLED.with(Cell::get) {
            if fits(&layout)
                && let Some(ptr) = take()
            {
                // SAFETY: a slot of SLOT_BYTES >= layout.size() bytes, owned by this caller.
                unsafe { std::ptr::write_bytes(ptr, 0, layout.size()) };
                return ptr;
            }
            MISSES.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded with the caller's layout (the inner allocator's calloc keeps large
        // zeroed blocks lazy).
        unsafe { self.inner.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        match slot_of(ptr) {
            Some(i) => {
                FREE.fetch_or(1u64 << i, Ordering::Release);
            }
            // SAFETY: not a pool pointer, so the inner allocator's, with the caller's layout.
            None => unsafe { self.inner.dealloc(ptr, layout) },
        }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if slot_of(ptr).is_some() && new_size <= SLOT_BYTES {
            // The slot holds SLOT_BYTES bytes at SLOT_ALIGN: the block already fits.
            return ptr;
        }
        if slot_of(ptr).is_none() && !POOLED.with(Cell::get) {
            // SAFETY: the inner allocator's pointer, forwarded unchanged.
            return unsafe { self.inner.realloc(ptr, layout, new_size) };
        }
        // SAFETY: the caller guarantees a valid layout for new_size; a new block, the copy of the
        // smaller of the two sizes, then the old block freed (the GlobalAlloc contract).
        unsafe {
            let new_layout = Layout::from_size_align_unchecked(new_size, layout.align());
            let new = self.alloc(new_layout);
            if !new.is_null() {
                std::ptr::copy_nonoverlapping(ptr, new, layout.size().min(new_size));
                self.dealloc(ptr, layout);
            }
            new
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pool logic on its own (the test binary keeps the system allocator).
    #[test]
    fn slots_are_taken_once_returned_once_and_recognised() {
        let a = take().expect("a slot");
        let b = take().expect("another slot");
        assert_ne!(a, b);
        assert_eq!(a as usize % SLOT_ALIGN, 0);
        assert!(slot_of(a).is_some() && slot_of(b).is_some());
        let outside = Box::into_raw(Box::new(0u64)).cast::<u8>();
        assert_eq!(slot_of(outside), None);
        assert_eq!(slot_of(std::ptr::null_mut()), None);
        // SAFETY: the box allocated above, freed once.
        drop(unsafe { Box::from_raw(outside.cast::<u64>()) });
        let allocator = RtAllocator::new(std::alloc::System);
        let layout = Layout::from_size_align(64, 8).expect("layout");
        // SAFETY: pool pointers returned to the allocator that owns the pool, once each.
        unsafe {
            allocator.dealloc(a, layout);
            allocator.dealloc(b, layout);
        }
    }

    #[test]
    fn pooled_threads_share_the_pool_without_losing_a_byte() {
        let allocator: &'static RtAllocator<std::alloc::System> =
            Box::leak(Box::new(RtAllocator::new(std::alloc::System)));
        let workers: Vec<_> = (0..4u8)
            .map(|w| {
                std::thread::spawn(move || {
                    pool_this_thread();
                    let layout = Layout::from_size_align(96, 16).expect("layout");
                    for round in 0..20_000u32 {
                        // SAFETY: a fresh block of `layout`, written and read within it, then
                        // freed once with the same layout.
                        unsafe {
                            let p = allocator.alloc(layout);
                            assert!(!p.is_null());
                            let tag = w.wrapping_add(round as u8);
                            std::ptr::write_bytes(p, tag, 96);
                            std::thread::yield_now();
                            assert!((0..96).all(|k| *p.add(k) == tag), "a slot was shared");
                            allocator.dealloc(p, layout);
                        }
                    }
                })
            })
            .collect();
        for w in workers {
            w.join().expect("worker");
        }
        // Large blocks bypass the pool, a pooled block grows in place within its slot and out of
        // it beyond, and zeroed blocks are zero.
        pool_this_thread();
        let small = Layout::from_size_align(32, 8).expect("layout");
        // SAFETY: blocks of the given layouts, filled, grown with realloc, checked, freed once.
        unsafe {
            let z = allocator.alloc_zeroed(small);
            assert!(slot_of(z).is_some() && (0..32).all(|k| *z.add(k) == 0));
            allocator.dealloc(z, small);
            let p = allocator.alloc(small);
            assert!(slot_of(p).is_some());
            std::ptr::write_bytes(p, 7, 32);
            let p = allocator.realloc(p, small, 200);
            assert!(slot_of(p).is_some(), "grown within its slot");
            let q = allocator.realloc(p, Layout::from_size_align(200, 8).expect("layout"), 4096);
            assert!(slot_of(q).is_none());
            assert!((0..32).all(|k| *q.add(k) == 7));
            allocator.dealloc(q, Layout::from_size_align(4096, 8).expect("layout"));
        }
    }
}

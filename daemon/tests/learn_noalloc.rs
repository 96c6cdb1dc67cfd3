//! Evaluating q*(t) allocates nothing: a counting global allocator around the evaluation loop.

mod learn_support;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use exoteach::learn::config::{Interpolation, LearnConfig};
use exoteach::learn::train::train;
use exoteach::learn::trajectory::Trajectory;
use learn_support::*;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards every call unchanged to the system allocator; it only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn evaluation_allocates_nothing() {
    let demos: Vec<_> = (0..3)
        .map(|r| {
            demo(
                Path::Circle,
                Timing::uniform(1.5 + 0.2 * r as f64),
                1000.0,
                1e-4,
                r,
                "d",
            )
        })
        .collect();
    for interpolation in [Interpolation::Pchip, Interpolation::ClampedSpline] {
        let config = LearnConfig {
            interpolation,
            ..LearnConfig::default()
        };
        let skill = train(&demos, &config, None, &mut |_| {}).unwrap();
        let traj = Trajectory::from_skill(&skill, Some(2.0)).unwrap();
        let (mut q, mut dq, mut ddq) = ([0.0; 8], [0.0; 8], [0.0; 8]);
        let mut checksum = 0.0;
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        for k in 0..=20_000 {
            // Includes times before 0 and after the end (clamped) and a NaN.
            let t = -0.5 + 3.0 * k as f64 / 20_000.0;
            traj.evaluate(t, &mut q, &mut dq, &mut ddq);
            checksum += q[0] + dq[1] + ddq[0];
        }
        traj.evaluate(f64::NAN, &mut q, &mut dq, &mut ddq);
        let after = ALLOCATIONS.load(Ordering::SeqCst);
        assert_eq!(after - before, 0, "allocations during evaluation");
        assert!(checksum.is_finite());
        // The counter does count: building a trajectory allocates.
        let _again = Trajectory::from_skill(&skill, None).unwrap();
        assert!(ALLOCATIONS.load(Ordering::SeqCst) > after);
    }
}

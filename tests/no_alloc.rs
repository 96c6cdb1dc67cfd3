//! The control loop's step allocates nothing: a counting allocator watches this thread while the
//! loop runs idle, hold, teach (recording into its preallocated buffer), play (approach, track,
//! hold the end) and fault for many cycles.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::Arc;

use exoteach::control::Motion;
use exoteach::learn::config::LearnConfig;
use exoteach::learn::demo::Demo;
use exoteach::learn::trajectory::Trajectory;
use exoteach::runtime::config::{DaemonConfig, Overrides};
use exoteach::runtime::control_loop::{Command, ControlLoop, Sensed, SharedReference};
use exoteach::runtime::daemon::build_loop;
use exoteach::runtime::modes::Mode;
use exoteach_system_tests::{Q0, reach_csv, workspace};

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

/// Counts the allocations of each thread, then lets the system allocator do them.
struct Counting;

// SAFETY: every call is forwarded unchanged to the system allocator; the counter is a
// const-initialised thread-local Cell, whose access never allocates.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        // SAFETY: forwarded with the caller's layout.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        // SAFETY: forwarded with the caller's pointer and layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        // SAFETY: forwarded unchanged.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

/// The loop as the shipped configuration sets it up, and a skill trained on three reaches.
fn exo4() -> (ControlLoop, SharedReference) {
    let config = DaemonConfig::load(
        &workspace().join("config/exoteach.toml"),
        &Overrides::default(),
    )
    .expect("shipped configuration");
    let (core, _) = build_loop(&config).expect("loop");
    let demos: Vec<Demo> = (0..3)
        .map(|r| {
            Demo::parse_csv(&reach_csv(2.0 + 0.4 * r as f64, 0.3), &format!("demo {r}"))
                .expect("demo")
        })
        .collect();
    let skill = exoteach::learn::train::train(&demos, &LearnConfig::default(), None, &mut |_| {})
        .expect("train");
    let trajectory: SharedReference =
        Arc::new(Trajectory::from_skill(&skill, None).expect("trajectory"));
    (core, trajectory)
}

#[test]
fn the_loop_step_allocates_nothing_in_any_mode() {
    // The counter sees this thread's allocations (so a zero below means something).
    let probe = allocations();
    drop(std::hint::black_box(Box::new(1u64)));
    assert_eq!(allocations(), probe + 2, "one allocation and one free");
    let (mut core, trajectory) = exo4();
    let dt = 0.001;
    let mut t = 0.0;
    let mut q = Q0;
    // Everything the loop is handed is built before counting; dropping it happens after.
    let play = Command::Play {
        reference: Arc::clone(&trajectory),
        speed: 1.0,
    };
    let mut retired = Vec::with_capacity(4);
    let before = allocations();
    let step = |core: &mut ControlLoop, t: &mut f64, q: &[f64; 4]| {
        *t += dt;
        let sensed = Sensed {
            motion: Motion::at_rest(q),
            age_ns: 0,
        };
        core.update(*t, dt, &sensed);
    };
    for _ in 0..1000 {
        step(&mut core, &mut t, &q);
    }
    assert_eq!(
        core.apply(Command::Teach).map(|_| core.mode()),
        Ok(Mode::Teach)
    );
    for k in 0..20_000 {
        q[0] = 0.3 + 0.3 * (k as f64 * 1e-3).sin();
        step(&mut core, &mut t, &q);
    }
    assert_eq!(core.apply(Command::TeachStop), Ok(Mode::Hold));
    let recording = core.take_finished();
    for _ in 0..1000 {
        step(&mut core, &mut t, &q);
    }
    assert_eq!(core.apply(play), Ok(Mode::Play));
    let mut cycles = 0;
    while core.mode() == Mode::Play && cycles < 20_000 {
        // Follow the reference exactly, as a perfect plant would.
        let desired = *core.desired();
        q.copy_from_slice(&desired.q[..4]);
        step(&mut core, &mut t, &q);
        cycles += 1;
    }
    if let Some(old) = core.take_retired() {
        retired.push(old);
    }
    assert_eq!(core.mode(), Mode::Hold, "the skill played to its end");
    q[3] = 3.0; // beyond the elbow's limit
    step(&mut core, &mut t, &q);
    assert_eq!(core.mode(), Mode::Fault);
    for _ in 0..1000 {
        step(&mut core, &mut t, &q);
    }
    let counted = allocations() - before;
    assert!(cycles > 2000, "{cycles} play cycles");
    assert_eq!(recording.map(|r| r.len()), Some(20_000));
    assert_eq!(retired.len(), 1);
    assert_eq!(counted, 0, "the loop allocated or freed {counted} times");
}

//! Evaluating q*(t) allocates nothing: a counting global allocator around the evaluation loop.

use exoteach_learn::config::LearnConfig;
use exoteach_learn::interp::Interpolation;
use exoteach_learn::train::train;
use exoteach_learn::trajectory::Trajectory;
use exoteach_test_support::alloc::{Counting, allocations};
use exoteach_test_support::learn::*;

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
        let skill = train(&demos, &config, None, 1, &mut |_| {}).unwrap();
        let traj = Trajectory::from_skill(&skill, Some(2.0)).unwrap();
        let (mut q, mut dq, mut ddq) = ([0.0; 8], [0.0; 8], [0.0; 8]);
        let mut checksum = 0.0;
        let before = allocations();
        for k in 0..=20_000 {
            // Includes times before 0 and after the end (clamped) and a NaN.
            let t = -0.5 + 3.0 * k as f64 / 20_000.0;
            traj.evaluate(t, &mut q, &mut dq, &mut ddq);
            checksum += q[0] + dq[1] + ddq[0];
        }
        traj.evaluate(f64::NAN, &mut q, &mut dq, &mut ddq);
        let after = allocations();
        assert_eq!(after - before, 0, "allocations during evaluation");
        assert!(checksum.is_finite());
        // The counter does count: building a trajectory allocates.
        let _again = Trajectory::from_skill(&skill, None).unwrap();
        assert!(allocations() > after);
    }
}

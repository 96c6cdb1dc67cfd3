//! The real-time calls allocate nothing: a counting global allocator around one control step
//! (min-jerk evaluation, safety check, fault torque, PID update) repeated over many cycles.

use exoteach_control::minjerk::MinJerk;
use exoteach_control::pid::{AntiWindup, Gains, Pid, PidConfig, VelocitySource};
use exoteach_control::safety::{SafetyConfig, SafetyLimits};
use exoteach_control::{JointVec, Motion};
use exoteach_test_support::alloc::{Counting, allocations};
use shared_types::MAX_JOINTS;
use sim_plant::model::Limits;

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn control_step_allocates_nothing() {
    let n = 4;
    let limits = [Limits {
        lower: -2.0,
        upper: 2.0,
        velocity: 5.0,
        effort: 30.0,
    }; 4];
    let safety = SafetyLimits::new(&limits, &SafetyConfig::default()).unwrap();
    let mut config = PidConfig::pd(&[100.0; 4], &[10.0; 4]);
    config.ki = vec![50.0; 4];
    let variants = [
        (AntiWindup::Conditional, VelocitySource::Measured),
        (AntiWindup::BackCalculation, VelocitySource::Measured),
        (AntiWindup::None, VelocitySource::Differentiated),
    ];
    let mut pids: Vec<Pid> = variants
        .into_iter()
        .map(|(a, v)| {
            config.anti_windup = a;
            config.velocity = v;
            Pid::new(Gains::new(&config, &[30.0; 4]).unwrap())
        })
        .collect();
    let segment = MinJerk::new(&[0.0; 4], &[1.0, -0.5, 0.3, 0.8], 1.5).unwrap();
    let mut reference = Motion::ZERO;
    let mut ddq: JointVec = [0.0; MAX_JOINTS];
    let mut tau: JointVec = [0.0; MAX_JOINTS];
    let mut measured = Motion::ZERO;
    let mut faults = 0;

    let before = allocations();
    for k in 0..5000 {
        let t = k as f64 * 1e-3;
        segment.evaluate(t, &mut reference.q, &mut reference.dq, &mut ddq);
        // A lagging measurement, with a NaN now and then and a varying period.
        for i in 0..n {
            measured.q[i] = reference.q[i] * 0.9;
            measured.dq[i] = if k % 997 == 0 {
                f64::NAN
            } else {
                reference.dq[i]
            };
        }
        let age_ns = if k % 1999 == 0 { 1_000_000_000 } else { 0 };
        match safety.check(&measured, age_ns) {
            Ok(()) => {
                let pid = &mut pids[k % 3];
                pid.update(
                    &reference,
                    &measured,
                    &ddq,
                    1e-3 + (k % 5) as f64 * 1e-5,
                    &mut tau,
                );
            }
            Err(_) => {
                faults += 1;
                safety.fault_torque(&ddq, &measured.dq, &mut tau);
            }
        }
    }
    let after = allocations();
    assert_eq!(after - before, 0, "the control step allocated");
    // The loop did exercise both branches and produced torques.
    assert!(faults >= 6, "faults {faults}");
    assert!(tau[..n].iter().all(|v| v.is_finite()));
    // The counter does count: a control that allocates is seen.
    let before = allocations();
    drop(std::hint::black_box(vec![1u8; 16]));
    assert_eq!(allocations() - before, 2, "one allocation and one free");
}

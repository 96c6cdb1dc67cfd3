//! One control cycle for the 4-joint exoskeleton: the reference from a minimum-jerk segment
//! (a stand-in for the learner's trajectory evaluation, same O(1) cost class), the safety check,
//! and the PID update; and each part alone.
//!
//! `cargo bench -p exoteach-control --bench control`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use exoteach_control::minjerk::MinJerk;
use exoteach_control::pid::{Gains, Pid, PidConfig};
use exoteach_control::safety::{SafetyConfig, SafetyLimits};
use exoteach_control::{JointVec, Motion};
use shared_types::MAX_JOINTS;
use sim_plant::model::Limits;

struct Cycle {
    segment: MinJerk,
    safety: SafetyLimits,
    pid: Pid,
    measured: Motion,
    gravity: JointVec,
}

impl Cycle {
    fn new() -> Cycle {
        let limits = [Limits {
            lower: -2.0,
            upper: 2.0,
            velocity: 5.0,
            effort: 30.0,
        }; 4];
        let mut config = PidConfig::pd(&[120.0, 120.0, 80.0, 40.0], &[8.0, 8.0, 5.0, 2.0]);
        config.ki = vec![20.0; 4];
        Cycle {
            segment: MinJerk::new(&[0.0; 4], &[1.0, -0.5, 0.3, 0.8], 1.5).unwrap(),
            safety: SafetyLimits::new(&limits, &SafetyConfig::default()).unwrap(),
            pid: Pid::new(Gains::new(&config, &[30.0; 4]).unwrap()),
            measured: Motion::at_rest(&[0.1, -0.1, 0.05, 0.2]),
            gravity: [0.0; MAX_JOINTS],
        }
    }

    /// One cycle at time `t`; returns the torque (damping if the state is unsafe).
    fn step(&mut self, t: f64) -> JointVec {
        let mut reference = Motion::ZERO;
        let mut ddq = [0.0; MAX_JOINTS];
        let mut tau = [0.0; MAX_JOINTS];
        self.segment
            .evaluate(t, &mut reference.q, &mut reference.dq, &mut ddq);
        match self.safety.check(&self.measured, 200_000) {
            Ok(()) => self
                .pid
                .update(&reference, &self.measured, &self.gravity, 1e-3, &mut tau),
            Err(_) => self
                .safety
                .fault_torque(&self.gravity, &self.measured.dq, &mut tau),
        }
        tau
    }
}

fn control(c: &mut Criterion) {
    let mut cycle = Cycle::new();
    let mut t = 0.0;
    c.bench_function("control_cycle_4_joints", |b| {
        b.iter(|| {
            t = if t > 1.5 { 0.0 } else { t + 1e-3 };
            black_box(cycle.step(black_box(t)))
        })
    });
    let mut cycle = Cycle::new();
    let mut out = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
    c.bench_function("minjerk_evaluate_4_joints", |b| {
        b.iter(|| {
            cycle
                .segment
                .evaluate(black_box(0.7), &mut out.0, &mut out.1, &mut out.2);
            black_box(&out);
        })
    });
    c.bench_function("safety_check_4_joints", |b| {
        b.iter(|| black_box(cycle.safety.check(black_box(&cycle.measured), 200_000)))
    });
    let reference = Motion::at_rest(&[0.5, 0.2, -0.1, 0.4]);
    let mut tau = [0.0; MAX_JOINTS];
    c.bench_function("pid_update_4_joints", |b| {
        b.iter(|| {
            cycle.pid.update(
                black_box(&reference),
                black_box(&cycle.measured),
                &cycle.gravity,
                1e-3,
                &mut tau,
            );
            black_box(&tau);
        })
    });
}

/// One step of the phase estimator (the forward filter over its window) for a 4-joint skill on
/// the grid training writes (201 phases), a wearer moving along it at the skill's pace.
fn estimator(c: &mut Criterion) {
    use exoteach_control::Reference;
    use exoteach_control::follow::{FollowConfig, PhaseFilter, PhaseModel};
    let path = MinJerk::new(&[0.0, 0.2, 0.0, 0.5], &[0.8, 0.4, 0.2, 1.2], 2.0).unwrap();
    let model = PhaseModel::new(&path, &vec![vec![0.02; 201]; 4], 0.02).unwrap();
    let config = FollowConfig::default();
    let mut filter = PhaseFilter::default();
    let rate = 1.0 / path.duration();
    let mut s: f64 = 0.2;
    filter.start(&model, s, rate);
    let (mut q, mut dq, mut ddq) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS], [0.0; 4]);
    c.bench_function("follow_estimator_step_4_joints", |b| {
        b.iter(|| {
            s += rate * 1e-3;
            if s > 0.8 {
                s = 0.2;
                filter.start(&model, s, rate);
            }
            Reference::evaluate(&path, s * 2.0, &mut q[..4], &mut dq[..4], &mut ddq);
            black_box(filter.step(&model, &config, black_box(&q), black_box(&dq), 1e-3))
        })
    });
}

criterion_group!(benches, control, estimator);
criterion_main!(benches);

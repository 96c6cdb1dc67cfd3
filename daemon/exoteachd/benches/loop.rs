//! One control step (`ControlLoop::update`) of the shipped exo4 configuration: play (trajectory
//! evaluation, inverse-dynamics feed-forward, PD, safety), play following the wearer (the phase
//! filter, pace, gain schedule, yield watch on top) and hold (gravity, PD, safety).
//!
//! `cargo bench -p exoteachd --bench loop`

use std::hint::black_box;
use std::path::Path;
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use exoteach_control::Motion;
use exoteach_control::control_loop::{Command, ControlLoop, Sensed, SharedReference};
use exoteach_learn::config::LearnConfig;
use exoteach_learn::demo::Demo;
use exoteach_learn::trajectory::Trajectory;
use exoteachd::config::{DaemonConfig, Overrides};
use exoteachd::daemon::build_loop;
use exoteachd::skills::Playable;
use shared_types::Mode;

const JOINTS: [&str; 4] = [
    "shoulder_flexion",
    "shoulder_abduction",
    "shoulder_rotation",
    "elbow_flexion",
];
const Q0: [f64; 4] = [0.0, 0.2, 0.0, 0.5];

/// A reach out and back taking `duration` s, sampled at 200 Hz.
fn reach(duration: f64) -> Demo {
    let goal = [0.9, 0.6, 0.3, 1.4];
    let n = (duration * 200.0) as usize + 1;
    let t: Vec<f64> = (0..n).map(|k| k as f64 / 200.0).collect();
    let q = (0..4)
        .map(|i| {
            t.iter()
                .map(|&t| {
                    let s = (std::f64::consts::PI * t / duration).sin().powi(2);
                    Q0[i] + (goal[i] - Q0[i]) * s
                })
                .collect()
        })
        .collect();
    let joints = JOINTS.iter().map(|j| j.to_string()).collect();
    Demo::new(format!("reach {duration}"), joints, t, q).expect("demo")
}

fn setup() -> (ControlLoop, SharedReference) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/exoteach.toml");
    let config = DaemonConfig::load(&path, &Overrides::default()).expect("shipped configuration");
    let (core, robot) = build_loop(&config).expect("loop");
    let demos = [reach(2.0), reach(2.4), reach(2.8)];
    let skill = exoteach_learn::train::train(&demos, &LearnConfig::default(), None, 1, &mut |_| {})
        .expect("train");
    let trajectory: SharedReference = Arc::new(
        Playable::new(
            Trajectory::from_skill(&skill, None).expect("trajectory"),
            skill.phase.as_ref(),
            exoteach_control::FollowConfig::default().spread_floor_rad,
            &robot.limits.velocity()[..robot.joints.len()],
        )
        .expect("phase model"),
    );
    (core, trajectory)
}

fn at(q: &[f64]) -> Sensed {
    Sensed {
        motion: Motion::at_rest(q),
        age_ns: 0,
        stamp: None,
    }
}

fn step(c: &mut Criterion) {
    let dt = 0.001;
    let (mut core, trajectory) = setup();
    core.update(0.0, dt, &at(&Q0));
    core.apply(Command::Play {
        reference: trajectory,
        options: shared_types::PlayOptions::fixed(1.0),
    })
    .expect("play");
    core.update(dt, dt, &at(&Q0));
    // Past the approach (0.5 s here), inside the skill (about 2.2 s): the tracking phase.
    let t = 1.5;
    core.update(t, dt, &at(&Q0));
    let sensed = at(&core.desired().q[..4]);
    assert_eq!(core.mode(), Mode::Play);
    c.bench_function("step/play", |b| {
        b.iter(|| *core.update(black_box(t), dt, black_box(&sensed)))
    });
    assert_eq!(core.mode(), Mode::Play, "the benchmark measured play");

    // Following: past the approach, the wearer led along the skill, then standing there (the
    // reference waits for them: a steady state with the whole following step running).
    let (mut core, trajectory) = setup();
    core.update(0.0, dt, &at(&Q0));
    core.apply(Command::Play {
        reference: trajectory,
        options: shared_types::PlayOptions::following(1.0, 0.8),
    })
    .expect("play");
    let mut t = dt;
    while core.phase() < 0.3 && t < 10.0 {
        t += dt;
        let desired = *core.desired();
        core.update(
            t,
            dt,
            &Sensed {
                motion: desired,
                age_ns: 0,
                stamp: None,
            },
        );
    }
    let sensed = at(&core.desired().q[..4]);
    assert!(core.follow_state().is_some(), "following");
    c.bench_function("step/play_follow", |b| {
        b.iter(|| *core.update(black_box(t), dt, black_box(&sensed)))
    });
    assert_eq!(core.mode(), Mode::Play, "the benchmark measured play");
    assert!(
        core.follow_state().is_some(),
        "the benchmark measured following"
    );

    let (mut core, _) = setup();
    core.update(0.0, dt, &at(&Q0));
    core.apply(Command::Hold).expect("hold");
    core.update(dt, dt, &at(&Q0));
    let sensed = at(&Q0);
    c.bench_function("step/hold", |b| {
        b.iter(|| *core.update(black_box(2.0 * dt), dt, black_box(&sensed)))
    });
}

criterion_group!(benches, step);
criterion_main!(benches);

//! The learner's speed targets, `cargo bench -p exoteach-learn --bench learn`: training a 4-joint
//! skill from 5 demonstrations of 3,000 samples (under 100 ms) and evaluating q*(t) (under 100 ns
//! a sample). The medians measured are in README.md's "Measured" table.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use exoteach_learn::config::LearnConfig;
use exoteach_learn::demo::Demo;
use exoteach_learn::train::train;
use exoteach_learn::trajectory::Trajectory;

const JOINTS: usize = 4;
const SAMPLES: usize = 3000;

/// A reaching-and-returning motion of an exoskeleton's 4 joints at 1 kHz, with a per-demonstration
/// time warp, rests and deterministic sensor noise.
fn demo(r: usize) -> Demo {
    let names: Vec<String> = [
        "shoulder_abduction",
        "shoulder_flexion",
        "shoulder_rotation",
        "elbow",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let warp = 0.4 * (r as f64 - 2.0) / 2.0;
    let rest = (100 + 40 * r, 200 - 30 * r);
    let motion = SAMPLES - rest.0 - rest.1;
    let mut state = 0x2545_f491_4f6c_dd1d_u64 ^ (r as u64 + 1);
    let mut noise = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 4e-4
    };
    let t: Vec<f64> = (0..SAMPLES).map(|l| l as f64 * 0.001).collect();
    let mut q: Vec<Vec<f64>> = (0..JOINTS).map(|_| Vec::with_capacity(SAMPLES)).collect();
    for l in 0..SAMPLES {
        let x = ((l as f64 - rest.0 as f64) / motion as f64).clamp(0.0, 1.0);
        let s = x + warp * (std::f64::consts::PI * x).sin() / std::f64::consts::PI;
        let phase = std::f64::consts::PI * (s * s * s * (10.0 - 15.0 * s + 6.0 * s * s));
        let angles = [
            0.6 * phase.sin(),
            0.9 * (1.0 - phase.cos()) / 2.0,
            0.3 * (2.0 * phase).sin(),
            0.2 + 1.1 * (phase / 2.0).sin(),
        ];
        for (i, a) in angles.iter().enumerate() {
            q[i].push(a + noise());
        }
    }
    Demo::new(format!("demo{r}"), names, t, q).expect("valid demonstration")
}

fn benches(c: &mut Criterion) {
    let demos: Vec<Demo> = (0..5).map(demo).collect();
    let config = LearnConfig::default();
    let skill = train(&demos, &config, None, 1, &mut |_| {}).expect("trains");
    // The joints on as many threads as the machine has, and all on one.
    let machine = std::thread::available_parallelism().map_or(1, |t| t.get());
    for threads in [machine, 1]
        .into_iter()
        .take(if machine > 1 { 2 } else { 1 })
    {
        let name = format!("train 4 joints x 5 demos x 3000 samples, {threads} thread(s)");
        c.bench_function(&name, |b| {
            b.iter(|| {
                train(black_box(&demos), &config, None, threads, &mut |_| {}).expect("trains")
            })
        });
    }
    let traj = Trajectory::from_skill(&skill, None).expect("trajectory");
    let (mut q, mut dq, mut ddq) = ([0.0; JOINTS], [0.0; JOINTS], [0.0; JOINTS]);
    let step = traj.duration() / 997.0;
    let mut t = 0.0;
    c.bench_function(
        "evaluate q*(t), 4 joints, one sample, increasing times",
        |b| {
            b.iter(|| {
                t += step;
                if t > traj.duration() {
                    t -= traj.duration();
                }
                traj.evaluate(black_box(t), &mut q, &mut dq, &mut ddq);
                black_box((&q, &dq, &ddq));
            })
        },
    );
    // Scattered times (golden-ratio steps): every call misses the hint and binary-searches.
    let mut x = 0.0;
    c.bench_function(
        "evaluate q*(t), 4 joints, one sample, scattered times",
        |b| {
            b.iter(|| {
                x = (x + 0.618_033_988_749_895) % 1.0;
                traj.evaluate(black_box(x * traj.duration()), &mut q, &mut dq, &mut ddq);
                black_box((&q, &dq, &ddq));
            })
        },
    );
    let knots: usize = skill.joint.iter().map(|j| j.knots.len()).sum();
    eprintln!(
        "skill: {knots} knots over 4 joints, {} merged segments",
        traj.n_segments()
    );
}

criterion_group!(learn, benches);
criterion_main!(learn);

//! Dynamics speed on exo4, general5 (a 5-joint robot with nothing aligned) and two published arms,
//! the UR5 (6 joints) and the xArm7 (7 joints): `cargo bench -p sim-plant --bench dynamics`.
//! Pinocchio's C++ on the same inputs: benches/pinocchio/run.sh (figures: docs/decisions.md, Plant).

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use sim_plant::data::Data;
use sim_plant::friction::FrictionMode;
use sim_plant::integrator::Integrator;
use sim_plant::model::Model;
use sim_plant::simulator::{SimOptions, Simulator, State};
use sim_plant::{aba, cholesky, crba, rnea};

fn robot(path: &str) -> Model {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(path);
    sim_plant::urdf::from_file(&path).expect("robot")
}

/// (label, file under tests/data, whether the simulator step is measured too).
const ROBOTS: [(&str, &str, bool); 4] = [
    ("exo4", "exo4.urdf", true),
    ("general5", "general5.urdf", true),
    ("ur5", "robots/ur5/ur5_robot.urdf", false),
    ("xarm7", "robots/xarm7/xarm7.urdf", false),
];

fn dynamics(c: &mut Criterion) {
    for (name, path, simulate) in ROBOTS {
        let model = robot(path);
        let n = model.nv();
        let mut data = Data::new(&model);
        let q: Vec<f64> = (0..n).map(|i| 0.4 + 0.15 * i as f64).collect();
        let dq: Vec<f64> = (0..n).map(|i| 0.8 - 0.3 * i as f64).collect();
        let ddq: Vec<f64> = (0..n).map(|i| -1.0 + 0.5 * i as f64).collect();
        let tau: Vec<f64> = (0..n).map(|i| 2.0 - 0.7 * i as f64).collect();
        c.bench_function(&format!("{name}/rnea"), |b| {
            b.iter(|| {
                rnea::rnea(
                    &model,
                    &mut data,
                    black_box(&q),
                    black_box(&dq),
                    black_box(&ddq),
                )[0]
            })
        });
        c.bench_function(&format!("{name}/aba"), |b| {
            b.iter(|| {
                aba::aba(
                    &model,
                    &mut data,
                    black_box(&q),
                    black_box(&dq),
                    black_box(&tau),
                )[0]
            })
        });
        c.bench_function(&format!("{name}/crba"), |b| {
            b.iter(|| crba::crba(&model, &mut data, black_box(&q)))
        });
        c.bench_function(&format!("{name}/crba_cholesky_fd"), |b| {
            b.iter(|| {
                cholesky::forward_dynamics(
                    &model,
                    &mut data,
                    black_box(&q),
                    black_box(&dq),
                    black_box(&tau),
                )[0]
            })
        });
        if !simulate {
            continue;
        }
        for (label, integrator) in [
            ("rk4", Integrator::Rk4),
            ("semi_implicit", Integrator::SemiImplicitEuler),
        ] {
            let options = SimOptions {
                dt: 1e-3,
                integrator,
                friction: FrictionMode::Full,
                limits: true,
            };
            let mut sim = Simulator::new(model.clone(), options).expect("simulator");
            let mut state = State {
                q: q.clone(),
                dq: dq.clone(),
            };
            c.bench_function(&format!("{name}/step_{label}"), |b| {
                b.iter(|| {
                    // Every iteration steps from the same state (away from the limits).
                    state.q.copy_from_slice(&q);
                    state.dq.copy_from_slice(&dq);
                    sim.step(&mut state, black_box(&tau)).expect("step");
                })
            });
            // The same, pressed 5 mrad into the last joint's upper stop: the contact re-reads the
            // posture's effective inertia (CRBA + LTL) at the start of the step.
            let mut pressed = q.clone();
            pressed[n - 1] = model.complete_limits().expect("limits")[n - 1].upper + 0.005;
            c.bench_function(&format!("{name}/step_{label}_at_limit"), |b| {
                b.iter(|| {
                    state.q.copy_from_slice(&pressed);
                    state.dq.copy_from_slice(&dq);
                    sim.step(&mut state, black_box(&tau)).expect("step");
                })
            });
        }
    }
}

criterion_group!(benches, dynamics);
criterion_main!(benches);

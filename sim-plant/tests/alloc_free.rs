//! A counting global allocator proves that the hot paths allocate nothing after set-up:
//! `Simulator::step` (both integrators, friction, implicit damping, a joint pressed into its
//! stop), `rnea`, `gravity`, `nonlinear_effects`, `crba`, `aba`, LTL forward dynamics, energies,
//! kinematics; on chains and on trees (the Panda's fingers, prismatic; the Allegro hand).

use exoteach_test_support::alloc::{Counting, allocations};
use sim_plant::data::Data;
use sim_plant::friction::FrictionMode;
use sim_plant::integrator::Integrator;
use sim_plant::model::Model;
use sim_plant::simulator::{SimError, SimOptions, Simulator, State};
use sim_plant::{aba, cholesky, crba, energy, kinematics, rnea};

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_in(f: impl FnOnce()) -> u64 {
    let before = allocations();
    f();
    allocations() - before
}

/// A robot of tests/data.
fn robot(name: &str) -> Model {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name);
    let xml = std::fs::read_to_string(&path).expect("test robot");
    // The Panda's second finger mimics the first: read as an independent joint (as Pinocchio).
    let xml = xml.replace(r#"<mimic joint="panda_finger_joint1"/>"#, "");
    sim_plant::urdf::parse(&xml, name).expect("test robot")
}

#[test]
fn hot_paths_allocate_nothing() {
    // The counter works.
    assert!(allocations_in(|| drop(std::hint::black_box(vec![1u8; 16]))) >= 1);
    for name in [
        "exo4.urdf",
        "general5.urdf",
        "robots/panda/panda.urdf",
        "robots/allegro_hand/allegro_right_hand.urdf",
    ] {
        let model = robot(name);
        let n = model.nv();
        let mut data = Data::new(&model);
        let q: Vec<f64> = (0..n).map(|i| 0.3 + 0.1 * i as f64).collect();
        let dq: Vec<f64> = (0..n).map(|i| 0.5 - 0.2 * i as f64).collect();
        let tau: Vec<f64> = (0..n).map(|i| 1.0 - 0.4 * i as f64).collect();
        let count = allocations_in(|| {
            let mut sink = 0.0;
            sink += rnea::rnea(&model, &mut data, &q, &dq, &tau)[0];
            sink += rnea::gravity(&model, &mut data, &q)[0];
            sink += rnea::nonlinear_effects(&model, &mut data, &q, &dq)[0];
            crba::crba(&model, &mut data, &q);
            sink += aba::aba(&model, &mut data, &q, &dq, &tau)[0];
            sink += cholesky::forward_dynamics(&model, &mut data, &q, &dq, &tau)[0];
            sink += energy::kinetic(&model, &mut data, &q, &dq)
                + energy::potential(&model, &mut data, &q);
            sink += kinematics::tip_position(&model, &mut data, &q).x;
            std::hint::black_box(sink);
        });
        assert_eq!(count, 0, "{name}: the algorithms allocated {count} times");

        for integrator in [Integrator::Rk4, Integrator::SemiImplicitEuler] {
            let options = SimOptions {
                dt: 1e-3,
                integrator,
                friction: FrictionMode::Full,
                limits: true,
            };
            // The hand's damping is too stiff for RK4 at 1 ms: RK4 runs it without friction.
            let mut sim = match Simulator::new(model.clone(), options) {
                Err(SimError::TooStiff { .. }) => Simulator::new(
                    model.clone(),
                    SimOptions {
                        friction: FrictionMode::None,
                        ..options
                    },
                )
                .unwrap(),
                other => other.unwrap(),
            };
            // Start pressed past the upper limit of the last joint so the contact path runs too.
            let mut qs = model.middle_posture();
            qs[n - 1] = model.complete_limits().unwrap()[n - 1].upper + 0.01;
            let mut state = State {
                q: qs,
                dq: dq.clone(),
            };
            let count = allocations_in(|| {
                for _ in 0..200 {
                    sim.step(&mut state, &tau).unwrap();
                }
                let _ = std::hint::black_box(sim.step(&mut state, &[f64::NAN; 1]));
            });
            assert_eq!(
                count, 0,
                "{name} {integrator:?}: Simulator::step allocated {count} times"
            );
        }
    }
}

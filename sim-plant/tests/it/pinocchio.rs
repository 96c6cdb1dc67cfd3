//! Agreement with Pinocchio 4.1.0 on every recorded robot: tests/data/dynamics_pinocchio.json
//! (planar2, exo4) and tests/data/general5_pinocchio.json (recorded by make_general_pinocchio.py:
//! rotated frames, unaligned axes, full tensors, fixed joints before, inside and after the chain).

use crate::common::{golden_torque, max_diff, robot};
use serde_json::Value;
use sim_plant::data::Data;
use sim_plant::friction::FrictionMode;
use sim_plant::integrator::Integrator;
use sim_plant::simulator::{SimOptions, Simulator, State};
use sim_plant::{aba, cholesky, crba, rnea};

fn golden() -> Value {
    let mut robots = Vec::new();
    for file in ["dynamics_pinocchio.json", "general5_pinocchio.json"] {
        let text = std::fs::read_to_string(crate::common::data_path(file)).expect("golden file");
        let value: Value = serde_json::from_str(&text).expect("golden JSON");
        robots.extend(value["robots"].as_array().expect("robots").iter().cloned());
    }
    serde_json::json!({ "robots": robots })
}

fn vec_of(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

const TOL: f64 = 1e-9;

#[test]
fn every_robot_matches_pinocchio_dynamics() {
    let golden = golden();
    let robots = golden["robots"].as_array().expect("robots");
    assert_eq!(robots.len(), 3);
    for entry in robots {
        let model = robot(entry["urdf"].as_str().expect("urdf"));
        let names: Vec<String> = entry["joints"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_str().unwrap().to_string())
            .collect();
        assert_eq!(model.joint_names(), &names[..]);
        assert_eq!(vec_of(&entry["gravity"]), model.gravity.as_slice());
        let damping: Vec<f64> = model.joints().iter().map(|j| j.damping).collect();
        assert_eq!(damping, vec_of(&entry["damping"]));
        let mut data = Data::new(&model);
        let samples = entry["samples"].as_array().unwrap();
        assert!(!samples.is_empty());
        for (k, s) in samples.iter().enumerate() {
            let (q, dq, ddq, tau) = (
                vec_of(&s["q"]),
                vec_of(&s["dq"]),
                vec_of(&s["ddq"]),
                vec_of(&s["tau"]),
            );
            let ctx = format!("{} sample {k}", entry["urdf"]);
            crba::crba(&model, &mut data, &q);
            let m: Vec<f64> = s["mass_matrix"]
                .as_array()
                .unwrap()
                .iter()
                .flat_map(vec_of)
                .collect();
            let ours: Vec<f64> = (0..model.nv())
                .flat_map(|i| (0..model.nv()).map(move |j| (i, j)))
                .map(|(i, j)| data.mass_matrix()[(i, j)])
                .collect();
            assert!(
                max_diff(&ours, &m) < TOL,
                "{ctx}: mass matrix {ours:?} vs {m:?}"
            );
            let nle = rnea::nonlinear_effects(&model, &mut data, &q, &dq).to_vec();
            assert!(
                max_diff(&nle, &vec_of(&s["nonlinear"])) < TOL,
                "{ctx}: nonlinear effects"
            );
            let g = rnea::gravity(&model, &mut data, &q).to_vec();
            assert!(max_diff(&g, &vec_of(&s["gravity"])) < TOL, "{ctx}: gravity");
            let id = rnea::rnea(&model, &mut data, &q, &dq, &ddq).to_vec();
            assert!(
                max_diff(&id, &vec_of(&s["inverse_dynamics"])) < TOL,
                "{ctx}: inverse dynamics {id:?}"
            );
            let fd = aba::aba(&model, &mut data, &q, &dq, &tau).to_vec();
            let expected = vec_of(&s["forward_dynamics"]);
            assert!(
                max_diff(&fd, &expected) < TOL,
                "{ctx}: ABA {fd:?} vs {expected:?}"
            );
            let fd2 = cholesky::forward_dynamics(&model, &mut data, &q, &dq, &tau).to_vec();
            assert!(
                max_diff(&fd2, &expected) < TOL,
                "{ctx}: CRBA+Cholesky {fd2:?}"
            );
        }
    }
}

/// Runs the golden simulation through the library; returns the worst position error (rad).
fn library_simulation_error(entry: &Value) -> f64 {
    let model = robot(entry["urdf"].as_str().unwrap());
    let sim = &entry["simulation"];
    let q0 = vec_of(&sim["q0"]);
    assert_eq!(
        q0,
        model.middle_posture(),
        "the golden run starts at the middle of the limits"
    );
    let n = model.nv();
    // ABA(q, dq, tau - damping dq): viscous friction only, no limits.
    let options = SimOptions {
        dt: 1e-3,
        integrator: Integrator::Rk4,
        friction: FrictionMode::Viscous,
        limits: false,
    };
    let mut simulator = Simulator::new(model, options).unwrap();
    let mut state = State::at_rest(q0);
    let mut tau = vec![0.0; n];
    let mut worst: f64 = 0.0;
    let states = sim["states"].as_array().unwrap();
    let mut step = 0usize;
    for s in states {
        let t = s["t"].as_f64().unwrap();
        let target = (t / 1e-3).round() as usize;
        while step < target {
            for (k, x) in tau.iter_mut().enumerate() {
                *x = golden_torque(k, step as f64 * 1e-3);
            }
            simulator.step(&mut state, &tau).unwrap();
            step += 1;
        }
        worst = worst.max(max_diff(&state.q, &vec_of(&s["q"])));
        assert!(
            max_diff(&state.dq, &vec_of(&s["dq"])) < 1e-6,
            "velocity at t = {t}"
        );
    }
    assert_eq!(step, 2000, "the golden run lasts 2 s");
    worst
}

#[test]
fn golden_simulation_through_the_library() {
    for entry in golden()["robots"].as_array().unwrap() {
        let err = library_simulation_error(entry);
        assert!(
            err < 1e-7,
            "{}: worst position error {err:e} rad",
            entry["urdf"]
        );
    }
}

//! Published URDFs (tests/data/robots, from example-robot-data, with their licences) against
//! Pinocchio 4.1.0 (tests/data/real_robots_pinocchio.json, recorded by make_real_pinocchio.py):
//! the UR5 (6 joints), the Panda (7 arm joints and a two-finger gripper: a tree, prismatic
//! fingers) and the Allegro right hand (four fingers on a palm: a 16-joint tree).

use crate::common::{data_path, max_diff};
use serde_json::Value;
use sim_plant::data::Data;
use sim_plant::friction::FrictionMode;
use sim_plant::integrator::Integrator;
use sim_plant::model::Model;
use sim_plant::simulator::{SimError, SimOptions, Simulator, State};
use sim_plant::{aba, cholesky, crba, energy, rnea, urdf};

const TOL: f64 = 1e-9;

fn golden() -> Value {
    let text = std::fs::read_to_string(data_path("real_robots_pinocchio.json")).expect("golden");
    serde_json::from_str(&text).expect("golden JSON")
}

/// The published text, with the Panda's `<mimic>` removed as the golden script does (sim-plant
/// refuses mimic joints; Pinocchio reads them as independent joints by default).
fn published(path: &str) -> String {
    std::fs::read_to_string(data_path(path)).expect("URDF")
}

fn without_mimic(xml: &str) -> String {
    let mut out = String::new();
    let mut rest = xml;
    while let Some(start) = rest.find("<mimic") {
        out.push_str(&rest[..start]);
        let end = rest[start..].find("/>").expect("<mimic .../>") + start + 2;
        rest = &rest[end..];
    }
    out.push_str(rest);
    out
}

fn load(path: &str) -> Model {
    urdf::parse(&without_mimic(&published(path)), path).unwrap_or_else(|e| panic!("{e}"))
}

fn vec_of(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// Pinocchio's joint order mapped to ours: `ours[i]` is Pinocchio's entry `map[i]`.
struct Order(Vec<usize>);

impl Order {
    fn new(model: &Model, theirs: &[String]) -> Self {
        assert_eq!(model.nv(), theirs.len());
        Order(
            model
                .joint_names()
                .iter()
                .map(|n| theirs.iter().position(|t| t == n).expect("joint"))
                .collect(),
        )
    }

    fn ours(&self, v: &[f64]) -> Vec<f64> {
        self.0.iter().map(|&k| v[k]).collect()
    }
}

fn entries() -> Vec<(Model, Order, Value)> {
    let golden = golden();
    let robots = golden["robots"].as_array().expect("robots");
    assert_eq!(robots.len(), 4);
    robots
        .iter()
        .map(|entry| {
            let model = load(entry["urdf"].as_str().expect("urdf"));
            let names: Vec<String> = entry["joints"]
                .as_array()
                .unwrap()
                .iter()
                .map(|s| s.as_str().unwrap().to_string())
                .collect();
            let order = Order::new(&model, &names);
            (model, order, entry.clone())
        })
        .collect()
}

#[test]
fn the_published_robots_load_as_trees_in_depth_first_urdf_order() {
    let ur5 = load("robots/ur5/ur5_robot.urdf");
    assert_eq!(ur5.nv(), 6);
    assert_eq!(
        ur5.parents(),
        [None, Some(0), Some(1), Some(2), Some(3), Some(4)]
    );
    let panda = load("robots/panda/panda.urdf");
    assert_eq!(panda.nv(), 9);
    // Both fingers hang from the last arm body (the hand is fixed to it).
    assert_eq!(panda.parents()[7..], [Some(6), Some(6)]);
    let hand = load("robots/allegro_hand/allegro_right_hand.urdf");
    assert_eq!(hand.nv(), 16);
    // Depth-first in URDF order: finger 0 (joints 0-3), then 4-7, 8-11, the thumb 12-15.
    let names: Vec<&str> = hand.joint_names().iter().map(String::as_str).collect();
    assert_eq!(
        &names[..5],
        [
            "joint_0.0",
            "joint_1.0",
            "joint_2.0",
            "joint_3.0",
            "joint_4.0"
        ]
    );
    let roots = hand.parents().iter().filter(|p| p.is_none()).count();
    assert_eq!(roots, 4, "four fingers on the palm");
}

#[test]
fn the_published_panda_with_its_mimic_joint_is_refused_naming_the_joint() {
    let err = urdf::parse(&published("robots/panda/panda.urdf"), "panda.urdf").unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("<mimic> of <joint name=\"panda_finger_joint2\">")
            && text.contains("would follow \"panda_finger_joint1\""),
        "{text}"
    );
}

#[test]
fn real_robots_match_pinocchio_dynamics() {
    for (model, order, entry) in entries() {
        let n = model.nv();
        assert_eq!(vec_of(&entry["gravity"]), model.gravity.as_slice());
        let damping: Vec<f64> = model.joints().iter().map(|j| j.damping).collect();
        assert_eq!(damping, order.ours(&vec_of(&entry["damping"])));
        let mut data = Data::new(&model);
        for (k, s) in entry["samples"].as_array().unwrap().iter().enumerate() {
            let ctx = format!("{} sample {k}", entry["urdf"]);
            let get = |key: &str| order.ours(&vec_of(&s[key]));
            let (q, dq, ddq, tau) = (get("q"), get("dq"), get("ddq"), get("tau"));
            let m: Vec<Vec<f64>> = s["mass_matrix"]
                .as_array()
                .unwrap()
                .iter()
                .map(vec_of)
                .collect();
            crba::crba(&model, &mut data, &q);
            for i in 0..n {
                for j in 0..n {
                    let want = m[order.0[i]][order.0[j]];
                    let got = data.mass_matrix()[(i, j)];
                    assert!(
                        (got - want).abs() < TOL,
                        "{ctx}: M[{i}][{j}] {got} vs {want}"
                    );
                }
            }
            let checks = [
                (
                    "nonlinear",
                    rnea::nonlinear_effects(&model, &mut data, &q, &dq).to_vec(),
                ),
                ("gravity", rnea::gravity(&model, &mut data, &q).to_vec()),
                (
                    "inverse_dynamics",
                    rnea::rnea(&model, &mut data, &q, &dq, &ddq).to_vec(),
                ),
                (
                    "forward_dynamics",
                    aba::aba(&model, &mut data, &q, &dq, &tau).to_vec(),
                ),
                (
                    "forward_dynamics",
                    cholesky::forward_dynamics(&model, &mut data, &q, &dq, &tau).to_vec(),
                ),
            ];
            for (key, ours) in checks {
                let want = get(key);
                let err = max_diff(&ours, &want);
                assert!(
                    err < TOL,
                    "{ctx}: {key} off by {err:e}: {ours:?} vs {want:?}"
                );
            }
        }
    }
}

#[test]
fn real_robots_follow_pinocchio_for_one_second_of_rk4() {
    for (model, order, entry) in entries() {
        let sim = &entry["simulation"];
        let friction = match sim["friction"].as_str().unwrap() {
            "viscous" => FrictionMode::Viscous,
            _ => FrictionMode::None,
        };
        let q0 = order.ours(&vec_of(&sim["q0"]));
        assert_eq!(q0, model.middle_posture());
        let offset = vec_of(&sim["offset"]);
        let amplitude = vec_of(&sim["amplitude"]);
        let n = model.nv();
        let options = SimOptions {
            dt: 1e-3,
            integrator: Integrator::Rk4,
            friction,
            limits: false,
        };
        let mut simulator = Simulator::new(model, options).unwrap();
        let mut state = State::at_rest(q0);
        let mut theirs = vec![0.0; n];
        let mut step = 0usize;
        let mut worst: f64 = 0.0;
        for s in sim["states"].as_array().unwrap() {
            let target = (s["t"].as_f64().unwrap() / 1e-3).round() as usize;
            while step < target {
                let t = step as f64 * 1e-3;
                for (k, x) in theirs.iter_mut().enumerate() {
                    let w = 2.0 * std::f64::consts::PI * (0.5 + 0.3 * k as f64);
                    *x = offset[k] + amplitude[k] * (w * t + 0.7 * k as f64).sin();
                }
                simulator.step(&mut state, &order.ours(&theirs)).unwrap();
                step += 1;
            }
            worst = worst.max(max_diff(&state.q, &order.ours(&vec_of(&s["q"]))));
            worst = worst.max(max_diff(&state.dq, &order.ours(&vec_of(&s["dq"]))));
        }
        assert_eq!(step, 1000, "the golden run lasts 1 s");
        assert!(worst < TOL, "{}: worst error {worst:e}", entry["urdf"]);
    }
}

#[test]
fn rk4_refuses_the_allegro_hands_urdf_damping_at_1_khz_and_semi_implicit_takes_it() {
    let model = load("robots/allegro_hand/allegro_right_hand.urdf");
    let rk4 = SimOptions {
        dt: 1e-3,
        integrator: Integrator::Rk4,
        friction: FrictionMode::Viscous,
        limits: false,
    };
    let err = Simulator::new(model.clone(), rk4).unwrap_err();
    let SimError::TooStiff { rate, max_dt, .. } = &err else {
        panic!("{err}");
    };
    let text = err.to_string();
    assert!(text.contains("use the semi-implicit integrator"), "{text}");
    assert!(
        *rate * 1e-3 > sim_plant::simulator::RK4_STABILITY && *max_dt < 1e-3,
        "{text}"
    );
    // At the step it proposes, RK4 is accepted.
    Simulator::new(
        model.clone(),
        SimOptions {
            dt: 0.99 * max_dt,
            ..rk4
        },
    )
    .unwrap();
    // Semi-implicit with implicit damping: 1 s at 1 kHz from 2 rad/s on every joint, no torque,
    // stays finite and loses energy (the damping only dissipates).
    let implicit = SimOptions {
        integrator: Integrator::SemiImplicitEuler,
        ..rk4
    };
    let mut sim = Simulator::new(model.clone(), implicit).unwrap();
    let mut state = State {
        q: model.middle_posture(),
        dq: vec![2.0; model.nv()],
    };
    let e0 = sim.energy(&state);
    let mut data = Data::new(&model);
    let ke0 = energy::kinetic(&model, &mut data, &state.q, &state.dq);
    let tau = vec![0.0; model.nv()];
    for _ in 0..1000 {
        sim.step(&mut state, &tau).unwrap();
    }
    let e1 = sim.energy(&state);
    let ke = energy::kinetic(&model, &mut data, &state.q, &state.dq);
    assert!(e1 < e0, "energy {e0} -> {e1}");
    // The launch has died out (inertia over damping is well under 1 ms); what is left is the
    // creep of the fingers under gravity at the dampers' speed.
    assert!(ke < 1e-4 * ke0, "still moving: {ke} J of {ke0} J");
}

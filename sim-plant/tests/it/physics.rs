//! Physical behaviour of the simulator: energy conservation, convergence orders, dissipation by
//! friction, and joint limits that hold without exploding.

use crate::common::robot;
use sim_plant::friction::FrictionMode;
use sim_plant::integrator::Integrator;
use sim_plant::model::Model;
use sim_plant::simulator::{SimOptions, Simulator, State};

fn simulator(
    model: Model,
    dt: f64,
    integrator: Integrator,
    friction: FrictionMode,
    limits: bool,
) -> Simulator {
    Simulator::new(
        model,
        SimOptions {
            dt,
            integrator,
            friction,
            limits,
        },
    )
    .unwrap()
}

/// exo4 raised and moving: every joint away from rest, with velocity.
fn exo4_start(model: &Model) -> State {
    let mut q = model.middle_posture();
    q[0] += 0.3;
    State {
        q,
        dq: vec![1.0, -0.8, 1.5, 2.0],
    }
}

#[test]
fn rk4_conserves_exo4_energy_over_10_s() {
    let model = robot("exo4.urdf");
    let mut state = exo4_start(&model);
    let mut sim = simulator(model, 1e-3, Integrator::Rk4, FrictionMode::None, false);
    let e0 = sim.energy(&state);
    let mut data = sim_plant::data::Data::new(sim.model());
    let mut worst: f64 = 0.0;
    let mut max_kinetic: f64 = 0.0;
    for _ in 0..10_000 {
        sim.step(&mut state, &[0.0; 4]).unwrap();
        worst = worst.max((sim.energy(&state) - e0).abs());
        max_kinetic = max_kinetic.max(sim_plant::energy::kinetic(
            sim.model(),
            &mut data,
            &state.q,
            &state.dq,
        ));
    }
    eprintln!("exo4 RK4 10 s: E0 = {e0} J, worst |E - E0| = {worst:e} J, max KE = {max_kinetic} J");
    assert!(max_kinetic > 1.0, "the arm really moves ({max_kinetic} J)");
    assert!(
        worst / e0.abs() < 1e-6,
        "relative energy drift {:e} (E0 = {e0} J)",
        worst / e0.abs()
    );
    assert!(
        worst / max_kinetic < 1e-6,
        "drift {worst:e} J against {max_kinetic} J of kinetic energy"
    );
}

/// The state after 1 s of exo4 under a constant torque with viscous friction, at step `dt`.
fn run(integrator: Integrator, dt: f64) -> State {
    let model = robot("exo4.urdf");
    let mut state = exo4_start(&model);
    let mut sim = simulator(model, dt, integrator, FrictionMode::Viscous, false);
    let steps = (1.0 / dt).round() as usize;
    for _ in 0..steps {
        sim.step(&mut state, &[1.0, -2.0, 0.5, 1.5]).unwrap();
    }
    state
}

fn error(a: &State, b: &State) -> f64 {
    a.q.iter()
        .chain(&a.dq)
        .zip(b.q.iter().chain(&b.dq))
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn order(integrator: Integrator, coarse: f64, reference_dt: f64) -> f64 {
    let reference = run(Integrator::Rk4, reference_dt);
    let e1 = error(&run(integrator, coarse), &reference);
    let e2 = error(&run(integrator, coarse / 2.0), &reference);
    let e3 = error(&run(integrator, coarse / 4.0), &reference);
    let (p1, p2) = ((e1 / e2).log2(), (e2 / e3).log2());
    eprintln!("{integrator:?}: errors {e1:e} {e2:e} {e3:e}, orders {p1:.3} {p2:.3}");
    0.5 * (p1 + p2)
}

#[test]
fn rk4_converges_with_order_4() {
    let p = order(Integrator::Rk4, 0.02, 1e-4);
    assert!((p - 4.0).abs() < 0.3, "measured order {p}");
}

#[test]
fn semi_implicit_euler_converges_with_order_1() {
    let p = order(Integrator::SemiImplicitEuler, 0.004, 1e-4);
    assert!((p - 1.0).abs() < 0.15, "measured order {p}");
}

#[test]
fn friction_never_adds_energy() {
    for (name, friction) in [
        ("exo4.urdf", FrictionMode::Full),
        ("exo4.urdf", FrictionMode::Viscous),
        ("planar2.urdf", FrictionMode::Full),
    ] {
        for integrator in [Integrator::Rk4, Integrator::SemiImplicitEuler] {
            let model = robot(name);
            let n = model.nv();
            let mut q = model.middle_posture();
            q[0] += 0.5;
            let mut state = State::at_rest(q);
            let mut sim = simulator(model, 1e-3, integrator, friction, false);
            let e0 = sim.energy(&state);
            let mut previous = e0;
            for k in 0..5_000 {
                sim.step(&mut state, &vec![0.0; n]).unwrap();
                let e = sim.energy(&state);
                // RK4 keeps energy to ~1e-12 J per step here; semi-implicit Euler's energy
                // oscillates by O(dt) around the true one, so it is checked against the start.
                match integrator {
                    Integrator::Rk4 => assert!(
                        e <= previous + 1e-10,
                        "{name} {friction:?} step {k}: {previous} -> {e}"
                    ),
                    Integrator::SemiImplicitEuler => {
                        assert!(e <= e0 + 1e-3 * e0.abs(), "{name} step {k}: {e} > {e0}")
                    }
                }
                previous = e;
            }
            assert!(
                previous < e0 - 0.1,
                "{name} {friction:?}: friction dissipated energy ({e0} -> {previous})"
            );
        }
    }
}

#[test]
fn coulomb_friction_holds_a_joint_below_its_breakaway_torque() {
    // exo4 hanging (q = 0): no gravity torque about the vertical shoulder rotation axis. 0.08 N m
    // against 0.1 N m of Coulomb friction only creeps (smoothed friction: dq ~ eps atanh(0.8)).
    let run = |friction: FrictionMode| {
        let mut state = State::at_rest(vec![0.0; 4]);
        let mut sim = simulator(robot("exo4.urdf"), 1e-3, Integrator::Rk4, friction, false);
        for _ in 0..2000 {
            sim.step(&mut state, &[0.0, 0.0, 0.08, 0.0]).unwrap();
        }
        (state, sim.friction_smoothing(2))
    };
    let (held, eps) = run(FrictionMode::Full);
    let creep = eps * 0.8_f64.atanh();
    assert!(
        held.dq[2].abs() < 1.05 * creep,
        "creep velocity {} rad/s",
        held.dq[2]
    );
    assert!(
        held.q[2].abs() < 2.0 * creep * 2.0,
        "crept {} rad in 2 s",
        held.q[2]
    );
    let (free, _) = run(FrictionMode::None);
    assert!(
        free.q[2] > 1.0,
        "without friction it turns: {} rad",
        free.q[2]
    );
}

#[test]
fn joints_driven_into_their_limits_stay_close_and_nothing_explodes() {
    for integrator in [Integrator::Rk4, Integrator::SemiImplicitEuler] {
        let model = robot("exo4.urdf");
        let effort: Vec<f64> = model
            .complete_limits()
            .unwrap()
            .iter()
            .map(|l| l.effort)
            .collect();
        let limits = model.complete_limits().unwrap();
        // Every joint at full effort towards its upper limit, starting at its velocity limit: the
        // joints slam into their stops one after another and whip the light shoulder rotation
        // around (into both of its stops) before everything settles.
        let mut state = State {
            q: model.middle_posture(),
            dq: limits.iter().map(|l| l.velocity).collect(),
        };
        let mut sim = simulator(model, 1e-3, integrator, FrictionMode::Full, true);
        let mut worst = [0.0_f64; 4];
        let mut fastest = [0.0_f64; 4];
        let mut reached = [false; 4];
        for _ in 0..3000 {
            sim.step(&mut state, &effort).unwrap();
            for i in 0..4 {
                worst[i] = worst[i]
                    .max(state.q[i] - limits[i].upper)
                    .max(limits[i].lower - state.q[i]);
                fastest[i] = fastest[i].max(state.dq[i].abs());
                reached[i] |= state.q[i] > limits[i].upper;
            }
        }
        eprintln!("{integrator:?}: worst overshoot {worst:?} rad, fastest {fastest:?} rad/s");
        for i in 0..4 {
            assert!(
                reached[i],
                "{integrator:?}: joint {i} reached its upper limit"
            );
            assert!(
                fastest[i] < 200.0,
                "{integrator:?}: joint {i} at {} rad/s",
                fastest[i]
            );
            // Near the shoulder's singular posture (abduction 90 deg) the flexion stop is soft
            // (see limits.rs), so this abuse case gets a loose bound; see the next tests for
            // the overshoot of ordinary impacts.
            assert!(
                worst[i] < 0.5,
                "{integrator:?}: joint {i} overshoot {} rad",
                worst[i]
            );
            // Both integrators come to rest, also semi-implicit Euler past 90 deg of abduction,
            // where a fixed Coulomb smoothing left it in a period-2 cycle (see friction.rs).
            let rest = 1e-3;
            assert!(
                state.dq[i].abs() < rest,
                "{integrator:?}: joint {i} comes to rest ({})",
                state.dq[i]
            );
            // At rest against the stop the spring carries the joint torque: a small penetration.
            let penetration = state.q[i] - limits[i].upper;
            assert!(
                penetration > 0.0 && penetration < 0.02,
                "{integrator:?}: joint {i} rests {penetration} past"
            );
        }
    }
}

#[test]
fn exo4_elbow_driven_into_its_stop_under_gravity_compensation() {
    let model = robot("exo4.urdf");
    let upper = model.complete_limits().unwrap()[3].upper;
    let mut data = sim_plant::data::Data::new(&model);
    let mut state = State::at_rest(model.middle_posture());
    let mut sim = simulator(
        model.clone(),
        1e-3,
        Integrator::Rk4,
        FrictionMode::Full,
        true,
    );
    let mut worst: f64 = 0.0;
    let mut fastest: f64 = 0.0;
    for _ in 0..1500 {
        let mut tau = sim_plant::rnea::gravity(&model, &mut data, &state.q).to_vec();
        tau[3] += 10.0;
        sim.step(&mut state, &tau).unwrap();
        worst = worst.max(state.q[3] - upper);
        fastest = fastest.max(state.dq[3].abs());
    }
    let (w, k) = (
        sim.limit_contact().frequency(3),
        sim.limit_contact().stiffness(3),
    );
    eprintln!("exo4 elbow: impact {fastest} rad/s, overshoot {worst} rad, w = {w}, k = {k}");
    assert!(worst > 0.0 && worst < 0.02, "overshoot {worst} rad");
    assert!(
        worst < 1.5 * (fastest / (std::f64::consts::E * w) + 10.0 / k),
        "critically damped contact"
    );
    assert!(
        state.dq[3].abs() < 1e-3 && (state.q[3] - upper - 10.0 / k).abs() < 2e-3,
        "rests on the spring"
    );
}

#[test]
fn one_joint_slammed_into_its_stop_overshoots_little() {
    // planar2's elbow at its velocity limit (4 rad/s) into its upper stop, at full effort.
    let model = robot("planar2.urdf");
    let upper = model.complete_limits().unwrap()[1].upper;
    let mut state = State {
        q: vec![0.0, upper - 1e-3],
        dq: vec![0.0, 4.0],
    };
    let mut sim = simulator(model, 1e-3, Integrator::Rk4, FrictionMode::Full, true);
    let mut worst: f64 = 0.0;
    for _ in 0..1000 {
        sim.step(&mut state, &[0.0, 15.0]).unwrap();
        worst = worst.max(state.q[1] - upper);
    }
    // Critically damped contact at 350 rad/s (the cap at dt = 1 ms): peak penetration about
    // v / (e w) = 4 mrad from the impact, plus the static 15 N m / k.
    let (w, k) = (
        sim.limit_contact().frequency(1),
        sim.limit_contact().stiffness(1),
    );
    eprintln!("planar2 elbow overshoot {worst} rad, w = {w}, k = {k}");
    assert!(
        worst > 0.0 && worst < 4.0 / (std::f64::consts::E * w) + 15.0 / k + 0.002,
        "overshoot {worst} rad"
    );
    assert!(15.0 / k < 0.01, "static penetration {} rad", 15.0 / k);
}

#[test]
fn the_limit_only_pushes_out() {
    let model = robot("planar2.urdf");
    let upper = model.complete_limits().unwrap()[1].upper;
    let mut with = simulator(
        model.clone(),
        1e-3,
        Integrator::Rk4,
        FrictionMode::None,
        true,
    );
    let mut without = simulator(model, 1e-3, Integrator::Rk4, FrictionMode::None, false);
    let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
    let tau = [0.0, 0.0];
    // Inside the range: no effect.
    with.accelerations(&[0.0, upper - 0.01], &[0.0, 1.0], &tau, &mut a);
    without.accelerations(&[0.0, upper - 0.01], &[0.0, 1.0], &tau, &mut b);
    assert_eq!(a, b);
    // Past the limit moving out fast: the damper would pull, the contact does not.
    with.accelerations(&[0.0, upper + 0.001], &[0.0, -3.0], &tau, &mut a);
    without.accelerations(&[0.0, upper + 0.001], &[0.0, -3.0], &tau, &mut b);
    assert_eq!(a, b);
    // Past the limit at rest: it pushes back (negative torque at the elbow).
    with.accelerations(&[0.0, upper + 0.01], &[0.0, 0.0], &tau, &mut a);
    without.accelerations(&[0.0, upper + 0.01], &[0.0, 0.0], &tau, &mut b);
    let k = with.limit_contact().stiffness(1);
    assert!(k > 0.0);
    assert!(a[1] < b[1] - 1.0, "the limit pushes back: {a:?} vs {b:?}");
}

#[test]
fn bad_steps_are_refused_and_leave_the_state_alone() {
    use sim_plant::simulator::StepError;
    let model = robot("planar2.urdf");
    let mut sim = simulator(model, 1e-3, Integrator::Rk4, FrictionMode::Full, true);
    let mut state = State::at_rest(vec![0.1, 0.2]);
    let before = state.clone();
    assert_eq!(
        sim.step(&mut state, &[0.0]),
        Err(StepError::Length {
            what: "tau",
            expected: 2,
            got: 1
        })
    );
    assert_eq!(
        sim.step(&mut state, &[0.0, f64::NAN]),
        Err(StepError::NonFinite {
            what: "tau",
            joint: 1
        })
    );
    assert_eq!(
        sim.step(&mut state, &[1e308, 0.0]),
        Err(StepError::NonFinite {
            what: "q",
            joint: 0
        })
    );
    assert_eq!(state, before);
    assert!(
        Simulator::new(
            robot("planar2.urdf"),
            SimOptions {
                dt: 0.0,
                ..SimOptions::default()
            }
        )
        .is_err()
    );
}

#[test]
fn coulomb_friction_on_a_light_link_stays_stable_at_1_khz() {
    // A wrist-like last link: 50 g, 1e-5 kg m^2, 0.1 N m of Coulomb friction. With a fixed
    // 0.01 rad/s smoothing its linearised friction damping would be 0.1 / 0.01 / 1e-5 = 1e6 /s,
    // a thousand times past what an explicit step of 1 ms can take.
    let xml = std::fs::read_to_string(crate::common::data_path("planar2.urdf"))
        .unwrap()
        .replace(
            r#"<mass value="2.0458"/>
      <inertia ixx="0.0116" iyy="0.0116" izz="0.0005" ixy="0" ixz="0" iyz="0"/>"#,
            r#"<mass value="0.05"/>
      <inertia ixx="0.00001" iyy="0.00001" izz="0.00001" ixy="0" ixz="0" iyz="0"/>"#,
        )
        .replace(
            r#"<dynamics damping="0.05" friction="0.05"/>"#,
            r#"<dynamics damping="0.0" friction="0.1"/>"#,
        );
    let model = sim_plant::urdf::parse(&xml, "light.urdf").unwrap();
    assert!(
        (model.body_inertia(1).mass - 0.05).abs() < 1e-15,
        "the light link was substituted"
    );
    for integrator in [Integrator::Rk4, Integrator::SemiImplicitEuler] {
        let mut sim = simulator(model.clone(), 1e-3, integrator, FrictionMode::Full, true);
        let mut state = State {
            q: vec![0.8, 0.5],
            dq: vec![0.0, 3.0],
        };
        let e0 = sim.energy(&state);
        for k in 0..3000 {
            sim.step(&mut state, &[0.0, 0.0])
                .unwrap_or_else(|e| panic!("{integrator:?} step {k}: {e}"));
            assert!(
                state.dq[1].abs() < 20.0,
                "{integrator:?} step {k}: elbow at {} rad/s",
                state.dq[1]
            );
        }
        assert!(
            sim.energy(&state) < e0,
            "{integrator:?}: friction dissipated"
        );
        // No chatter: at rest the elbow's velocity does not flip sign from step to step.
        let mut flips = 0;
        let mut previous = state.dq[1];
        for _ in 0..200 {
            sim.step(&mut state, &[0.0, 0.0]).unwrap();
            flips += usize::from(state.dq[1] * previous < 0.0 && state.dq[1].abs() > 1e-6);
            previous = state.dq[1];
        }
        assert!(
            flips < 5,
            "{integrator:?}: the elbow chatters ({flips} sign flips, dq = {previous})"
        );
        assert!(
            sim.friction_smoothing(1) > 0.01,
            "the smoothing was widened for the light link"
        );
    }
}

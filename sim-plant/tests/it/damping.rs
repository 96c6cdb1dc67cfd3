//! Viscous damping: implicit in the semi-implicit integrator (`(M + h D)` on the velocity update,
//! as MuJoCo's implicit damping), and RK4 refusing a step too large for the damping.

use sim_plant::friction::FrictionMode;
use sim_plant::integrator::Integrator;
use sim_plant::simulator::{RK4_STABILITY, SimError, SimOptions, Simulator, State};
use sim_plant::urdf;

/// A rotor about the vertical (gravity does no work): inertia `izz` about its axis, `damping`.
fn rotor(izz: f64, damping: f64) -> sim_plant::Model {
    let xml = format!(
        r#"<robot name="rotor"><link name="base"/>
<link name="disc"><inertial><mass value="1"/><inertia ixx="{izz}" iyy="{izz}" izz="{izz}"/></inertial></link>
<joint name="spin" type="continuous"><axis xyz="0 0 1"/><parent link="base"/><child link="disc"/>
<limit effort="10" velocity="10"/><dynamics damping="{damping}"/></joint></robot>"#
    );
    urdf::parse(&xml, "rotor.urdf").unwrap_or_else(|e| panic!("{e}"))
}

fn options(integrator: Integrator, dt: f64) -> SimOptions {
    SimOptions {
        dt,
        integrator,
        friction: FrictionMode::Viscous,
        limits: false,
    }
}

#[test]
fn implicit_damping_is_backward_euler_on_the_velocity_for_any_damping() {
    // h d / I = 50: explicit Euler would multiply the velocity by -49 per step; backward Euler
    // divides it by 51 (closed form), and the angle advances by h v_{k+1}.
    let (izz, d, h) = (3e-4, 15.0, 1e-3);
    let mut sim = Simulator::new(rotor(izz, d), options(Integrator::SemiImplicitEuler, h)).unwrap();
    let mut state = State {
        q: vec![0.0],
        dq: vec![3.0],
    };
    let (mut v, mut q) = (3.0, 0.0);
    for _ in 0..20 {
        sim.step(&mut state, &[0.0]).unwrap();
        v /= 1.0 + h * d / izz;
        q += h * v;
        assert!(
            (state.dq[0] - v).abs() <= 1e-12 * 3.0,
            "{} vs {v}",
            state.dq[0]
        );
        assert!((state.q[0] - q).abs() <= 1e-15, "{} vs {q}", state.q[0]);
    }
    // Under a constant torque it settles at the damper's speed tau / d (the steady state).
    for _ in 0..200 {
        sim.step(&mut state, &[0.6]).unwrap();
    }
    assert!((state.dq[0] - 0.6 / d).abs() < 1e-12, "{}", state.dq[0]);
}

#[test]
fn rk4_is_refused_past_its_stability_limit_and_stable_below_it() {
    let (izz, d) = (3e-4, 1.0); // the issue's wrist: 1 N m s/rad on 0.0003 kg m^2
    let rate = d / izz;
    let err = Simulator::new(rotor(izz, d), options(Integrator::Rk4, 1e-3)).unwrap_err();
    match &err {
        SimError::TooStiff {
            joint,
            rate: r,
            max_dt,
            ..
        } => {
            assert_eq!(joint, "spin");
            assert!((r - rate).abs() < 1e-9 * rate, "{r} vs {rate}");
            assert!((max_dt - RK4_STABILITY / rate).abs() < 1e-15);
        }
        other => panic!("{other}"),
    }
    assert!(err.to_string().contains("joint \"spin\""), "{err}");
    // Just inside the limit RK4 is accepted and the velocity decays by RK4's amplification
    // factor R(-h rate) = 1 - z + z^2/2 - z^3/6 + z^4/24 per step (|R| < 1); just outside, the
    // same factor exceeds 1 in magnitude: what the refusal prevents.
    let amplification = |z: f64| 1.0 - z + z * z / 2.0 - z.powi(3) / 6.0 + z.powi(4) / 24.0;
    let h = 0.98 * RK4_STABILITY / rate;
    assert!(amplification(h * rate).abs() < 1.0);
    assert!(amplification(1.02 * RK4_STABILITY).abs() > 1.0);
    let mut sim = Simulator::new(rotor(izz, d), options(Integrator::Rk4, h)).unwrap();
    let mut state = State {
        q: vec![0.0],
        dq: vec![1.0],
    };
    let mut v: f64 = 1.0;
    for _ in 0..50 {
        sim.step(&mut state, &[0.0]).unwrap();
        v *= amplification(h * rate);
        assert!((state.dq[0] - v).abs() < 1e-12, "{} vs {v}", state.dq[0]);
    }
    // Without damping (friction off) nothing is stiff: accepted at any step.
    let off = SimOptions {
        friction: FrictionMode::None,
        ..options(Integrator::Rk4, 1e-3)
    };
    Simulator::new(rotor(izz, d), off).unwrap();
}

//! The safety rules, each at and just past its edge, the order in which they are checked, the
//! messages, and the fault torque.

use exoteach_control::safety::{
    FaultTorque, JUMP_FACTOR, LimitsError, MISMATCH_WINDOW_S, Plausibility, Rule, SafetyConfig,
    SafetyLimits, StateStamp, Violation,
};
use exoteach_control::{Motion, joint_vec};
use shared_types::MAX_JOINTS;

use sim_plant::model::Limits;

const URDF: [Limits; 2] = [
    Limits {
        lower: -1.0,
        upper: 2.0,
        velocity: 3.0,
        effort: 40.0,
    },
    Limits {
        lower: 0.0,
        upper: 2.5,
        velocity: 4.0,
        effort: 20.0,
    },
];

fn config() -> SafetyConfig {
    SafetyConfig {
        position_margin_rad: 0.1,
        velocity_scale: 0.5,
        watchdog_ms: 5.0,
        fault_damping: 10.0,
        fault_torque: FaultTorque::GravityDamping,
        jump_tolerance_rad: 0.01,
        mismatch_tolerance_rad: 0.02,
    }
}

fn limits() -> SafetyLimits {
    SafetyLimits::new(&URDF, &config()).unwrap()
}

fn state(q: [f64; 2], dq: [f64; 2]) -> Motion {
    Motion {
        q: joint_vec(&q),
        dq: joint_vec(&dq),
    }
}

fn check(q: [f64; 2], dq: [f64; 2]) -> Result<(), Violation> {
    limits().check(&state(q, dq), 0)
}

/// The smallest step past `x` towards `dir` (+1 or -1).
fn past(x: f64, dir: f64) -> f64 {
    let next = if dir > 0.0 {
        x.next_up()
    } else {
        x.next_down()
    };
    assert_ne!(next, x);
    next
}

#[test]
fn soft_limits_lie_inside_the_urdf_limits_by_the_margin() {
    let l = limits();
    assert_eq!(&l.lower()[..2], &[-1.0 + 0.1, 0.1]);
    assert_eq!(&l.upper()[..2], &[2.0 - 0.1, 2.4]);
    assert_eq!(&l.velocity()[..2], &[1.5, 2.0]);
    assert_eq!(&l.effort()[..2], &[40.0, 20.0]);
    assert_eq!(l.watchdog_ns(), 5_000_000);
}

#[test]
fn position_limits_pass_at_the_edge_and_fail_just_past_it() {
    let l = limits();
    for joint in 0..2 {
        for (edge, dir) in [(l.lower()[joint], -1.0), (l.upper()[joint], 1.0)] {
            let mut q = [0.5, 0.5];
            q[joint] = edge;
            assert_eq!(check(q, [0.0; 2]), Ok(()), "joint {joint} at {edge}");
            q[joint] = past(edge, dir);
            let v = check(q, [0.0; 2]).unwrap_err();
            assert_eq!(v.joint, Some(joint));
            let expected = if dir < 0.0 {
                Rule::BelowLowerLimit {
                    q: q[joint],
                    limit: edge,
                }
            } else {
                Rule::AboveUpperLimit {
                    q: q[joint],
                    limit: edge,
                }
            };
            assert_eq!(v.rule, expected);
        }
    }
}

#[test]
fn velocity_limits_pass_at_the_edge_in_both_directions_and_fail_past_it() {
    for joint in 0..2 {
        let limit = limits().velocity()[joint];
        for dir in [1.0, -1.0] {
            let mut dq = [0.0, 0.0];
            dq[joint] = dir * limit;
            assert_eq!(check([0.5, 0.5], dq), Ok(()));
            dq[joint] = past(dir * limit, dir);
            let v = check([0.5, 0.5], dq).unwrap_err();
            assert_eq!(
                v,
                Violation {
                    joint: Some(joint),
                    rule: Rule::Velocity {
                        dq: dq[joint],
                        limit
                    }
                }
            );
        }
    }
}

#[test]
fn non_finite_values_are_caught_before_any_limit() {
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        // A non-finite velocity on joint 1 is reported even though joint 0 is out of range.
        let v = check([5.0, 0.5], [0.0, bad]).unwrap_err();
        assert_eq!(v.joint, Some(1));
        assert!(matches!(v.rule, Rule::NonFiniteVelocity(x) if x.to_bits() == bad.to_bits()));
        let v = check([0.5, bad], [0.0, 0.0]).unwrap_err();
        assert_eq!(v.joint, Some(1));
        assert!(matches!(v.rule, Rule::NonFinitePosition(_)));
    }
    // Entries past the joint count are not read.
    let mut s = state([0.5, 0.5], [0.0, 0.0]);
    s.q[2] = f64::NAN;
    s.dq[MAX_JOINTS - 1] = f64::INFINITY;
    assert_eq!(limits().check(&s, 0), Ok(()));
}

#[test]
fn watchdog_passes_at_its_limit_and_fails_one_nanosecond_later_before_anything_else() {
    let l = limits();
    let ok = state([0.5, 0.5], [0.0, 0.0]);
    assert_eq!(l.check(&ok, 5_000_000), Ok(()));
    let stale = l.check(&ok, 5_000_001).unwrap_err();
    assert_eq!(stale.joint, None);
    assert_eq!(
        stale.rule,
        Rule::Watchdog {
            age_ns: 5_000_001,
            limit_ns: 5_000_000
        }
    );
    // A stale state is reported as stale, not as whatever it contains.
    let bad = state([f64::NAN, 9.0], [0.0, 0.0]);
    assert!(matches!(
        l.check(&bad, u64::MAX).unwrap_err().rule,
        Rule::Watchdog { .. }
    ));
}

#[test]
fn violations_name_the_joint_and_the_rule() {
    let v = check([0.5, 2.45], [0.0, 0.0]).unwrap_err();
    assert_eq!(
        v.to_string(),
        "joint 1: position 2.450000 rad above the soft upper limit 2.400000 rad"
    );
    assert_eq!((v.joint_code(), v.rule.code()), (1, 5));
    let v = check([0.5, 0.5], [-1.75, 0.0]).unwrap_err();
    assert_eq!(
        v.to_string(),
        "joint 0: speed 1.750000 rad/s above the limit 1.500000 rad/s"
    );
    let v = limits()
        .check(&state([0.5, 0.5], [0.0; 2]), 7_500_000)
        .unwrap_err();
    assert_eq!(
        v.to_string(),
        "watchdog: newest state is 7.500 ms old, limit 5.000 ms"
    );
    assert_eq!(v.joint_code(), -1);
    let v = check([f64::NAN, 0.5], [0.0, 0.0]).unwrap_err();
    assert_eq!(v.to_string(), "joint 0: position is NaN, not finite");
    // Every rule has its own code.
    let codes = [
        Rule::Watchdog {
            age_ns: 0,
            limit_ns: 0,
        }
        .code(),
        Rule::NonFinitePosition(0.0).code(),
        Rule::NonFiniteVelocity(0.0).code(),
        Rule::BelowLowerLimit { q: 0.0, limit: 0.0 }.code(),
        Rule::AboveUpperLimit { q: 0.0, limit: 0.0 }.code(),
        Rule::Velocity {
            dq: 0.0,
            limit: 0.0,
        }
        .code(),
    ];
    assert_eq!(codes, [1, 2, 3, 4, 5, 6]);
}

/// The fault torque of `kind` at gravity `g` and velocity `dq`.
fn fault_torque(kind: FaultTorque, g: [f64; 2], dq: [f64; 2]) -> [f64; 2] {
    let l = SafetyLimits::new(
        &URDF,
        &SafetyConfig {
            fault_torque: kind,
            ..config()
        },
    )
    .unwrap();
    let mut out = [f64::NAN; MAX_JOINTS];
    l.fault_torque(&joint_vec(&g), &joint_vec(&dq), &mut out);
    assert!(out[2..].iter().all(|v| *v == 0.0));
    [out[0], out[1]]
}

#[test]
fn fault_torque_is_gravity_and_damping_or_damping_or_zero_and_saturated() {
    use FaultTorque::{Damping, GravityDamping, Zero};
    // tau = g - D dq with D = 10.
    assert_eq!(
        fault_torque(GravityDamping, [3.0, -2.0], [0.5, -1.0]),
        [3.0 - 5.0, -2.0 + 10.0]
    );
    assert_eq!(
        fault_torque(Damping, [3.0, -2.0], [0.5, -1.0]),
        [-5.0, 10.0]
    );
    assert_eq!(fault_torque(Zero, [3.0, -2.0], [0.5, -1.0]), [0.0, 0.0]);
    // Saturated at each joint's effort: 10 * 100 > 40, 10 * 50 > 20; gravity too.
    assert_eq!(
        fault_torque(GravityDamping, [0.0, 0.0], [100.0, -50.0]),
        [-40.0, 20.0]
    );
    assert_eq!(
        fault_torque(GravityDamping, [100.0, -30.0], [0.0, 0.0]),
        [40.0, -20.0]
    );
    // At rest, damping gives no torque at all; a non-finite value gives zero, not NaN.
    assert_eq!(
        fault_torque(Damping, [0.0, 0.0], [0.0, f64::NAN]),
        [0.0, 0.0]
    );
    assert_eq!(
        fault_torque(GravityDamping, [f64::NAN, 1.0], [0.0, 0.0]),
        [0.0, 1.0]
    );
}

fn stamp(seq: u64) -> StateStamp {
    StateStamp {
        seq,
        sim_time_ns: seq * 1_000_000,
    }
}

#[test]
fn a_jump_past_the_velocity_limit_faults_just_past_its_edge() {
    let l = limits();
    // Joint 1: 2 rad/s (4 x 0.5), over 1 ms: 2 x 2 x 0.001 + 0.01 rad.
    let elapsed = 1_000_000.0 * 1e-9;
    let allowed = l.velocity()[1] * JUMP_FACTOR * elapsed + 0.01;
    let mut p = Plausibility::default();
    let rest = |q1: f64| state([0.5, q1], [0.0, 0.0]);
    assert_eq!(p.check(&l, stamp(0), &rest(0.0)), Ok(()), "the first state");
    // At the edge it passes (its velocity accounts for the move: no mismatch).
    let moving = state([0.5, allowed], [0.0, 2.0 * allowed / elapsed]);
    assert_eq!(p.check(&l, stamp(1), &moving), Ok(()));
    let mut p = Plausibility::default();
    p.check(&l, stamp(0), &rest(0.0)).unwrap();
    let jumped = state([0.5, past(allowed, 1.0)], [0.0, 0.0]);
    let v = p.check(&l, stamp(1), &jumped).unwrap_err();
    assert_eq!(v.joint, Some(1));
    assert!(matches!(v.rule, Rule::PositionJump { .. }), "{v}");
    assert!(v.to_string().contains("between two states"), "{v}");
    // One rad in one step, as the issue reproduced it: far past.
    let mut p = Plausibility::default();
    p.check(&l, stamp(0), &rest(1.0)).unwrap();
    assert!(p.check(&l, stamp(1), &rest(2.0)).is_err());
}

#[test]
fn a_sequence_number_that_does_not_increase_faults_and_a_forgotten_one_restarts() {
    let l = limits();
    let at = state([0.5, 1.0], [0.0, 0.0]);
    let mut p = Plausibility::default();
    p.check(&l, stamp(7), &at).unwrap();
    let v = p.check(&l, stamp(7), &at).unwrap_err();
    assert_eq!(
        v.rule,
        Rule::SequenceRepeat {
            seq: 7,
            previous: 7
        }
    );
    assert_eq!(v.joint, None);
    assert!(p.check(&l, stamp(3), &at).is_err(), "going back");
    // A plant that came back after a loss starts again at 0.
    p.forget();
    assert_eq!(p.check(&l, stamp(0), &at), Ok(()));
    assert_eq!(p.check(&l, stamp(1), &at), Ok(()));
}

#[test]
fn velocity_that_does_not_account_for_the_motion_faults_once_the_gap_passes_the_tolerance() {
    let l = limits();
    // Joint 0 claims 1.4 rad/s (inside its 1.5 rad/s limit) but does not move: the leaky gap
    // grows as g_k = (1 - dt/T) g_(k-1) - v dt towards -v T = -0.14 rad, past 0.02 rad at
    // k = ceil(ln(1 - 0.02 / (v T)) / ln(1 - dt/T)) = 16 states.
    let (v, dt, tolerance) = (1.4, 0.001, 0.02);
    let expected = ((1.0 - tolerance / (v * MISMATCH_WINDOW_S)).ln()
        / (1.0 - dt / MISMATCH_WINDOW_S).ln())
    .ceil() as u64;
    let mut p = Plausibility::default();
    let lying = state([0.5, 1.0], [v, 0.0]);
    let mut faulted = None;
    for k in 0..100 {
        if let Err(violation) = p.check(&l, stamp(k), &lying) {
            faulted = Some((k, violation));
            break;
        }
    }
    let (k, violation) = faulted.expect("the mismatch faults");
    assert_eq!(k, expected, "{violation}");
    assert_eq!(violation.joint, Some(0));
    assert!(matches!(violation.rule, Rule::VelocityMismatch { .. }));
    // A real motion whose velocity is measured passes: 1.4 rad/s for 500 states.
    let mut p = Plausibility::default();
    for k in 0..500 {
        let q = 0.5 + v * k as f64 * dt;
        assert_eq!(
            p.check(&l, stamp(k), &state([q, 1.0], [v, 0.0])),
            Ok(()),
            "{k}"
        );
    }
}

#[test]
fn unusable_limits_and_configuration_are_refused_by_name() {
    assert_eq!(
        SafetyLimits::new(&[], &config()),
        Err(LimitsError::JointCount(0))
    );
    let mut c = config();
    c.watchdog_ms = 0.0;
    assert!(
        SafetyLimits::new(&URDF, &c)
            .unwrap_err()
            .to_string()
            .contains("safety.watchdog_ms")
    );
    let mut c = config();
    c.position_margin_rad = 1.25; // joint 1's range is exactly 2.5 rad
    let e = SafetyLimits::new(&URDF, &c).unwrap_err();
    assert!(matches!(e, LimitsError::Joint { joint: 1, .. }), "{e}");
    let mut urdf = URDF;
    urdf[0].velocity = 0.0;
    assert!(matches!(
        SafetyLimits::new(&urdf, &config()),
        Err(LimitsError::Joint { joint: 0, .. })
    ));
    // A continuous joint (no position limits) is fine: only its velocity is checked.
    let mut urdf = URDF;
    urdf[1].lower = f64::NEG_INFINITY;
    urdf[1].upper = f64::INFINITY;
    let l = SafetyLimits::new(&urdf, &config()).unwrap();
    assert_eq!(l.check(&state([0.5, 1e6], [0.0, 0.0]), 0), Ok(()));
    // Strict configuration parsing.
    let e = toml::from_str::<SafetyConfig>("watchdog_ms = 5.0\nmargin = 0.1\n").unwrap_err();
    assert!(e.to_string().contains("margin"));
    let d: SafetyConfig = toml::from_str("").unwrap();
    assert_eq!(d, SafetyConfig::default());
}

#[test]
fn a_robot_without_a_limit_the_safety_layer_needs_is_refused_naming_the_joint() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/robots/exo4.urdf");
    let exo4 = std::fs::read_to_string(path).expect("exo4");
    assert!(
        exoteach_control::safety::joint_limits(
            &sim_plant::urdf::parse(&exo4, "exo4.urdf").unwrap()
        )
        .is_ok()
    );
    // The elbow's velocity limit at 0: "not given" for the URDF reader, missing for the safety layer.
    let elbow = r#"<limit lower="0.0" upper="2.4" effort="20" velocity="3"/>"#;
    let without = exo4.replace(
        elbow,
        r#"<limit lower="0.0" upper="2.4" effort="20" velocity="0"/>"#,
    );
    assert_ne!(without, exo4);
    let model = sim_plant::urdf::parse(&without, "exo4.urdf").unwrap();
    let err = exoteach_control::safety::joint_limits(&model).unwrap_err();
    assert_eq!(
        err,
        LimitsError::Missing(sim_plant::model::MissingLimit {
            joint: "elbow_flexion".into(),
            what: sim_plant::model::LimitKind::Velocity,
        })
    );
    assert!(
        err.to_string().starts_with(
            "safety: joint \"elbow_flexion\" has no velocity limit in the robot description"
        ),
        "{err}"
    );
}

//! The minimum-jerk segment against its closed form: boundary conditions, the peak velocity
//! 1.875 d / T at T / 2, consistency of the analytic derivatives, and the duration rule.

use exoteach_control::minjerk::{ApproachConfig, MinJerk, MinJerkError, PEAK_VELOCITY_FACTOR};
use shared_types::MAX_JOINTS;

const START: [f64; 4] = [0.1, -0.4, 1.2, 0.0];
const GOAL: [f64; 4] = [0.6, -0.4, 0.2, 0.05];

fn eval(m: &MinJerk, t: f64) -> ([f64; MAX_JOINTS], [f64; MAX_JOINTS], [f64; MAX_JOINTS]) {
    let (mut q, mut dq, mut ddq) = ([9.0; MAX_JOINTS], [9.0; MAX_JOINTS], [9.0; MAX_JOINTS]);
    m.evaluate(t, &mut q, &mut dq, &mut ddq);
    (q, dq, ddq)
}

#[test]
fn boundary_conditions_hold_exactly() {
    let m = MinJerk::new(&START, &GOAL, 2.0).unwrap();
    let (q, dq, ddq) = eval(&m, 0.0);
    assert_eq!(&q[..4], &START);
    assert!(dq.iter().chain(&ddq).all(|v| *v == 0.0));
    let (q, dq, ddq) = eval(&m, 2.0);
    for i in 0..4 {
        assert!((q[i] - GOAL[i]).abs() < 1e-15, "joint {i}");
    }
    assert!(dq.iter().chain(&ddq).all(|v| v.abs() < 1e-15));
    // Unused joints are zero, and time is clamped to [0, T] (NaN counts as 0).
    assert!(q[4..].iter().all(|v| *v == 0.0));
    assert_eq!(eval(&m, -1.0), eval(&m, 0.0));
    assert_eq!(eval(&m, f64::NAN), eval(&m, 0.0));
    assert_eq!(eval(&m, 7.0), eval(&m, 2.0));
}

#[test]
fn peak_velocity_is_1_875_d_over_t_at_half_time() {
    let t_total = 1.6;
    let m = MinJerk::new(&START, &GOAL, t_total).unwrap();
    let (q, dq, ddq) = eval(&m, t_total / 2.0);
    for i in 0..4 {
        let d = GOAL[i] - START[i];
        assert!((dq[i] - 1.875 * d / t_total).abs() < 1e-14, "joint {i}");
        assert!(ddq[i].abs() < 1e-14);
        assert!((q[i] - (START[i] + d / 2.0)).abs() < 1e-15);
    }
    // No sample of the segment is faster than the peak.
    for k in 0..=1000 {
        let (_, dq, _) = eval(&m, t_total * k as f64 / 1000.0);
        for i in 0..4 {
            let d = GOAL[i] - START[i];
            assert!(dq[i].abs() <= 1.875 * d.abs() / t_total + 1e-15);
        }
    }
}

#[test]
fn analytic_derivatives_match_finite_differences() {
    let m = MinJerk::new(&START, &GOAL, 1.3).unwrap();
    let h = 1e-6;
    for k in 1..100 {
        let t = 1.3 * k as f64 / 100.0;
        let (qm, dqm, _) = eval(&m, t - h);
        let (qp, dqp, _) = eval(&m, t + h);
        let (_, dq, ddq) = eval(&m, t);
        for i in 0..4 {
            assert!(
                (dq[i] - (qp[i] - qm[i]) / (2.0 * h)).abs() < 1e-7,
                "dq joint {i} t {t}"
            );
            assert!(
                (ddq[i] - (dqp[i] - dqm[i]) / (2.0 * h)).abs() < 1e-6,
                "ddq joint {i} t {t}"
            );
        }
    }
}

#[test]
fn duration_rule_keeps_every_joint_within_its_velocity_limit() {
    let v_max = [1.0, 1.0, 2.0, 0.01];
    // Joint 2 moves 1.0 rad at 2 rad/s: 0.9375 s; joint 3 moves 0.05 rad at 0.01: 9.375 s.
    let t = MinJerk::duration_for(&START, &GOAL, &v_max, 0.5).unwrap();
    assert!((t - PEAK_VELOCITY_FACTOR * 0.05 / 0.01).abs() < 1e-12);
    let m = MinJerk::new(&START, &GOAL, t).unwrap();
    let (_, dq, _) = eval(&m, t / 2.0);
    assert!(
        (dq[3] - 0.01).abs() < 1e-15,
        "the slowest joint reaches exactly its limit"
    );
    assert!(dq[2].abs() < 2.0);
    // At least the minimum, even for no motion.
    assert_eq!(MinJerk::duration_for(&START, &START, &v_max, 0.5), Ok(0.5));
    // The approach uses a fraction of the limits.
    let config = ApproachConfig {
        speed_fraction: 0.5,
        min_duration_s: 0.1,
    };
    let a = MinJerk::approach(&START, &GOAL, &v_max, &config).unwrap();
    assert!((a.duration() - 2.0 * t).abs() < 1e-12);
}

#[test]
fn bad_segments_are_refused_with_the_joint_and_rule() {
    assert_eq!(
        MinJerk::new(&START, &GOAL[..3], 1.0),
        Err(MinJerkError::JointCount { start: 4, goal: 3 })
    );
    assert!(MinJerk::new(&[], &[], 1.0).is_err());
    assert!(MinJerk::new(&[0.0; 9], &[0.0; 9], 1.0).is_err());
    assert_eq!(
        MinJerk::new(&START, &GOAL, 0.0),
        Err(MinJerkError::Duration(0.0))
    );
    let mut goal = GOAL;
    goal[2] = f64::NAN;
    assert!(matches!(
        MinJerk::new(&START, &goal, 1.0),
        Err(MinJerkError::Position { joint: 2, .. })
    ));
    assert_eq!(
        MinJerk::duration_for(&START, &GOAL, &[1.0, 0.0, 1.0, 1.0], 0.5),
        Err(MinJerkError::VelocityLimit {
            joint: 1,
            value: 0.0
        })
    );
    let config = ApproachConfig {
        speed_fraction: 1.5,
        min_duration_s: 0.5,
    };
    assert_eq!(
        MinJerk::approach(&START, &GOAL, &[1.0; 4], &config),
        Err(MinJerkError::SpeedFraction(1.5))
    );
    let config = ApproachConfig {
        speed_fraction: 0.5,
        min_duration_s: -1.0,
    };
    assert_eq!(
        MinJerk::approach(&START, &GOAL, &[1.0; 4], &config),
        Err(MinJerkError::Duration(-1.0))
    );
    let e = MinJerk::duration_for(&START, &GOAL, &[1.0, 0.0, 1.0, 1.0], 0.5).unwrap_err();
    assert!(e.to_string().contains("joint 1"));
}

#[test]
fn the_profile_is_at_rest_at_both_ends_and_clamped_outside() {
    use exoteach_control::minjerk::min_jerk;
    for s in [-1.0, 0.0, f64::NAN] {
        let p = min_jerk(s);
        assert_eq!((p.position, p.velocity, p.acceleration), (0.0, 0.0, 0.0));
    }
    for s in [1.0, 7.0] {
        let p = min_jerk(s);
        assert_eq!((p.position, p.velocity, p.acceleration), (1.0, 0.0, 0.0));
    }
    let half = min_jerk(0.5);
    assert!((half.position - 0.5).abs() < 1e-15);
    assert!((half.velocity - 1.875).abs() < 1e-15);
    assert!(half.acceleration.abs() < 1e-15);
    // The derivatives are those of the position (central differences).
    let h = 1e-6;
    for s in [0.1, 0.3, 0.7, 0.9] {
        let (a, b) = (min_jerk(s - h), min_jerk(s + h));
        assert!(((b.position - a.position) / (2.0 * h) - min_jerk(s).velocity).abs() < 1e-8);
        assert!(((b.velocity - a.velocity) / (2.0 * h) - min_jerk(s).acceleration).abs() < 1e-6);
    }
}

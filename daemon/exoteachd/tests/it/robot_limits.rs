//! The robot's limits as the daemon takes them: a limit the URDF leaves out is asked for by joint
//! and configuration key, `[limits.<joint>]` supplies it, and a continuous joint is unbounded in
//! position but keeps its velocity and effort limits.

use std::path::Path;

use exoteach_control::Motion;
use exoteach_test_support::temp::TempDir;
use exoteachd::config::{DaemonConfig, Overrides};
use exoteachd::daemon::{Robot, build_loop};
use shared_types::MAX_JOINTS;

const ELBOW: &str = r#"<limit lower="0.0" upper="2.4" effort="20" velocity="3"/>"#;
const ROTATION: &str = r#"<joint name="shoulder_rotation" type="revolute">"#;

fn workspace_file(path: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path);
    std::fs::read_to_string(path).expect("a shipped file")
}

/// The shipped configuration on the exo4 URDF changed by `urdf`, with `extra` appended.
fn build(dir: &TempDir, urdf: impl Fn(&str) -> String, extra: &str) -> Result<Robot, String> {
    let exo4 = workspace_file("config/robots/exo4.urdf");
    let changed = urdf(&exo4);
    std::fs::write(dir.join("robot.urdf"), changed).expect("write the URDF");
    let text = workspace_file("config/exoteach.toml")
        .replace("robot = \"robots/exo4.urdf\"", "robot = \"robot.urdf\"")
        + extra;
    let config = DaemonConfig::from_str(&text, &dir.join("exoteachd.toml"), &Overrides::default())
        .map_err(|e| e.to_string())?;
    build_loop(&config)
        .map(|(_, robot)| robot)
        .map_err(|e| e.to_string())
}

#[test]
fn a_limit_the_urdf_leaves_out_is_asked_for_by_joint_and_key_and_the_configuration_gives_it() {
    let dir = TempDir::new("exoteachd-robot-limits-missing");
    let without_velocity = |u: &str| {
        let changed = u.replace(
            ELBOW,
            r#"<limit lower="0.0" upper="2.4" effort="20" velocity="0"/>"#,
        );
        assert_ne!(changed, u);
        changed
    };
    let err = build(&dir, without_velocity, "").err().expect("refused");
    assert!(err.contains("exoteachd.toml"), "{err}");
    assert!(
        err.contains("joint \"elbow_flexion\" has no velocity limit")
            && err.contains("`velocity` under [limits.elbow_flexion]"),
        "{err}"
    );
    let robot = build(
        &dir,
        without_velocity,
        "\n[limits.elbow_flexion]\nvelocity = 2.5\n",
    )
    .expect("completed by the configuration");
    // The shipped velocity_scale is 1: the safety layer's limit is the configuration's value.
    assert_eq!(robot.limits.velocity()[3], 2.5);
    assert_eq!(robot.limits.velocity()[2], 3.0);

    // Position limits are asked for as `lower` and `upper` and given together.
    let without_range = |u: &str| {
        u.replace(
            ELBOW,
            r#"<limit lower="0.0" upper="0.0" effort="20" velocity="3"/>"#,
        )
    };
    let err = build(&dir, without_range, "").err().expect("refused");
    assert!(
        err.contains("no position limit")
            && err.contains("`lower` and `upper` under [limits.elbow_flexion]"),
        "{err}"
    );
    let robot = build(
        &dir,
        without_range,
        "\n[limits.elbow_flexion]\nlower = 0.1\nupper = 2.0\n",
    )
    .expect("completed");
    let margin = 0.02; // the shipped position_margin_rad
    assert!((robot.limits.lower()[3] - (0.1 + margin)).abs() < 1e-12);
    assert!((robot.limits.upper()[3] - (2.0 - margin)).abs() < 1e-12);
    assert_eq!((robot.ranges[3].lower, robot.ranges[3].upper), (0.1, 2.0));
}

#[test]
fn limit_tables_that_do_not_fit_are_refused_by_field() {
    let dir = TempDir::new("exoteachd-robot-limits-bad");
    let same = |u: &str| u.to_string();
    let cases = [
        (
            "\n[limits.elbow_flexion]\nvelocity = -1.0\n",
            "field `limits.elbow_flexion.velocity`: must be finite and > 0, is -1",
        ),
        (
            "\n[limits.elbow_flexion]\nlower = 0.1\n",
            "field `limits.elbow_flexion.upper`: must be given with lower",
        ),
        (
            "\n[limits.elbow_flexion]\nlower = 1.0\nupper = 0.5\n",
            "field `limits.elbow_flexion.lower`: must be finite and below upper (0.5), is 1",
        ),
        (
            "\n[limits.elbow_flexion]\nspeed = 1.0\n",
            "unknown field `speed`",
        ),
        (
            "\n[limits.wrist]\neffort = 5.0\n",
            "field `limits.wrist`: not a moving joint of the robot (its joints: shoulder_flexion, \
             shoulder_abduction, shoulder_rotation, elbow_flexion)",
        ),
    ];
    for (extra, message) in cases {
        let err = build(&dir, same, extra).err().expect("refused");
        assert!(err.contains(message), "{extra}: {err}");
        assert!(err.contains("exoteachd.toml"), "{err}");
    }
}

#[test]
fn a_continuous_joint_is_unbounded_in_position_and_keeps_its_velocity_limit() {
    let dir = TempDir::new("exoteachd-robot-limits-continuous");
    let continuous = |u: &str| {
        let changed = u.replace(
            ROTATION,
            r#"<joint name="shoulder_rotation" type="continuous">"#,
        );
        assert_ne!(changed, u);
        changed
    };
    let robot = build(&dir, continuous, "").expect("a continuous joint needs no position limits");
    let limits = &robot.limits;
    assert_eq!(limits.lower()[2], f64::NEG_INFINITY);
    assert_eq!(limits.upper()[2], f64::INFINITY);
    assert_eq!(limits.velocity()[2], 3.0);
    assert_eq!(limits.effort()[2], 20.0);
    assert!(!robot.ranges[2].is_bounded() && robot.ranges[3].is_bounded());
    // Three turns and a bit: no soft limit; the velocity limit still applies.
    let mut state = Motion {
        q: [0.0; MAX_JOINTS],
        dq: [0.0; MAX_JOINTS],
    };
    state.q[..4].copy_from_slice(&[0.5, 0.5, 3.0 * std::f64::consts::TAU + 0.3, 1.0]);
    assert_eq!(limits.check(&state, 0), Ok(()));
    state.q[2] = -20.0;
    assert_eq!(limits.check(&state, 0), Ok(()));
    state.dq[2] = 3.5;
    let violation = limits.check(&state, 0).expect_err("too fast");
    assert_eq!(violation.joint, Some(2), "{violation:?}");
    // Position limits in the configuration for a continuous joint are refused.
    let err = build(
        &dir,
        continuous,
        "\n[limits.shoulder_rotation]\nlower = -1.0\nupper = 1.0\n",
    )
    .err()
    .expect("refused");
    assert!(
        err.contains("field `limits.shoulder_rotation`: a continuous joint has no position limits"),
        "{err}"
    );
}

//! A skill is played inside THIS robot's limits: a stored skill whose trajectory leaves the soft
//! position limits or the velocity limits is refused at load with the joint, the time and the
//! value, whatever limits the file itself writes; a play faster than the velocity limits allow
//! is refused; the clamp is the robot's.

use exoteach_learn::skill::Skill;
use exoteach_system_tests::{reach_skill, shipped_config};
use exoteach_test_support::TempDir;
use exoteachd::daemon::{Robot, build_loop};
use exoteachd::skills::{BookError, OpenProblem, SkillBook};
use exoteachd::storage::StorageLimits;

/// The shipped robot and a skill trained on three reaches.
fn robot_and_reach() -> (Robot, Skill) {
    let (_, robot) = build_loop(&shipped_config()).expect("robot");
    (robot, reach_skill())
}

const ELBOW: usize = 3;

#[test]
fn a_skill_that_leaves_the_robots_limits_is_refused_with_joint_time_and_value() {
    let (robot, reach) = robot_and_reach();
    let data = TempDir::new("skill-limits");
    let (mut book, problems) = SkillBook::open(
        data.path(),
        &robot.joints,
        robot.limits,
        StorageLimits::default(),
        exoteach_control::FollowConfig::default().spread_floor_rad,
    )
    .expect("open");
    assert!(problems.is_empty());
    book.put_skill("reach", reach.clone())
        .expect("a reach inside the limits");
    assert!(book.trajectory("reach").is_some());

    // Hand-edited: the elbow's knots 1.2 rad higher (up to about 2.6 rad, past the soft upper
    // limit 2.4 - 0.02), and limits of +-10 rad written into the file.
    let mut edited = reach.clone();
    edited.joint[ELBOW].lower = Some(-10.0);
    edited.joint[ELBOW].upper = Some(10.0);
    for knot in &mut edited.joint[ELBOW].knots {
        knot[1] += 1.2;
    }
    let highest_knot = edited.joint[ELBOW]
        .knots
        .iter()
        .map(|k| k[1])
        .fold(f64::NEG_INFINITY, f64::max);
    let soft_upper = robot.limits.upper()[ELBOW];
    assert!((soft_upper - (2.4 - 0.02)).abs() < 1e-12);
    assert!(highest_knot > soft_upper);
    let refused = book.put_skill("edited", edited).unwrap_err();
    match &refused {
        BookError::OutsideLimits {
            joint,
            time,
            value,
            limit,
            ..
        } => {
            assert_eq!(joint, "elbow_flexion");
            // The curve passes through its knots: its highest point is at least the highest.
            assert!(*value >= highest_knot, "{refused}");
            assert_eq!(*limit, soft_upper);
            assert!((0.0..=reach.duration).contains(time), "{refused}");
        }
        other => panic!("{other}"),
    }
    let text = refused.to_string();
    assert!(
        text.contains("elbow_flexion") && text.contains("position"),
        "{text}"
    );
    assert!(book.trajectory("edited").is_none(), "not playable");

    // Ten times faster than taught: about 6 rad/s, past the 3 rad/s limit.
    let mut fast = reach.clone();
    fast.duration /= 10.0;
    let refused = book.put_skill("fast", fast).unwrap_err();
    assert!(
        matches!(&refused, BookError::OutsideLimits { what, value, limit, .. }
            if what.starts_with("speed") && value.abs() > *limit && *limit == 3.0),
        "{refused}"
    );

    // The stored files are checked again when the daemon starts: both refused, reach kept.
    drop(book);
    let (book, problems) = SkillBook::open(
        data.path(),
        &robot.joints,
        robot.limits,
        StorageLimits::default(),
        exoteach_control::FollowConfig::default().spread_floor_rad,
    )
    .expect("open");
    let refused: Vec<String> = problems
        .iter()
        .filter_map(|p| match p {
            OpenProblem::Skill(BookError::OutsideLimits { path, .. }) => {
                path.file_stem().map(|s| s.to_string_lossy().into_owned())
            }
            _ => None,
        })
        .collect();
    assert_eq!(refused, ["edited", "fast"], "{problems:?}");
    assert!(book.trajectory("reach").is_some());
}

#[test]
fn a_play_faster_than_the_velocity_limits_allow_is_refused_and_the_clamp_is_the_robots() {
    let (robot, mut reach) = robot_and_reach();
    // Limits written in the file that are narrower than the robot's count for nothing.
    for joint in &mut reach.joint {
        joint.lower = Some(0.0);
        joint.upper = Some(0.01);
    }
    let data = TempDir::new("skill-speed");
    let (mut book, _) = SkillBook::open(
        data.path(),
        &robot.joints,
        robot.limits,
        StorageLimits::default(),
        exoteach_control::FollowConfig::default().spread_floor_rad,
    )
    .expect("open");
    book.put_skill("reach", reach.clone()).expect("store");
    let (playable, duration) = book.trajectory("reach").expect("playable");
    let (mut q, mut dq, mut ddq) = ([0.0; 4], [0.0; 4], [0.0; 4]);
    playable.evaluate(0.5 * duration, &mut q, &mut dq, &mut ddq);
    assert!(q[ELBOW] > 0.5, "not clamped to the file's 0.01 rad: {q:?}");
    assert!(book.check_speed("reach", 1.0).is_ok());
    let refused = book.check_speed("reach", 10.0).unwrap_err();
    match refused {
        BookError::TooFast {
            time,
            value,
            limit,
            ref joint,
            ..
        } => {
            assert!(value.abs() > limit);
            // The speed reached is the trajectory's velocity at that point times the speed.
            let i = robot.joints.iter().position(|j| j == joint).expect("joint");
            playable.evaluate(time * 10.0, &mut q, &mut dq, &mut ddq);
            assert!((dq[i] * 10.0 - value).abs() < 1e-9, "{refused}");
        }
        other => panic!("{other}"),
    }
}

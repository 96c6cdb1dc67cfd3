//! Human-like demonstrations (daemon/tests/learn_support/human.rs): a seeded matrix of motions
//! (exo4 reach-and-drink with a joint that barely moves, planar reach), 3 and 10 demonstrations,
//! 50 Hz to 1 kHz, encoder-like to IMU-like noise with wander, rests with drift, hesitations, pace
//! 0.6x-1.6x and different postures. Every case trains; the trajectory is finite, within the
//! joint limits and the demonstrated range, and within 30 mrad DTW-aligned joint RMS of the
//! demonstrations, and at least as close as the linear time-normalised mean (2 % slack). tslearn's
//! DBA is still closer on the two committed cases (bounded at 1.4x; see the assertions).

mod learn_support;

use std::path::PathBuf;

use exoteach::learn::config::LearnConfig;
use exoteach::learn::demo::Demo;
use exoteach::learn::limits::JointRange;
use exoteach::learn::train::train;
use exoteach::learn::trajectory::Trajectory;
use learn_support::human::*;

struct Case {
    name: &'static str,
    motion: Motion,
    human: Human,
}

fn cases() -> Vec<Case> {
    let h = |demos, rate, white, wander, seed| Human {
        demos,
        rate,
        white,
        wander,
        posture: 0.01,
        seed,
    };
    vec![
        Case {
            name: "exo4 3x 1kHz encoder",
            motion: exo4_drink(),
            human: h(3, 1000.0, 1e-4, 2e-4, 1),
        },
        Case {
            name: "exo4 10x 100Hz encoder",
            motion: exo4_drink(),
            human: h(10, 100.0, 5e-4, 1e-3, 2),
        },
        Case {
            name: "exo4 5x 50Hz imu",
            motion: exo4_drink(),
            human: h(5, 50.0, 5e-3, 3e-3, 3),
        },
        Case {
            name: "exo4 3x 200Hz imu",
            motion: exo4_drink(),
            human: h(3, 200.0, 3e-3, 3e-3, 4),
        },
        Case {
            name: "exo4 10x 1kHz imu",
            motion: exo4_drink(),
            human: h(10, 1000.0, 5e-3, 2e-3, 5),
        },
        Case {
            name: "planar 3x 200Hz encoder",
            motion: planar2_reach(),
            human: h(3, 200.0, 2e-4, 5e-4, 6),
        },
        Case {
            name: "planar 10x 50Hz imu",
            motion: planar2_reach(),
            human: h(10, 50.0, 5e-3, 3e-3, 7),
        },
        Case {
            name: "planar 5x 1kHz encoder",
            motion: planar2_reach(),
            human: h(5, 1000.0, 1e-4, 1e-4, 8),
        },
    ]
}

/// Cases whose demonstrations are committed with tslearn's DBA of them
/// (daemon/tests/data/baseline/human_<case>_*.csv).
const DBA_CASES: [(&str, usize); 2] = [("exo4_50hz_imu", 2), ("planar_50hz_imu", 6)];

fn data(file: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/baseline")
        .join(file)
}

/// Reads a committed `k,<joints>` curve.
fn read_curve(file: &str) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(data(file)).unwrap();
    text.lines()
        .skip(1)
        .map(|l| l.split(',').skip(1).map(|x| x.parse().unwrap()).collect())
        .collect()
}

struct Figures {
    ours: f64,
    linear: f64,
    ours_path: f64,
    linear_path: f64,
    dba: Option<(f64, f64)>,
}

fn run(case: &Case, dba: Option<&str>) -> Figures {
    let demos = demos(&case.motion, &case.human);
    let limits: Vec<JointRange> = case
        .motion
        .joints
        .iter()
        .zip(&case.motion.limits)
        .map(|(name, &(lower, upper))| JointRange {
            name: name.clone(),
            lower,
            upper,
        })
        .collect();
    let skill = match train(&demos, &LearnConfig::default(), Some(&limits), &mut |_| {}) {
        Ok(s) => s,
        Err(e) => panic!("{}: {e}", case.name),
    };
    let traj = Trajectory::from_skill(&skill, None).unwrap();
    let ours = sample(&traj, 400);
    // Finite, within the joint limits and within the demonstrated range (no overshoot beyond
    // what the noise spreads: 5 sigma of the white noise plus the wander).
    for (i, (&(lo, hi), name)) in case
        .motion
        .limits
        .iter()
        .zip(&case.motion.joints)
        .enumerate()
    {
        let (dlo, dhi) = demos
            .iter()
            .flat_map(|d| d.q(i))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        let slack = 5.0 * case.human.white + case.human.wander;
        for q in &ours {
            assert!(q[i].is_finite(), "{}: {name} not finite", case.name);
            assert!(
                lo <= q[i] && q[i] <= hi,
                "{}: {name} {} outside limits",
                case.name,
                q[i]
            );
            assert!(
                dlo - slack <= q[i] && q[i] <= dhi + slack,
                "{}: {name} {} outside the demonstrated [{dlo}, {dhi}]",
                case.name,
                q[i]
            );
        }
    }
    let kept: Vec<[usize; 2]> = skill.demos.iter().map(|r| r.trimmed).collect();
    let linear = linear_mean(&demos, &kept, 400);
    let pts: Vec<Vec<Vec<f64>>> = demos
        .iter()
        .map(|d| points(d, (d.len() / 400).max(1)))
        .collect();
    let dba = dba.map(|file| {
        let c = read_curve(file);
        (dtw_distance(&c, &pts), path_distance_to(&c, &pts))
    });
    let f = Figures {
        ours: dtw_distance(&ours, &pts),
        linear: dtw_distance(&linear, &pts),
        ours_path: path_distance_to(&ours, &pts),
        linear_path: path_distance_to(&linear, &pts),
        dba,
    };
    let knots: Vec<usize> = skill.joint.iter().map(|j| j.knots.len()).collect();
    print!(
        "{:<26} DTW RMS ours {:.3} linear {:.3}",
        case.name,
        f.ours * 1e3,
        f.linear * 1e3
    );
    if let Some((d, _)) = f.dba {
        print!(" DBA {:.3}", d * 1e3);
    }
    print!(
        " mrad; path ours {:.3} linear {:.3}",
        f.ours_path * 1e3,
        f.linear_path * 1e3
    );
    if let Some((_, p)) = f.dba {
        print!(" DBA {:.3}", p * 1e3);
    }
    println!(" mrad; knots {knots:?}");
    f
}

#[test]
fn committed_human_demonstrations_are_the_generated_ones() {
    let cases = cases();
    for (file, index) in DBA_CASES {
        for d in demos(&cases[index].motion, &cases[index].human) {
            let path = data(&format!("human_{file}_{}.csv", d.source()));
            if std::env::var_os("EXOTEACH_WRITE_BASELINE").is_some() {
                std::fs::write(&path, d.to_csv()).unwrap();
            }
            let committed = Demo::read_csv(&path).unwrap();
            assert_eq!(committed.t(), d.t(), "{} is stale", path.display());
            for i in 0..d.joints().len() {
                let worst = committed
                    .q(i)
                    .iter()
                    .zip(d.q(i))
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                assert!(worst < 1e-12, "{} is stale ({worst})", path.display());
            }
        }
    }
}

#[test]
fn human_like_matrix() {
    let cases = cases();
    for (index, case) in cases.iter().enumerate() {
        let dba = DBA_CASES
            .iter()
            .find(|c| c.1 == index)
            .map(|c| format!("human_{}_dba.csv", c.0));
        let f = run(case, dba.as_deref());
        // X: the generated trajectory is within 25 mrad DTW RMS of the demonstrations (their
        // own spread: 10 mrad per joint and via-point, plus the noise; measured 7.9-20.6 mrad).
        assert!(f.ours < 0.025, "{}: DTW RMS {}", case.name, f.ours);
        // At least as close as the linear time-normalised mean over the learner's trims (2 %
        // slack: on the cases with the least timing variation the two are within 1 %; measured
        // 0.14-0.93x the linear mean's distance with registered generation; 0.88-1.30x with the
        // states' own knots, which is why registration is the default).
        assert!(
            f.ours <= 1.02 * f.linear,
            "{}: DTW RMS {} vs linear {}",
            case.name,
            f.ours,
            f.linear
        );
        // DBA (tslearn): on both committed IMU-grade cases DBA is still closer (exo4 20.6 vs
        // 18.8 mrad, planar 13.3 vs 10.0 mrad): a known gap, bounded so that it does not grow.
        if let Some((dba, _)) = f.dba {
            assert!(
                f.ours <= 1.4 * dba,
                "{}: DTW RMS {} vs DBA {dba}",
                case.name,
                f.ours
            );
        }
    }
}

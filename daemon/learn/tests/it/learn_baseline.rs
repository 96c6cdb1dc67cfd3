//! Baselines: on time-warped demonstrations of the two-link arm's circle and broken line, the
//! generated path is closer to them than a linear time-normalised mean and closer than tslearn's
//! DBA (at most 3/4 of its DTW RMS, 1/2 of its path distance; docs/method.md defines both).

// Data: daemon/learn/tests/data/baseline/<path>_demo<r>.csv are these demonstrations (checked to be
// what this code generates; `EXOTEACH_WRITE_BASELINE=1 cargo test -p exoteach-learn --test it
// learn_baseline` rewrites them); <path>_dba.csv is tslearn's DBA of them, written by
// `python3 tests/python/dba_baseline.py` (needs tslearn; CI needs no Python).

use exoteach_learn::config::LearnConfig;
use exoteach_learn::demo::Demo;
use exoteach_learn::train::train;
use exoteach_learn::trajectory::Trajectory;
use exoteach_test_support::learn::committed::{assert_committed, baseline_data, read_curve};
use exoteach_test_support::learn::*;

const RATE: f64 = 200.0;

/// The five demonstrations' timings: (motion s, rests s, warp, pause (path parameter, s)).
const TIMINGS: [Timing; 5] = [
    Timing::new(2.0, (0.3, 0.5), 0.0, None),
    Timing::new(2.8, (0.1, 0.2), 0.6, None),
    Timing::new(3.2, (0.5, 0.1), -0.4, Some((0.4, 0.6))),
    Timing::new(2.3, (0.2, 0.4), 0.7, None),
    Timing::new(2.9, (0.4, 0.3), -0.7, Some((0.7, 0.4))),
];

fn name(path: Path) -> &'static str {
    match path {
        Path::Circle => "circle",
        Path::BrokenLine => "broken_line",
    }
}

fn baseline_demos(path: Path) -> Vec<Demo> {
    demos(path, &TIMINGS, RATE, 2e-4, 100)
}

#[test]
fn committed_demonstrations_are_the_generated_ones() {
    for path in [Path::Circle, Path::BrokenLine] {
        for (r, d) in baseline_demos(path).iter().enumerate() {
            assert_committed(&baseline_data(&format!("{}_demo{r}.csv", name(path))), d);
        }
    }
}

#[test]
fn generated_path_beats_the_linear_mean_and_matches_dba() {
    for path in [Path::Circle, Path::BrokenLine] {
        let demos = baseline_demos(path);
        let skill = train(&demos, &LearnConfig::default(), None, 1, &mut |_| {}).unwrap();
        let ours = sample(&Trajectory::from_skill(&skill, None).unwrap(), 400);
        let kept: Vec<[usize; 2]> = skill.demos.iter().map(|r| r.trimmed).collect();
        let linear = linear_mean(&demos, &kept, 400);
        let dba = read_curve(&format!("{}_dba.csv", name(path)), demos[0].joints());
        let demo_points: Vec<Vec<Vec<f64>>> = demos.iter().map(points).collect();
        let task = |c: &[Vec<f64>]| c.iter().map(fk).collect::<Vec<_>>();
        let demo_tips: Vec<Vec<[f64; 2]>> = demo_points.iter().map(|d| task(d)).collect();
        let figures: Vec<(&str, f64, f64, f64)> = [
            ("generated", &ours),
            ("linear mean", &linear),
            ("DBA", &dba),
        ]
        .into_iter()
        .map(|(label, c)| {
            (
                label,
                path_distance_to(c, &demo_points),
                dtw_distance(c, &demo_points),
                path_distance_to(&task(c), &demo_tips),
            )
        })
        .collect();
        for (label, p, d, t) in &figures {
            println!(
                "{:<12} {:<12} path distance {:.3} mrad (tip {:.3} mm), DTW RMS {:.3} mrad",
                name(path),
                label,
                p * 1e3,
                t * 1e3,
                d * 1e3
            );
        }
        let (ours, linear, dba) = (figures[0].2, figures[1].2, figures[2].2);
        assert!(
            ours < linear,
            "{path:?}: DTW RMS {ours} vs linear mean {linear}"
        );
        assert!(ours <= 0.75 * dba, "{path:?}: DTW RMS {ours} vs DBA {dba}");
        // On the timing-free path distance the generated path beats the linear mean by far, and
        // DBA by a factor of two.
        let (ours_path, linear_path, dba_path) = (figures[0].1, figures[1].1, figures[2].1);
        assert!(ours_path < 0.1 * linear_path);
        assert!(
            ours_path <= 0.5 * dba_path,
            "{path:?}: path distance {ours_path} vs DBA {dba_path}"
        );
    }
}

//! Invariance to timing: the same path demonstrated at different speeds, with time warps, a
//! mid-motion pause and different rests, gives the same symbol sequences as uniformly timed
//! demonstrations, and nearly the same generated path.

use exoteach_learn::codebook::Codebook;
use exoteach_learn::config::LearnConfig;
use exoteach_learn::demo::Demo;
use exoteach_learn::keypoints::{Hysteresis, key_points};
use exoteach_learn::skill::Skill;
use exoteach_learn::train::train;
use exoteach_learn::trajectory::Trajectory;
use exoteach_learn::trim::rest_postures;
use exoteach_test_support::learn::*;

/// The five warped demonstrations' timings: (motion s, rests s, warp, pause (path parameter, s)).
const WARPED: [Timing; 5] = [
    Timing::new(1.6, (0.3, 0.6), 0.0, None),
    Timing::new(2.6, (0.05, 0.2), 0.4, None),
    Timing::new(3.2, (0.6, 0.05), -0.3, Some((0.45, 0.6))),
    Timing::new(2.2, (0.2, 0.4), 0.6, None),
    Timing::new(2.9, (0.4, 0.3), -0.6, Some((0.75, 0.3))),
];

/// Five uniformly timed demonstrations.
const UNIFORM: [Timing; 5] = [Timing::uniform(2.5); 5];

/// The demonstrations of `path` with `timings` at 1 kHz, joint noise `sigma` (rad).
fn timed_demos(path: Path, timings: &[Timing], sigma: f64) -> Vec<Demo> {
    demos(path, timings, 1000.0, sigma, 11)
}

/// Symbol sequences of every demonstration of joint `i`, quantised with `codebook`, on the ranges
/// the skill kept after trimming.
fn sequences(
    skill: &Skill,
    demos: &[Demo],
    i: usize,
    codebook: &Codebook,
    margin: f64,
) -> Vec<Vec<usize>> {
    let c = LearnConfig::default();
    let h = Hysteresis {
        fraction: c.hysteresis,
        margin,
    };
    demos
        .iter()
        .zip(&skill.demos)
        .map(|(d, rec)| {
            let r = rec.trimmed[0]..rec.trimmed[1] + 1;
            key_points(
                codebook,
                &d.t()[r.clone()],
                &d.q(i)[r.clone()],
                rest_postures(d, &r, i),
                h,
                &c,
            )
            .iter()
            .map(|k| k.symbol)
            .collect()
        })
        .collect()
}

fn tip_path(skill: &Skill) -> Vec<[f64; 2]> {
    let traj = Trajectory::from_skill(skill, None).unwrap();
    sample(&traj, 1500).into_iter().map(fk).collect()
}

#[test]
fn same_symbols_whatever_the_timing() {
    for path in [Path::Circle, Path::BrokenLine] {
        for sigma in [0.0, 2e-4] {
            let config = LearnConfig::default();
            let warped_demos = timed_demos(path, &WARPED, sigma);
            let uniform_demos = timed_demos(path, &UNIFORM, sigma);
            let warped_skill = train(&warped_demos, &config, None, 1, &mut |_| {}).unwrap();
            let uniform_skill = train(&uniform_demos, &config, None, 1, &mut |_| {}).unwrap();
            for i in 0..2 {
                // One codebook (the uniform one) for both sets: every demonstration, whatever its
                // speed, warp, pause or rests, gives the uniform demonstrations' sequence.
                let codebook = &uniform_skill.joint[i].codebook;
                let margin = uniform_skill.joint[i].hysteresis_margin;
                let reference = sequences(&uniform_skill, &uniform_demos, i, codebook, margin);
                let seqs = sequences(&warped_skill, &warped_demos, i, codebook, margin);
                for s in reference.iter().chain(&seqs) {
                    assert_eq!(s, &reference[0], "{path:?} sigma {sigma} joint {i}");
                }
                // And within the warped set with its own pooled codebook.
                let own = sequences(
                    &warped_skill,
                    &warped_demos,
                    i,
                    &warped_skill.joint[i].codebook,
                    warped_skill.joint[i].hysteresis_margin,
                );
                for s in &own {
                    assert_eq!(
                        s, &own[0],
                        "{path:?} sigma {sigma} joint {i} (own codebook)"
                    );
                }
                println!(
                    "{path:?} sigma {sigma} joint {i}: {} symbols in every demonstration",
                    reference[0].len()
                );
            }
        }
    }
}

#[test]
fn same_generated_path_whatever_the_timing() {
    for path in [Path::Circle, Path::BrokenLine] {
        // The generated tip path of a skill trained on demonstrations with `timings`.
        let tips = |timings: &[Timing]| {
            let demos = timed_demos(path, timings, 2e-4);
            tip_path(&train(&demos, &LearnConfig::default(), None, 1, &mut |_| {}).unwrap())
        };
        let (a, b) = (tips(&WARPED), tips(&UNIFORM));
        let d = symmetric_path_distance(&a, &b);
        let (_, max) = path_error(&a, &b);
        println!(
            "{path:?}: generated tip paths (warped vs uniform demos): symmetric RMS {:.3} mm, max {:.3} mm",
            d * 1e3,
            max * 1e3
        );
        assert!(d < 0.5e-3, "{path:?}: {d} m");
        assert!(max < 2.0e-3, "{path:?}: {max} m");
    }
}

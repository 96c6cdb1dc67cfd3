//! Accuracy in task space: the two-link arm's circle and broken line, demonstrated with different
//! speeds, warps, pauses, rests and 0.2 mrad noise; the learned path through forward kinematics
//! against the true path (the symmetric path distance of docs/method.md, and its maximum).

use exoteach_learn::config::{Generation, LearnConfig, RegionValue, StateValue, TurningPoints};
use exoteach_learn::interp::Interpolation;
use exoteach_learn::train::train;
use exoteach_learn::trajectory::Trajectory;
use exoteach_test_support::learn::*;

/// The five demonstrations' timings: (motion s, rests s, warp, pause (path parameter, s)).
const TIMINGS: [Timing; 5] = [
    Timing::new(2.0, (0.3, 0.5), 0.0, None),
    Timing::new(2.6, (0.1, 0.2), 0.3, None),
    Timing::new(3.0, (0.5, 0.1), -0.3, Some((0.4, 0.5))),
    Timing::new(2.3, (0.2, 0.4), 0.5, None),
    Timing::new(2.8, (0.4, 0.3), -0.5, Some((0.7, 0.3))),
];

fn task_error(path: Path, config: &LearnConfig) -> (f64, f64, usize) {
    let demos = demos(path, &TIMINGS, 1000.0, 2e-4, 1);
    let skill = train(&demos, config, None, 1, &mut |_| {}).expect("trains");
    let traj = Trajectory::from_skill(&skill, None).unwrap();
    let tip: Vec<[f64; 2]> = sample(&traj, 2000).into_iter().map(fk).collect();
    // Both ways: the generated path stays on the true one, and covers all of it.
    let truth = path.polyline(4000);
    let (on, on_max) = path_error(&tip, &truth);
    let (cover, cover_max) = path_error(&decimate(&truth, 1000), &tip);
    let rms = (0.5 * (on * on + cover * cover)).sqrt();
    let max = on_max.max(cover_max);
    let knots = skill.joint.iter().map(|j| j.knots.len()).sum();
    (rms, max, knots)
}

/// The default configuration: within 0.1 mm RMS (0.3 mm worst) of the true circle and broken line
/// (measured with PCHIP 0.021 mm / 0.090 mm and 0.007 mm / 0.036 mm; with the clamped spline
/// 0.020 / 0.063 and 0.007 / 0.022).
#[test]
fn default_config_tracks_circle_and_broken_line_within_a_tenth_of_a_millimetre_rms() {
    for path in [Path::Circle, Path::BrokenLine] {
        let (rms, max, knots) = task_error(path, &LearnConfig::default());
        println!(
            "{path:?} default: task-space RMS {:.3} mm, max {:.3} mm, {knots} knots",
            rms * 1e3,
            max * 1e3
        );
        assert!(rms < 1.0e-4, "{path:?}: RMS {rms} m");
        assert!(max < 3.0e-4, "{path:?}: max {max} m");
    }
}

/// The turning-point extremum (this project's default) beats the plain run mean (the literal
/// reading, still reachable with `turning_points = "mean"`) where codebooks are coarse, and the
/// clamped spline (the option to PCHIP) is also within a millimetre.
#[test]
fn turning_point_extremum_beats_run_means_on_coarse_codebooks() {
    for path in [Path::Circle, Path::BrokenLine] {
        // Turning-point key-points only shape the knots of state generation.
        let coarse = LearnConfig {
            codebook_rms_fraction: 0.02,
            generation: Generation::States,
            ..LearnConfig::default()
        };
        let mean = LearnConfig {
            turning_points: TurningPoints::Mean,
            ..coarse.clone()
        };
        let (rms_extremum, max_extremum, _) = task_error(path, &coarse);
        let (rms_mean, max_mean, _) = task_error(path, &mean);
        println!(
            "{path:?} 2 % codebooks: extremum RMS {:.3} mm (max {:.3}), run mean RMS {:.3} mm (max {:.3})",
            rms_extremum * 1e3,
            max_extremum * 1e3,
            rms_mean * 1e3,
            max_mean * 1e3
        );
        assert!(rms_extremum < rms_mean);
        let spline = LearnConfig {
            interpolation: Interpolation::ClampedSpline,
            ..LearnConfig::default()
        };
        let (rms, max, _) = task_error(path, &spline);
        println!(
            "{path:?} clamped spline: RMS {:.3} mm, max {:.3} mm",
            rms * 1e3,
            max * 1e3
        );
        assert!(rms < 1.0e-3 && max < 3.0e-3);
    }
}

/// The paper's literal readings stay reachable, and each is worse than the default on the same
/// data: run means, literal trimming, no noise floor and state knots at once; the state's codeword
/// instead of its mean angle.
#[test]
fn method_literal_readings_are_reachable_and_worse() {
    for path in [Path::Circle, Path::BrokenLine] {
        let (default_rms, _, _) = task_error(path, &LearnConfig::default());
        let literal = LearnConfig {
            region_value: RegionValue::Mean,
            turning_points: TurningPoints::Mean,
            trim_onset: 1.0,
            hysteresis_noise: 0.0,
            generation: Generation::States,
            interpolation: Interpolation::Pchip,
            ..LearnConfig::default()
        };
        let codeword = LearnConfig {
            state_value: StateValue::Codeword,
            generation: Generation::States,
            interpolation: Interpolation::Pchip,
            ..LearnConfig::default()
        };
        let (literal_rms, literal_max, _) = task_error(path, &literal);
        let (codeword_rms, codeword_max, _) = task_error(path, &codeword);
        println!(
            "{path:?}: default RMS {:.3} mm; METHOD literal RMS {:.3} mm (max {:.3}); codeword knots RMS {:.3} mm (max {:.3})",
            default_rms * 1e3,
            literal_rms * 1e3,
            literal_max * 1e3,
            codeword_rms * 1e3,
            codeword_max * 1e3
        );
        assert!(default_rms < literal_rms && default_rms < codeword_rms);
    }
}

/// The test's forward kinematics is the robot's: config/robots/planar2.urdf through sim_plant.
#[test]
fn forward_kinematics_is_planar2s() {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../config/robots/planar2.urdf");
    let model = sim_plant::urdf::from_file(&path).unwrap();
    let mut data = sim_plant::data::Data::new(&model);
    for k in 0..50 {
        let q = [-2.0 + 0.08 * k as f64, 2.5 - 0.09 * k as f64];
        let tip = sim_plant::kinematics::tip_position(&model, &mut data, &q);
        let p = fk(q);
        assert!(
            (tip[0] - p[0]).abs() < 1e-12 && tip[1].abs() < 1e-12 && (tip[2] - p[1]).abs() < 1e-12,
            "{q:?}: {tip:?} vs {p:?}"
        );
        // And inverse kinematics inverts it.
        let back = fk(ik(p));
        assert!((back[0] - p[0]).abs() < 1e-12 && (back[1] - p[1]).abs() < 1e-12);
    }
}

//! Human-like demonstrations (tests/support/src/learn/human.rs, a seeded matrix of motions, rates
//! and noise): every case trains close to its demonstrations and the motion, with bounded
//! acceleration, and is compared with tslearn's DBA (docs/method.md, "What the tests measure").

use exoteach_learn::config::LearnConfig;
use exoteach_learn::limits::JointRange;
use exoteach_learn::train::train;
use exoteach_learn::trajectory::Trajectory;
use exoteach_test_support::learn::committed::{assert_committed, baseline_data, read_curve};
use exoteach_test_support::learn::human::*;
use exoteach_test_support::learn::measure::*;

struct Case {
    name: &'static str,
    motion: Motion,
    human: Human,
    /// Bound on the generated trajectory's peak |d2q*/dt2| over the true motion's.
    peak: f64,
}

fn cases() -> Vec<Case> {
    let (exo4, planar) = (exo4_drink(), planar2_reach());
    // White noise and wander in rad. Peak bounds: the measured ratio (see `human_like_matrix`)
    // plus 10-25 %.
    #[rustfmt::skip]
    let table = [
        // name                     motion   demos rate (Hz) white  wander seed peak bound
        ("exo4 3x 1kHz encoder",    &exo4,   3,    1000.0,   1e-4,  2e-4,  1,   2.1),
        ("exo4 10x 100Hz encoder",  &exo4,   10,   100.0,    5e-4,  1e-3,  2,   1.45),
        ("exo4 5x 50Hz imu",        &exo4,   5,    50.0,     5e-3,  3e-3,  3,   6.5),
        ("exo4 3x 200Hz imu",       &exo4,   3,    200.0,    3e-3,  3e-3,  4,   3.9),
        ("exo4 10x 1kHz imu",       &exo4,   10,   1000.0,   5e-3,  2e-3,  5,   2.45),
        ("planar 3x 200Hz encoder", &planar, 3,    200.0,    2e-4,  5e-4,  6,   2.15),
        ("planar 10x 50Hz imu",     &planar, 10,   50.0,     5e-3,  3e-3,  7,   1.85),
        ("planar 5x 1kHz encoder",  &planar, 5,    1000.0,   1e-4,  1e-4,  8,   2.6),
    ];
    table
        .into_iter()
        .map(
            |(name, motion, demos, rate, white, wander, seed, peak)| Case {
                name,
                motion: motion.clone(),
                human: Human {
                    demos,
                    rate,
                    white,
                    wander,
                    posture: 0.01,
                    seed,
                },
                peak,
            },
        )
        .collect()
}

/// A case whose demonstrations are committed with tslearn's DBA of them
/// (daemon/learn/tests/data/baseline/human_<file>_*.csv), and how far (at most, as a ratio to DBA's) the
/// generated trajectory is allowed to be from its demonstrations on DTW RMS and path distance.
struct DbaCase {
    file: &'static str,
    index: usize,
    dtw: f64,
    path: f64,
    /// Bounds on tslearn's `dtw` of `exoteach generate`'s output over DBA's (tslearn's defaults)
    /// to every whole demonstration: at generate's default rate, and at DBA's number of points.
    raw: f64,
    raw_equal: f64,
}

/// The bounds: the ratios the test prints (docs/method.md, "What the tests measure") plus 3-4 %
/// for a libm.
const DBA_CASES: [DbaCase; 2] = [
    DbaCase {
        file: "exo4_50hz_imu",
        index: 2,
        dtw: 1.08,
        path: 1.28,
        raw: 0.9,
        raw_equal: 1.03,
    },
    DbaCase {
        file: "planar_50hz_imu",
        index: 6,
        dtw: 1.26,
        path: 1.5,
        raw: 1.08,
        raw_equal: 1.24,
    },
];

/// Distances (rad) of one curve: DTW RMS and path distance to the demonstrations, the same to the
/// motion as meant ([`nominal_path`]), and its path length.
#[derive(Clone, Copy)]
struct Distances {
    dtw: f64,
    path: f64,
    dtw_motion: f64,
    path_motion: f64,
    length: f64,
}

struct Figures {
    ours: Distances,
    linear: Distances,
    dba: Option<Distances>,
    nominal_length: f64,
    /// Peak |d2q*/dt2| of the generated trajectory (rad/s^2).
    peak: f64,
    /// The mean over the demonstrations of their noise-free motion's peak |q''| (rad/s^2).
    true_peak: f64,
    /// tslearn's `dtw` to each whole demonstration, averaged.
    raw: Option<AsCommands>,
}

/// tslearn's `dtw` to each whole demonstration, averaged, of what `exoteach generate` writes and
/// of DBA with tslearn's defaults (`_dba_default.csv`).
struct AsCommands {
    /// `generate` at its default rate, and its number of samples.
    ours: (f64, usize),
    /// The trajectory at DBA's number of samples.
    equal: f64,
    /// DBA, and its number of points.
    dba: (f64, usize),
}

fn run(case: &Case, dba: Option<&str>, dba_default: Option<&str>) -> Figures {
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
    let skill = match train(
        &demos,
        &LearnConfig::default(),
        Some(&limits),
        1,
        &mut |_| {},
    ) {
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
    let pts: Vec<Vec<Vec<f64>>> = demos.iter().map(|d| decimate(&points(d), 400)).collect();
    let nominal = vec![nominal_path(&case.motion, 100)];
    let raw = dba_default.map(|file| {
        // What `exoteach generate` writes by default, against every sample of every demonstration.
        let rate = skill.sample_rate().unwrap();
        let n = case.motion.joints.len();
        let (mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n]);
        let generated: Vec<Vec<f64>> = traj
            .sample_times(rate)
            .into_iter()
            .map(|t| {
                let mut q = vec![0.0; n];
                traj.evaluate(t, &mut q, &mut dq, &mut ddq);
                q
            })
            .collect();
        let whole: Vec<Vec<Vec<f64>>> = demos.iter().map(points).collect();
        let mean = |c: &[Vec<f64>]| {
            whole.iter().map(|d| dtw_root_sum(c, d)).sum::<f64>() / whole.len() as f64
        };
        let dba = read_curve(file, demos[0].joints());
        AsCommands {
            ours: (mean(&generated), generated.len()),
            equal: mean(&sample(&traj, dba.len() - 1)),
            dba: (mean(&dba), dba.len()),
        }
    });
    let distances = |c: &[Vec<f64>]| Distances {
        dtw: dtw_distance(c, &pts),
        path: path_distance_to(c, &pts),
        dtw_motion: dtw_distance(c, &nominal),
        path_motion: path_distance_to(c, &nominal),
        length: path_length(c),
    };
    let f = Figures {
        ours: distances(&ours),
        linear: distances(&linear),
        dba: dba.map(|file| distances(&read_curve(file, demos[0].joints()))),
        nominal_length: path_length(&nominal[0]),
        peak: peak_acceleration(&traj, 20_000),
        true_peak: (0..case.human.demos)
            .map(|r| true_peak_acceleration(&case.motion, &case.human, r))
            .sum::<f64>()
            / case.human.demos as f64,
        raw,
    };
    let knots: Vec<usize> = skill.joint.iter().map(|j| j.knots.len()).collect();
    println!(
        "{} (knots {knots:?}; nominal path length {:.3} rad; peak |ddq*| {:.1} rad/s^2, true {:.1}, ratio {:.2}):",
        case.name,
        f.nominal_length,
        f.peak,
        f.true_peak,
        f.peak / f.true_peak
    );
    if let Some(AsCommands {
        ours: (ours, n),
        equal,
        dba: (dba, m),
    }) = f.raw
    {
        println!(
            "  as the commands give them, tslearn's dtw to the demonstrations: generate {ours:.4} ({n} samples, {:.2}x), at DBA's {m} samples {equal:.4} ({:.2}x), DBA (defaults) {dba:.4}",
            ours / dba,
            equal / dba
        );
    }
    for (label, d) in [
        ("ours", Some(f.ours)),
        ("linear", Some(f.linear)),
        ("DBA", f.dba),
    ] {
        if let Some(d) = d {
            println!(
                "  {label:<7} to the demonstrations: DTW RMS {:7.3} path {:7.3} mrad; to the motion: DTW RMS {:7.3} path {:7.3} mrad; length {:.3} rad",
                d.dtw * 1e3,
                d.path * 1e3,
                d.dtw_motion * 1e3,
                d.path_motion * 1e3,
                d.length
            );
        }
    }
    f
}

#[test]
fn committed_human_demonstrations_are_the_generated_ones() {
    let cases = cases();
    for DbaCase { file, index, .. } in DBA_CASES {
        for d in demos(&cases[index].motion, &cases[index].human) {
            assert_committed(
                &baseline_data(&format!("human_{file}_{}.csv", d.source())),
                &d,
            );
        }
    }
}

#[test]
fn human_like_matrix() {
    let cases = cases();
    for (index, case) in cases.iter().enumerate() {
        let bounds = DBA_CASES.iter().find(|c| c.index == index);
        let dba = bounds.map(|c| format!("human_{}_dba.csv", c.file));
        let dba_default = bounds.map(|c| format!("human_{}_dba_default.csv", c.file));
        let f = run(case, dba.as_deref(), dba_default.as_deref());
        let (ours, linear) = (f.ours, f.linear);
        // The daemon plays d2q*/dt2 through the inverse dynamics: its peak is a torque peak.
        // Within the case's bound of the true motion's (the noise-free motion of each
        // demonstration, its peak |q''| averaged over them). Measured with the default PCHIP and
        // the noise cap on the bins: 1.23-5.68x (without the cap: 1.23-9.71x); with
        // `interpolation = "clamped_spline"` 0.78-2.28x.
        assert!(
            f.peak <= case.peak * f.true_peak,
            "{}: peak |ddq*| {} rad/s^2, true motion {} ({:.2}x, bound {}x)",
            case.name,
            f.peak,
            f.true_peak,
            f.peak / f.true_peak,
            case.peak
        );
        // X: the generated trajectory is within 25 mrad DTW RMS of the demonstrations (their
        // own spread: 10 mrad per joint and via-point, plus the noise; measured 7.8-19.7 mrad).
        assert!(ours.dtw < 0.025, "{}: DTW RMS {}", case.name, ours.dtw);
        // At least as close as the linear time-normalised mean over the learner's trims (2 %
        // slack: on the cases with the least timing variation the two are within 2 %; measured
        // 0.15-1.017x the linear mean's distance).
        assert!(
            ours.dtw <= 1.02 * linear.dtw,
            "{}: DTW RMS {} vs linear {}",
            case.name,
            ours.dtw,
            linear.dtw
        );
        // Its path is as long as the motion's (within 5 %; measured within 1 %): no detour, no
        // noise left in it.
        assert!(
            (ours.length / f.nominal_length - 1.0).abs() < 0.05,
            "{}: path length {} vs the motion's {}",
            case.name,
            ours.length,
            f.nominal_length
        );
        let (Some(dba), Some(bound), Some(raw)) = (f.dba, bounds, f.raw.as_ref()) else {
            continue;
        };
        // As a user comparing `exoteach generate` with tslearn's DBA would measure it; the sum
        // favours the curve with fewer points, so also at DBA's number of points.
        let raw_dba = raw.dba.0;
        assert!(
            raw.ours.0 <= bound.raw * raw_dba && raw.equal <= bound.raw_equal * raw_dba,
            "{}: tslearn dtw {} ({} samples), {} at DBA's {} samples, vs DBA {raw_dba} (bounds {}x, {}x)",
            case.name,
            raw.ours.0,
            raw.ours.1,
            raw.equal,
            raw.dba.1,
            bound.raw,
            bound.raw_equal
        );
        // DBA (tslearn) is closer to these demonstrations: its barycenter visits each
        // demonstration's own postures (its path is over 10 % longer than ours: measured +21 % and
        // +24 %), which a single trackable path cannot. Bounded so that it does not grow.
        assert!(
            ours.dtw <= bound.dtw * dba.dtw && ours.path <= bound.path * dba.path,
            "{}: DTW RMS {} path {} vs DBA {} {}",
            case.name,
            ours.dtw,
            ours.path,
            dba.dtw,
            dba.path
        );
        assert!(
            dba.length > 1.1 * ours.length,
            "{}: DBA length {}",
            case.name,
            dba.length
        );
        // To the motion the person meant, the generated path is closer than DBA's (measured DTW
        // RMS 8.5 vs 17.0 and 3.4 vs 6.1 mrad; path distance 6.3 vs 7.2 and 1.6 vs 2.8 mrad).
        assert!(
            ours.dtw_motion <= 0.8 * dba.dtw_motion && ours.path_motion <= 0.95 * dba.path_motion,
            "{}: to the motion DTW RMS {} path {} vs DBA {} {}",
            case.name,
            ours.dtw_motion,
            ours.path_motion,
            dba.dtw_motion,
            dba.path_motion
        );
    }
}

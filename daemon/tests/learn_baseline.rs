//! Baselines: on time-warped demonstrations (the two-link arm's circle and broken line, 5
//! demonstrations each, different speeds, warps, pauses, rests, 0.2 mrad noise, 200 Hz), the
//! generated path is closer to the demonstrations than a linear time-normalised mean, and at least
//! as close as DTW barycenter averaging (tslearn's `dtw_barycenter_averaging`, the reference).
//!
//! Distance (the same for every method, each method's curve given as 401 points, 400 for DBA):
//! the RMS joint-space error after DTW alignment with each demonstration (squared Euclidean local
//! cost, averaged along the optimal alignment path), as an RMS over the demonstrations; and the
//! timing-free symmetric path distance (the root of the mean of the two directed mean squared
//! closest-point distances between the polylines). Both are asserted: the generated path is at
//! most three quarters of DBA's DTW RMS and half its path distance (measured DTW RMS 1.77 vs 9.66
//! mrad on the circle, 1.70 vs 2.75 on the broken line; path distance 0.20 vs 1.92 and 0.18 vs
//! 0.51 mrad).
//!
//! Data: `daemon/tests/data/baseline/<path>_demo<r>.csv` are these demonstrations (the test checks
//! the committed files are exactly what this code generates; `EXOTEACH_WRITE_BASELINE=1 cargo test
//! -p exoteach --test learn_baseline` rewrites them). `<path>_dba.csv` is tslearn's DBA of them,
//! written by `python3 tests/python/dba_baseline.py` (needs `pip install tslearn`); CI needs no
//! Python.

mod learn_support;

use std::path::PathBuf;

use exoteach::learn::config::LearnConfig;
use exoteach::learn::demo::Demo;
use exoteach::learn::train::train;
use exoteach::learn::trajectory::Trajectory;
use learn_support::*;

const RATE: f64 = 200.0;

fn timings() -> [Timing; 5] {
    [
        Timing {
            motion: 2.0,
            rest: (0.3, 0.5),
            warp: 0.0,
            pause: None,
        },
        Timing {
            motion: 2.8,
            rest: (0.1, 0.2),
            warp: 0.6,
            pause: None,
        },
        Timing {
            motion: 3.2,
            rest: (0.5, 0.1),
            warp: -0.4,
            pause: Some((0.4, 0.6)),
        },
        Timing {
            motion: 2.3,
            rest: (0.2, 0.4),
            warp: 0.7,
            pause: None,
        },
        Timing {
            motion: 2.9,
            rest: (0.4, 0.3),
            warp: -0.7,
            pause: Some((0.7, 0.4)),
        },
    ]
}

fn name(path: Path) -> &'static str {
    match path {
        Path::Circle => "circle",
        Path::BrokenLine => "broken_line",
    }
}

fn data(file: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/baseline")
        .join(file)
}

fn demos(path: Path) -> Vec<Demo> {
    timings()
        .iter()
        .enumerate()
        .map(|(r, &t)| {
            let file = format!("{}_demo{r}.csv", name(path));
            demo(path, t, RATE, 2e-4, 100 + r as u64, &file)
        })
        .collect()
}

#[test]
fn committed_demonstrations_are_the_generated_ones() {
    for path in [Path::Circle, Path::BrokenLine] {
        for d in demos(path) {
            let file = data(d.source());
            if std::env::var_os("EXOTEACH_WRITE_BASELINE").is_some() {
                std::fs::write(&file, d.to_csv()).unwrap();
            }
            // Numerically equal (to 1e-12 rad, so a libm that rounds sin or atan2 differently in the
            // last bit does not matter): the DBA result was computed on these demonstrations.
            let committed = Demo::read_csv(&file).unwrap();
            assert_eq!(committed.t(), d.t());
            for i in 0..2 {
                let worst = committed
                    .q(i)
                    .iter()
                    .zip(d.q(i))
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                assert!(
                    worst < 1e-12,
                    "{} is stale ({worst}): regenerate (see the module docs)",
                    file.display()
                );
            }
        }
    }
}

/// Reads a committed `k,shoulder,elbow` curve.
fn read_curve(file: &str) -> Vec<[f64; 2]> {
    let text = std::fs::read_to_string(data(file)).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("k,shoulder,elbow"));
    lines
        .map(|l| {
            let f: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            [f[1], f[2]]
        })
        .collect()
}

/// The linear time-normalised mean of the demonstrations, trimmed like the learner trims them (so
/// that different rests do not count against it), at `n + 1` normalised times.
fn linear_mean(demos: &[Demo], kept: &[[usize; 2]], n: usize) -> Vec<[f64; 2]> {
    (0..=n)
        .map(|k| {
            let u = k as f64 / n as f64;
            let mut sum = [0.0; 2];
            for (d, r) in demos.iter().zip(kept) {
                let (t0, t1) = (d.t()[r[0]], d.t()[r[1]]);
                let t = t0 + u * (t1 - t0);
                let l =
                    (d.t()[r[0]..=r[1]].partition_point(|&x| x <= t) + r[0]).clamp(r[0] + 1, r[1]);
                let h = (t - d.t()[l - 1]) / (d.t()[l] - d.t()[l - 1]);
                for (i, s) in sum.iter_mut().enumerate() {
                    *s += d.q(i)[l - 1] + h * (d.q(i)[l] - d.q(i)[l - 1]);
                }
            }
            sum.map(|s| s / demos.len() as f64)
        })
        .collect()
}

/// RMS over the demonstrations of the symmetric path distance.
fn path_distance(curve: &[[f64; 2]], demos: &[Vec<[f64; 2]>]) -> f64 {
    let s: f64 = demos
        .iter()
        .map(|d| symmetric_path_distance(curve, d).powi(2))
        .sum();
    (s / demos.len() as f64).sqrt()
}

/// RMS over the demonstrations of the RMS error along the optimal DTW alignment (squared Euclidean
/// local cost, averaged over the alignment path).
fn dtw_distance(curve: &[[f64; 2]], demos: &[Vec<[f64; 2]>]) -> f64 {
    let s: f64 = demos.iter().map(|d| dtw_mean_square(curve, d)).sum();
    (s / demos.len() as f64).sqrt()
}

fn dtw_mean_square(x: &[[f64; 2]], y: &[[f64; 2]]) -> f64 {
    let (n, m) = (x.len(), y.len());
    let cost = |i: usize, j: usize| (x[i][0] - y[j][0]).powi(2) + (x[i][1] - y[j][1]).powi(2);
    // (accumulated cost, path length)
    let mut acc = vec![(f64::INFINITY, 0usize); n * m];
    for i in 0..n {
        for j in 0..m {
            let c = cost(i, j);
            let best = if i == 0 && j == 0 {
                (0.0, 0)
            } else {
                let mut b = (f64::INFINITY, 0);
                for (pi, pj) in [
                    (i.wrapping_sub(1), j),
                    (i, j.wrapping_sub(1)),
                    (i.wrapping_sub(1), j.wrapping_sub(1)),
                ] {
                    if pi < n && pj < m && acc[pi * m + pj].0 < b.0 {
                        b = acc[pi * m + pj];
                    }
                }
                b
            };
            acc[i * m + j] = (best.0 + c, best.1 + 1);
        }
    }
    let (total, len) = acc[n * m - 1];
    total / len as f64
}

#[test]
fn generated_path_beats_the_linear_mean_and_matches_dba() {
    for path in [Path::Circle, Path::BrokenLine] {
        let demos = demos(path);
        let skill = train(&demos, &LearnConfig::default(), None, &mut |_| {}).unwrap();
        let ours = sample(&Trajectory::from_skill(&skill, None).unwrap(), 400);
        let kept: Vec<[usize; 2]> = skill.demos.iter().map(|r| r.trimmed).collect();
        let linear = linear_mean(&demos, &kept, 400);
        let dba = read_curve(&format!("{}_dba.csv", name(path)));
        let demo_points: Vec<Vec<[f64; 2]>> = demos.iter().map(points).collect();
        let task = |c: &[[f64; 2]]| c.iter().map(|&q| fk(q)).collect::<Vec<_>>();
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
                path_distance(c, &demo_points),
                dtw_distance(c, &demo_points),
                path_distance(&task(c), &demo_tips),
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

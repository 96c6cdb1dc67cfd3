//! The curves the learner's tests compare (a trajectory sampled, a demonstration's points, the
//! linear time-normalised mean) and the distances they compare them with. A point is anything
//! that reads as a slice of coordinates (`[f64; 2]` in task space, `Vec<f64>` in joint space).

use exoteach_learn::demo::Demo;
use exoteach_learn::trajectory::Trajectory;

/// `f(q, ddq)` of a trajectory at `k + 1` evenly spaced times.
pub fn evaluate_at<T>(
    traj: &Trajectory,
    k: usize,
    mut f: impl FnMut(&[f64], &[f64]) -> T,
) -> Vec<T> {
    let n = traj.n_joints();
    let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    (0..=k)
        .map(|l| {
            traj.evaluate(
                traj.duration() * l as f64 / k as f64,
                &mut q,
                &mut dq,
                &mut ddq,
            );
            f(&q, &ddq)
        })
        .collect()
}

/// A trajectory's joint-space points at `k + 1` evenly spaced times.
pub fn sample(traj: &Trajectory, k: usize) -> Vec<Vec<f64>> {
    evaluate_at(traj, k, |q, _| q.to_vec())
}

/// The joint-space points of a demonstration, every sample.
pub fn points(demo: &Demo) -> Vec<Vec<f64>> {
    let n = demo.joints().len();
    (0..demo.len())
        .map(|l| (0..n).map(|i| demo.q(i)[l]).collect())
        .collect()
}

/// Decimates a long polyline to about `n` points (for the quadratic distance loops): every
/// `len / n`-th point, and the last (once, also when the step lands on it).
pub fn decimate<P: Clone>(x: &[P], n: usize) -> Vec<P> {
    let step = (x.len() / n).max(1);
    let mut out: Vec<P> = x.iter().step_by(step).cloned().collect();
    if let Some(last) = x.last()
        && !(x.len() - 1).is_multiple_of(step)
    {
        out.push(last.clone());
    }
    out
}

/// The linear time-normalised mean of the demonstrations over their kept (trimmed) ranges
/// `[first, last]`, at `k + 1` normalised times.
pub fn linear_mean(demos: &[Demo], kept: &[[usize; 2]], k: usize) -> Vec<Vec<f64>> {
    let n = demos[0].joints().len();
    (0..=k)
        .map(|s| {
            let u = s as f64 / k as f64;
            let mut sum = vec![0.0; n];
            for (d, r) in demos.iter().zip(kept) {
                let (t0, t1) = (d.t()[r[0]], d.t()[r[1]]);
                let t = t0 + u * (t1 - t0);
                let l =
                    (d.t()[r[0]..=r[1]].partition_point(|&x| x <= t) + r[0]).clamp(r[0] + 1, r[1]);
                let h = (t - d.t()[l - 1]) / (d.t()[l] - d.t()[l - 1]);
                for (i, v) in sum.iter_mut().enumerate() {
                    *v += d.q(i)[l - 1] + h * (d.q(i)[l] - d.q(i)[l - 1]);
                }
            }
            sum.iter().map(|v| v / demos.len() as f64).collect()
        })
        .collect()
}

/// The length of a polyline.
pub fn path_length<P: AsRef<[f64]>>(curve: &[P]) -> f64 {
    curve
        .windows(2)
        .map(|w| {
            w[0].as_ref()
                .iter()
                .zip(w[1].as_ref())
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt()
        })
        .sum()
}

/// Squared distance from `p` to the segment `[a, b]`.
fn segment_distance2(p: &[f64], a: &[f64], b: &[f64]) -> f64 {
    let (mut ab, mut ap) = (0.0, 0.0);
    for i in 0..p.len() {
        ab += (b[i] - a[i]) * (b[i] - a[i]);
        ap += (p[i] - a[i]) * (b[i] - a[i]);
    }
    let h = if ab > 0.0 {
        (ap / ab).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (0..p.len())
        .map(|i| (a[i] + h * (b[i] - a[i]) - p[i]).powi(2))
        .sum()
}

/// Squared distance from `p` to the polyline `line`.
pub fn distance2_to<P: AsRef<[f64]>>(p: &P, line: &[P]) -> f64 {
    line.windows(2)
        .map(|w| segment_distance2(p.as_ref(), w[0].as_ref(), w[1].as_ref()))
        .fold(f64::INFINITY, f64::min)
}

/// RMS and maximum distance from the points `x` to the polyline `line`.
pub fn path_error<P: AsRef<[f64]>>(x: &[P], line: &[P]) -> (f64, f64) {
    let d: Vec<f64> = x.iter().map(|p| distance2_to(p, line)).collect();
    let rms = (d.iter().sum::<f64>() / d.len() as f64).sqrt();
    (rms, d.iter().fold(0.0f64, |m, &v| m.max(v)).sqrt())
}

/// The symmetric path distance: the root of the mean of the two directed mean squared
/// closest-point distances between polylines `x` and `y`. Timing-free: it compares paths, not
/// time courses.
pub fn symmetric_path_distance<P: AsRef<[f64]>>(x: &[P], y: &[P]) -> f64 {
    let directed =
        |a: &[P], b: &[P]| a.iter().map(|p| distance2_to(p, b)).sum::<f64>() / a.len() as f64;
    (0.5 * (directed(x, y) + directed(y, x))).sqrt()
}

/// RMS over the demonstrations of the symmetric path distance.
pub fn path_distance_to<P: AsRef<[f64]>>(curve: &[P], demos: &[Vec<P>]) -> f64 {
    let s: f64 = demos
        .iter()
        .map(|d| symmetric_path_distance(curve, d).powi(2))
        .sum();
    (s / demos.len() as f64).sqrt()
}

/// The optimal DTW alignment of `x` and `y` under the squared Euclidean local cost: its summed
/// cost and its length (steps).
fn dtw_alignment<P: AsRef<[f64]>>(x: &[P], y: &[P]) -> (f64, usize) {
    let (n, m) = (x.len(), y.len());
    let cost = |i: usize, j: usize| {
        x[i].as_ref()
            .iter()
            .zip(y[j].as_ref())
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
    };
    let mut prev = vec![(f64::INFINITY, 0usize); m];
    let mut row = vec![(f64::INFINITY, 0usize); m];
    for i in 0..n {
        for j in 0..m {
            let c = cost(i, j);
            let best = if i == 0 && j == 0 {
                (0.0, 0)
            } else {
                let mut b = (f64::INFINITY, 0);
                if i > 0 && prev[j].0 < b.0 {
                    b = prev[j];
                }
                if j > 0 && row[j - 1].0 < b.0 {
                    b = row[j - 1];
                }
                if i > 0 && j > 0 && prev[j - 1].0 < b.0 {
                    b = prev[j - 1];
                }
                b
            };
            row[j] = (best.0 + c, best.1 + 1);
        }
        std::mem::swap(&mut prev, &mut row);
    }
    prev[m - 1]
}

/// Mean squared error along the optimal DTW alignment of `x` and `y` (squared Euclidean local
/// cost, averaged over the alignment path).
pub fn dtw_mean_square<P: AsRef<[f64]>>(x: &[P], y: &[P]) -> f64 {
    let (total, len) = dtw_alignment(x, y);
    total / len as f64
}

/// tslearn's `dtw(x, y)`: the root of the summed squared error along the optimal alignment (not
/// divided by its length, so it grows with the number of samples).
pub fn dtw_root_sum<P: AsRef<[f64]>>(x: &[P], y: &[P]) -> f64 {
    dtw_alignment(x, y).0.sqrt()
}

/// RMS over the demonstrations of the RMS error along the optimal DTW alignment.
pub fn dtw_distance<P: AsRef<[f64]>>(curve: &[P], demos: &[Vec<P>]) -> f64 {
    let s: f64 = demos.iter().map(|d| dtw_mean_square(curve, d)).sum();
    (s / demos.len() as f64).sqrt()
}

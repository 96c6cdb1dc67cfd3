//! Properties of the learner's building blocks over random inputs.

use exoteach_learn::codebook::{Samples, lloyd};
use exoteach_learn::demo::Demo;
use exoteach_learn::interp::{Interpolation, hermite, pchip_slopes};
use exoteach_learn::trajectory::Trajectory;
use proptest::prelude::*;

fn knots() -> impl Strategy<Value = (Vec<f64>, Vec<f64>)> {
    prop::collection::vec((0.001f64..1.0, -3.0f64..3.0), 2..30).prop_map(|steps| {
        let mut x = vec![0.0];
        let mut y = vec![steps[0].1];
        for (dx, v) in &steps[1..] {
            x.push(x[x.len() - 1] + dx);
            y.push(*v);
        }
        (x, y)
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// CSV text round-trips every finite f64 exactly.
    #[test]
    fn csv_round_trip_is_exact(values in prop::collection::vec(prop::num::f64::NORMAL | prop::num::f64::SUBNORMAL | prop::num::f64::ZERO, 10..40)) {
        let n = values.len() / 2;
        let t: Vec<f64> = (0..n).map(|l| l as f64 * 0.001 + 1e-9).collect();
        let q = vec![values[..n].to_vec(), values[n..2 * n].to_vec()];
        let demo = Demo::new("p", vec!["a".into(), "b".into()], t, q).unwrap();
        let back = Demo::parse_csv(&demo.to_csv(), "p").unwrap();
        prop_assert_eq!(back.t(), demo.t());
        prop_assert_eq!(back.q(0), demo.q(0));
        prop_assert_eq!(back.q(1), demo.q(1));
        prop_assert_eq!(back.sha256(), demo.sha256());
        // The hash is SHA-256 of the canonical text.
        use sha2::Digest;
        let direct: String = sha2::Sha256::digest(demo.to_csv().as_bytes()).iter().map(|b| format!("{b:02x}")).collect();
        prop_assert_eq!(demo.sha256(), direct);
    }

    /// PCHIP never leaves the range of a segment's two knots, and is monotone on monotone data.
    #[test]
    fn pchip_has_no_overshoot((x, y) in knots()) {
        let seg = hermite(&x, &y, &pchip_slopes(&x, &y));
        for (k, c) in seg.iter().enumerate() {
            let (lo, hi) = (y[k].min(y[k + 1]), y[k].max(y[k + 1]));
            let h = x[k + 1] - x[k];
            let mut previous = c[0];
            for l in 0..=40 {
                let d = h * l as f64 / 40.0;
                let v = ((c[3] * d + c[2]) * d + c[1]) * d + c[0];
                let tol = 1e-9 * (1.0 + hi.abs().max(lo.abs()));
                prop_assert!(v >= lo - tol && v <= hi + tol, "segment {} at {}: {} not in [{}, {}]", k, d, v, lo, hi);
                // Monotone between the knots, in the knots' direction.
                prop_assert!((v - previous) * (y[k + 1] - y[k]) >= -tol);
                previous = v;
            }
        }
    }

    /// Lloyd: codewords increasing, not worse than its quantile start (one codeword per quantile is
    /// an upper bound after the first centroid step), and a codebook never larger than the distinct
    /// values.
    #[test]
    fn lloyd_is_sane(x in prop::collection::vec(-2.0f64..2.0, 5..400), n in 1usize..12) {
        let samples = Samples::new(x.clone());
        match lloyd(&samples, n, 1e-9, 500) {
            Ok((cb, report)) => {
                prop_assert!(cb.codewords().windows(2).all(|w| w[0] < w[1]));
                // Direct distortion of the returned codebook.
                let d: f64 = x.iter().map(|&v| (v - cb.codewords()[cb.nearest(v)]).powi(2)).sum::<f64>() / x.len() as f64;
                prop_assert!((d - report.distortion).abs() <= 1e-9 * (1.0 + d));
                // Never worse than a single codeword at the mean.
                let mean = x.iter().sum::<f64>() / x.len() as f64;
                let one: f64 = x.iter().map(|&v| (v - mean).powi(2)).sum::<f64>() / x.len() as f64;
                prop_assert!(report.distortion <= one + 1e-12);
            }
            Err(_) => prop_assert!(n > samples.distinct()),
        }
    }

    /// Evaluation is finite and inside the knots' range for any time, finite or not.
    #[test]
    fn evaluation_is_total((x, y) in knots(), t in prop::num::f64::ANY) {
        let last = x[x.len() - 1];
        let k: Vec<[f64; 2]> = x.iter().zip(&y).map(|(&u, &v)| [u / last, v]).collect();
        let traj = Trajectory::from_knots(&[k], Interpolation::Pchip, 1.7, &[]).unwrap();
        let (mut q, mut dq, mut ddq) = ([0.0], [0.0], [0.0]);
        traj.evaluate(t, &mut q, &mut dq, &mut ddq);
        let (lo, hi) = y.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        prop_assert!(q[0].is_finite() && dq[0].is_finite() && ddq[0].is_finite());
        prop_assert!(q[0] >= lo - 1e-9 && q[0] <= hi + 1e-9);
    }
}

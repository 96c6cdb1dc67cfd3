//! Shared helpers of the sim-plant tests.
#![allow(dead_code)]

use std::path::PathBuf;

use sim_plant::model::Model;

/// The path of a file in tests/data.
pub fn data_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("data")
        .join(name)
}

/// Loads a robot from tests/data.
pub fn robot(name: &str) -> Model {
    let path = data_path(name);
    Model::from_urdf_file(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// Max absolute difference of two slices.
pub fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// A deterministic pseudo-random generator (SplitMix64) for test inputs.
pub struct Rng(pub u64);

impl Rng {
    /// A uniform number in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        lo + (hi - lo) * ((z >> 11) as f64 / (1u64 << 53) as f64)
    }

    /// A vector of n uniform numbers in [lo, hi).
    pub fn vector(&mut self, n: usize, lo: f64, hi: f64) -> Vec<f64> {
        (0..n).map(|_| self.uniform(lo, hi)).collect()
    }
}

/// The golden simulation's torque: `2 sin(2 pi (0.5 + 0.3 k) t + 0.7 k) / (1 + k)`.
pub fn golden_torque(k: usize, t: f64) -> f64 {
    let k = k as f64;
    2.0 * (2.0 * std::f64::consts::PI * (0.5 + 0.3 * k) * t + 0.7 * k).sin() / (1.0 + k)
}

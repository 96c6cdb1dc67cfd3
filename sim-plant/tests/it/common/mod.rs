//! Shared helpers of the sim-plant tests.

#[allow(unsafe_code)]
pub mod process;

use std::path::PathBuf;

use sim_plant::model::Model;
use sim_plant::rng::SplitMix64;

pub use exoteach_test_support::TempDir;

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
    sim_plant::urdf::from_file(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// Max absolute difference of two slices.
pub fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// A deterministic pseudo-random generator for test inputs (the crate's SplitMix64).
pub struct Rng(SplitMix64);

impl Rng {
    /// A generator started from `seed`.
    pub fn new(seed: u64) -> Self {
        Rng(SplitMix64::new(seed))
    }

    /// A vector of n uniform numbers in [lo, hi).
    pub fn vector(&mut self, n: usize, lo: f64, hi: f64) -> Vec<f64> {
        (0..n).map(|_| self.0.uniform(lo, hi)).collect()
    }
}

/// The golden simulation's torque: `2 sin(2 pi (0.5 + 0.3 k) t + 0.7 k) / (1 + k)`.
pub fn golden_torque(k: usize, t: f64) -> f64 {
    let k = k as f64;
    2.0 * (2.0 * std::f64::consts::PI * (0.5 + 0.3 * k) * t + 0.7 * k).sin() / (1.0 + k)
}

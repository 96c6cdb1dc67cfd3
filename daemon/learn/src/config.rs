//! `LearnConfig`: every setting of the learner, the `[learn]` table of the daemon's configuration
//! file (unknown keys are refused). docs/method.md says what each does; docs/decisions.md why a
//! default departs from the paper's literal reading (which stays reachable).

use serde::{Deserialize, Serialize};

use super::caps::MAX_SYMBOLS;
use super::interp::Interpolation;

/// Which angle a state contributes as its knot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StateValue {
    /// The posterior-weighted mean of the key-point angles.
    Mean,
    /// The codeword of the state's most likely symbol (the paper's literal "decoded from the codebook").
    Codeword,
}

/// The point a region contributes (its key-point angle and time), away from turning points.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RegionValue {
    /// The run mean of its samples at their mean time (the literal reading).
    Mean,
    /// Where the signal entered the region: the hysteresis threshold, interpolated between the
    /// two samples that straddle it (the same angle in every demonstration of the path).
    Entry,
}

/// What a region that contains a turning point (entered and left from the same side) contributes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TurningPoints {
    /// The run mean and mean time, like every other region (the literal reading).
    Mean,
    /// The extremum of a least-squares parabola through the region's samples (its value and time).
    Extremum,
}

/// How the knots are generated from the trained models.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Generation {
    /// Each state's auxiliary output (tau_j, mu_j) per joint (`knots::state_knots`).
    States,
    /// The states as landmarks of one time warp per demonstration shared by all joints, and bin
    /// averages of the warped demonstrations as knots (`register`).
    Registered,
}

/// Settings of the learner. Every field has a default; unknown fields are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LearnConfig {
    /// Trimming: a joint has left its rest when it is more than this fraction of its demonstrated
    /// range away from the rest posture (default 0.02).
    pub trim_fraction: f64,
    /// Trimming keeps back to the last sample within this fraction of that threshold of the rest
    /// posture (default 0.1; 1 is the literal rule, which cuts the start of every excursion off).
    pub trim_onset: f64,
    /// A joint whose pooled range after a 50 ms moving mean is at most this (rad, default 1e-3)
    /// never moves: it gets one codeword and a constant trajectory, whatever `codebook_size` says.
    pub static_range: f64,
    /// A joint also never moves when its range, after a 50 ms moving mean, is at most this many
    /// times its estimated white noise (default 8).
    pub static_noise: f64,
    /// Trimming: a joint has left its rest only when it is also more than this many times its
    /// estimated white noise away from the rest posture (default 6).
    pub trim_noise: f64,
    /// Codebook size for every joint (default none: the RMS-fraction rule).
    pub codebook_size: Option<usize>,
    /// The rule: the smallest size whose RMS quantisation error is at most this fraction of the
    /// joint's range (default 0.005).
    pub codebook_rms_fraction: f64,
    /// The rule never goes beyond this size (default 64).
    pub codebook_max_size: usize,
    /// Lloyd: stop when the relative decrease of the mean squared distortion is below this
    /// (default 1e-9).
    pub lloyd_tolerance: f64,
    /// Lloyd: at most this many iterations (default 500).
    pub lloyd_max_iterations: usize,
    /// Hysteresis: keep the current symbol until another codeword is closer by more than this
    /// fraction of the gap between the two codewords (default 0.25).
    pub hysteresis: f64,
    /// Hysteresis floor: the signal must also be this many times the joint's estimated noise past
    /// the midpoint between two codewords to switch (default 4; 0: the fraction alone).
    pub hysteresis_noise: f64,
    /// Left-right band: transitions from state j to j..=j+band (default 2).
    pub band: usize,
    /// Baum-Welch: at most this many iterations (default 100).
    pub hmm_max_iterations: usize,
    /// Baum-Welch: stop when the relative change of the total log-likelihood is below this
    /// (default 1e-6).
    pub hmm_tolerance: f64,
    /// Baum-Welch: floor of the emission probabilities (default 1e-4).
    pub hmm_b_floor: f64,
    /// A state whose expected number of visits per demonstration is below this (default 0.05)
    /// gives no knot.
    pub min_occupancy: f64,
    /// Knot value of a state (default `mean`; `codeword` is the paper's literal reading).
    pub state_value: StateValue,
    /// Key-point of an ordinary region (default `entry`; `mean` is the run mean).
    pub region_value: RegionValue,
    /// Key-point of a region around a turning point (default `extremum`; `mean`).
    pub turning_points: TurningPoints,
    /// Interpolation between knots (default `pchip`, never overshooting between knots; with
    /// IMU-grade sensors `clamped_spline` gives lower acceleration peaks, docs/decisions.md).
    pub interpolation: Interpolation,
    /// How knots are generated (default `registered`; `states` is the states' own knots).
    pub generation: Generation,
    /// Registered generation: a joint that moves a range R under estimated white noise sigma
    /// gets at most sqrt(noise_bins R / sigma) bins (default 5; 0 turns the cap off).
    pub noise_bins: f64,
}

impl Default for LearnConfig {
    fn default() -> Self {
        LearnConfig {
            trim_fraction: 0.02,
            trim_onset: 0.1,
            static_range: 1e-3,
            static_noise: 8.0,
            trim_noise: 6.0,
            codebook_size: None,
            codebook_rms_fraction: 0.005,
            codebook_max_size: 64,
            lloyd_tolerance: 1e-9,
            lloyd_max_iterations: 500,
            hysteresis: 0.25,
            hysteresis_noise: 4.0,
            band: 2,
            hmm_max_iterations: 100,
            hmm_tolerance: 1e-6,
            hmm_b_floor: 1e-4,
            min_occupancy: 0.05,
            state_value: StateValue::Mean,
            region_value: RegionValue::Entry,
            turning_points: TurningPoints::Extremum,
            interpolation: Interpolation::Pchip,
            generation: Generation::Registered,
            noise_bins: 5.0,
        }
    }
}

/// A setting outside its allowed range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("learn.{field}: {rule}")]
pub struct ConfigError {
    /// The offending field.
    pub field: &'static str,
    /// The rule it breaks.
    pub rule: &'static str,
}

impl LearnConfig {
    /// Checks every field's range; the error names the field and the rule.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let check = |ok: bool, field: &'static str, rule: &'static str| {
            if ok {
                Ok(())
            } else {
                Err(ConfigError { field, rule })
            }
        };
        let unit = |x: f64| x.is_finite() && x > 0.0 && x < 1.0;
        check(
            unit(self.trim_fraction),
            "trim_fraction",
            "must be in (0, 1)",
        )?;
        check(
            self.static_range.is_finite() && self.static_range >= 0.0,
            "static_range",
            "must be finite and >= 0",
        )?;
        check(
            self.static_noise.is_finite() && self.static_noise >= 0.0,
            "static_noise",
            "must be finite and >= 0",
        )?;
        check(
            self.trim_noise.is_finite() && self.trim_noise >= 0.0,
            "trim_noise",
            "must be finite and >= 0",
        )?;
        check(
            self.codebook_size
                .is_none_or(|n| (1..=MAX_SYMBOLS).contains(&n)),
            "codebook_size",
            "must be from 1 to 1024 (caps::MAX_SYMBOLS)",
        )?;
        check(
            unit(self.codebook_rms_fraction),
            "codebook_rms_fraction",
            "must be in (0, 1)",
        )?;
        check(
            (1..=MAX_SYMBOLS).contains(&self.codebook_max_size),
            "codebook_max_size",
            "must be from 1 to 1024 (caps::MAX_SYMBOLS)",
        )?;
        check(
            self.lloyd_tolerance.is_finite() && self.lloyd_tolerance >= 0.0,
            "lloyd_tolerance",
            "must be finite and >= 0",
        )?;
        check(
            self.lloyd_max_iterations >= 1,
            "lloyd_max_iterations",
            "must be at least 1",
        )?;
        check(
            self.hysteresis.is_finite() && (0.0..1.0).contains(&self.hysteresis),
            "hysteresis",
            "must be in [0, 1)",
        )?;
        check(
            self.hysteresis_noise.is_finite() && self.hysteresis_noise >= 0.0,
            "hysteresis_noise",
            "must be finite and >= 0",
        )?;
        check(self.band >= 1, "band", "must be at least 1")?;
        check(
            self.hmm_max_iterations >= 1,
            "hmm_max_iterations",
            "must be at least 1",
        )?;
        check(
            self.hmm_tolerance.is_finite() && self.hmm_tolerance >= 0.0,
            "hmm_tolerance",
            "must be finite and >= 0",
        )?;
        check(
            self.hmm_b_floor.is_finite() && self.hmm_b_floor >= 0.0 && self.hmm_b_floor < 1.0,
            "hmm_b_floor",
            "must be in [0, 1)",
        )?;
        check(
            self.min_occupancy.is_finite() && self.min_occupancy >= 0.0,
            "min_occupancy",
            "must be finite and >= 0",
        )?;
        check(
            self.noise_bins.is_finite() && self.noise_bins >= 0.0,
            "noise_bins",
            "must be finite and >= 0",
        )?;
        Ok(())
    }

    /// The `[learn]` table of a daemon configuration file (other tables are ignored; unknown keys
    /// inside `[learn]` are refused). A file without `[learn]` gives the defaults.
    pub fn from_daemon_config_str(text: &str, source: &str) -> Result<LearnConfig, String> {
        #[derive(Deserialize)]
        struct DaemonFile {
            #[serde(default)]
            learn: LearnConfig,
        }
        let file: DaemonFile = toml::from_str(text).map_err(|e| format!("{source}: {e}"))?;
        file.learn
            .validate()
            .map_err(|e| format!("{source}: {e}"))?;
        Ok(file.learn)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_follow_method() {
        let c = LearnConfig::default();
        assert_eq!(c.trim_fraction, 0.02);
        assert_eq!(c.lloyd_tolerance, 1e-9);
        assert_eq!(c.lloyd_max_iterations, 500);
        assert_eq!(c.hysteresis, 0.25);
        assert_eq!(c.band, 2);
        assert_eq!(
            (c.hmm_max_iterations, c.hmm_tolerance, c.hmm_b_floor),
            (100, 1e-6, 1e-4)
        );
        // PCHIP by default; the spline is one line away.
        assert_eq!(c.interpolation, Interpolation::Pchip);
        c.validate().unwrap();
        let spline = LearnConfig::from_daemon_config_str(
            "[learn]\ninterpolation = \"clamped_spline\"\nnoise_bins = 0\n",
            "d.toml",
        )
        .unwrap();
        assert_eq!(spline.interpolation, Interpolation::ClampedSpline);
        assert_eq!(spline.noise_bins, 0.0);
        let e = LearnConfig::from_daemon_config_str("[learn]\nnoise_bins = -1\n", "d.toml")
            .unwrap_err();
        assert!(e.contains("learn.noise_bins"), "{e}");
    }

    #[test]
    fn learn_table_read_other_tables_ignored() {
        let text = "[control]\nrate = 1000\n[learn]\nband = 3\ninterpolation = \"pchip\"\n";
        let c = LearnConfig::from_daemon_config_str(text, "d.toml").unwrap();
        assert_eq!(c.band, 3);
        assert_eq!(c.interpolation, Interpolation::Pchip);
        assert_eq!(c.hysteresis, 0.25);
        let none = LearnConfig::from_daemon_config_str("[control]\nx = 1\n", "d.toml").unwrap();
        assert_eq!(none, LearnConfig::default());
    }

    #[test]
    fn unknown_or_bad_learn_keys_refused_with_name() {
        let e = LearnConfig::from_daemon_config_str("[learn]\nbandd = 3\n", "d.toml").unwrap_err();
        assert!(e.contains("d.toml") && e.contains("bandd"), "{e}");
        let e = LearnConfig::from_daemon_config_str("[learn]\nband = 0\n", "d.toml").unwrap_err();
        assert!(e.contains("learn.band") && e.contains("at least 1"), "{e}");
        let e =
            LearnConfig::from_daemon_config_str("[learn]\ninterpolation = \"linear\"\n", "d.toml")
                .unwrap_err();
        assert!(e.contains("linear"), "{e}");
    }
}

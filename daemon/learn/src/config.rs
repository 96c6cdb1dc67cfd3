//! `LearnConfig`: every setting of the learner, defaulted to /work/shared/METHOD.md.
//!
//! In the daemon's configuration file it is the `[learn]` table; unknown keys are refused.

use serde::{Deserialize, Serialize};

use super::caps::MAX_SYMBOLS;
use super::interp::Interpolation;

/// Which angle a state contributes as its knot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StateValue {
    /// The posterior-weighted mean of the key-point angles (METHOD.md default).
    Mean,
    /// The codeword of the state's most likely symbol (the paper's literal "decoded from the codebook").
    Codeword,
}

/// The point a region contributes (its key-point angle and time), away from turning points.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RegionValue {
    /// The run mean of its samples at their mean time (METHOD.md reading). Under time warps and
    /// pauses inside a region, the mean corresponds to different path points in different
    /// demonstrations, which skews the joints against each other.
    Mean,
    /// The instant the signal enters the region: the switching threshold of the hysteresis
    /// (interpolated between the two samples that straddle it). The same angle in every
    /// demonstration of the same path, so averaging its times over demonstrations gives every
    /// joint the same mean timing of the path.
    Entry,
}

/// What a region that contains a turning point (entered and left from the same side) contributes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TurningPoints {
    /// The run mean and mean time, like every other region (METHOD.md reading).
    Mean,
    /// The extremum of a least-squares parabola through the region's samples (its value and time);
    /// beats the flattening of turning points (METHOD.md "Known weaknesses").
    Extremum,
}

/// How the knots are generated from the trained models.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Generation {
    /// Each state's auxiliary output (tau_j, mu_j) per joint (METHOD.md step 6).
    States,
    /// The states as landmarks of one time warp per demonstration shared by all joints, and bin
    /// averages of the warped demonstrations as knots (`learn::register`).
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
    /// posture (default 0.1: the start of the motion is kept; 1.0 is METHOD.md's literal rule,
    /// which cuts the first `trim_fraction` of every excursion off the path). The trajectory
    /// starts and ends in the mean rest postures whatever this is.
    pub trim_onset: f64,
    /// A joint whose pooled range is at most this (rad, default 1e-3) never moves: it gets one
    /// codeword and a constant trajectory, whatever `codebook_size` says.
    pub static_range: f64,
    /// A joint also never moves when its range, after a 50 ms moving mean, is at most this many
    /// times its estimated white noise (default 8): a joint that barely moves under an IMU-grade
    /// estimate (5 mrad) would otherwise be learned as noise.
    pub static_noise: f64,
    /// Trimming: a joint has left its rest only when it is also more than this many times its
    /// estimated white noise away from the rest posture (default 6).
    pub trim_noise: f64,
    /// Codebook size for every joint (default none: the RMS-fraction rule).
    pub codebook_size: Option<usize>,
    /// The rule: the smallest size whose RMS quantisation error is at most this fraction of the
    /// joint's range (default 0.005; measured on the planar arm's circle, task-space RMS: 0.02 ->
    /// 0.98 mm, 0.01 -> 0.26 mm, 0.005 -> 0.13 mm; see daemon/learn/tests/it/learn_accuracy.rs).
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
    /// Hysteresis floor: the signal must also be this many times the estimated sensor noise past
    /// the midpoint between two codewords to switch (default 4; 0 is METHOD.md's rule alone). The
    /// noise is estimated per joint from the rests that trimming removes.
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
    /// Key-point of an ordinary region (default `entry`; `mean` is METHOD.md's run mean).
    pub region_value: RegionValue,
    /// Key-point of a region around a turning point (default `extremum`; `mean`).
    pub turning_points: TurningPoints,
    /// Interpolation between knots (default `pchip`, as the issue and METHOD.md ask: shape
    /// preserving, it never overshoots between knots; `clamped_spline` is the option).
    /// The daemon feeds d2q*/dt2 forward through the inverse dynamics, so its peaks are torque
    /// peaks. PCHIP's slopes (harmonic means of the neighbouring secants) lag where the secants
    /// of registered knots change quickly, and its acceleration jumps at every knot; the C2
    /// spline spreads the same change over several segments. Measured on the human-like matrix
    /// of daemon/learn/tests/it/learn_human.rs (peak |d2q*/dt2| over the true motion's, with the
    /// `noise_bins` cap): IMU-grade sets 2.3x, 1.3x, 1.8x, 1.1x with the spline against 5.7x,
    /// 3.4x, 2.1x, 1.6x with PCHIP; the distances change by under 1 % to the demonstrations and
    /// under 2 % to the motion, and the two-link circle and broken line are 0.020 and 0.007 mm
    /// RMS with either (daemon/learn/tests/it/learn_accuracy.rs; max 0.063 against 0.090 mm). So with
    /// IMU-grade sensors `interpolation = "clamped_spline"` is the better choice. Both go through
    /// every knot with zero end velocity; the spline may overshoot between knots (it stayed
    /// within the demonstrated range on that matrix).
    pub interpolation: Interpolation,
    /// How knots are generated (default `registered`: on the two-link circle, with PCHIP, 0.021
    /// mm task-space RMS against 0.093 mm for `states`, and closer on the human-like matrix of
    /// daemon/learn/tests/it/learn_human.rs; `states` is METHOD.md step 6).
    pub generation: Generation,
    /// Registered generation: a joint that moves a range R under estimated white noise sigma
    /// gets at most sqrt(noise_bins R / sigma) knots (default 5; 0 turns the cap off), never
    /// fewer than 8 and never more than the most detailed joint's state knots. A knot's
    /// registered time is uncertain by about sigma / speed, i.e. its angle by about sigma, and
    /// B knots over the motion turn that into an acceleration of order B^2 sigma / R times the
    /// motion's: the cap bounds that ratio. Noise-free and encoder-grade data keep their detail
    /// (the two-link circle: 0.2 mrad over 0.64 rad caps at 126 against its 119 bins);
    /// IMU-grade data (5 mrad over 1.85 rad: 43) get fewer, better averaged knots. Measured on
    /// daemon/learn/tests/it/learn_human.rs, peak |d2q*/dt2| over the true motion's with the spline: the
    /// 10x 1 kHz IMU set 4.5x without the cap, 1.8x with it (200 Hz: 2.0x, 1.3x); with PCHIP
    /// 9.7x and 2.1x (200 Hz: 3.8x, 3.4x; the 50 Hz sets lose: 3.8x -> 5.7x, 1.3x -> 1.6x, the
    /// worst case improves from 9.7x to 5.7x); the cost is
    /// under 1 % of distance to the demonstrations and up to 11 % to the motion (1 kHz set: path
    /// distance 3.29 -> 3.64 mrad).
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
        // PCHIP by default (the and METHOD.md's); the spline is one line away.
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

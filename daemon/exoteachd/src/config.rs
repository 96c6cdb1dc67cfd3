//! The daemon's configuration file (TOML, `deny_unknown_fields`), its command-line overrides and
//! the checks that turn it into a [`DaemonConfig`] with absolute paths.
//!
//! Relative paths in the file (`data`, `robot`) are relative to the folder of the file itself, so a
//! configuration works from any current directory. Every error names the file, the field (or the
//! line and column for syntax) and the rule broken.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use exoteach_control::control_loop::IdleTorque;
use exoteach_control::follow::FollowConfig;
use exoteach_control::minjerk::ApproachConfig;
use exoteach_control::pid::PidConfig;
use exoteach_control::safety::SafetyConfig;
use exoteach_learn::config::LearnConfig;
use shared_types::Clock;

use super::storage::StorageLimits;

/// The configuration file exactly as written (before overrides and path resolution).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileConfig {
    /// Instance name: the prefix of every iceoryx2 service and shared-memory file.
    #[serde(default = "defaults::instance")]
    pub instance: String,
    /// Folder of demonstrations and skills (relative to the configuration file's folder).
    #[serde(default = "defaults::data")]
    pub data: PathBuf,
    /// Which clock drives the loop.
    #[serde(default = "defaults::clock")]
    pub clock: Clock,
    /// Control rate in hertz (realtime: wake-ups per second; lockstep: the period of one step).
    #[serde(default = "defaults::rate_hz")]
    pub rate_hz: f64,
    /// The robot's URDF used as the controller's model (relative to the file's folder).
    #[serde(default = "defaults::robot")]
    pub robot: PathBuf,
    /// What idle commands.
    #[serde(default = "defaults::idle")]
    pub idle: IdleTorque,
    /// Shared-memory (iceoryx2) options.
    #[serde(default)]
    pub ipc: IpcConfig,
    /// Real-time options of the control thread.
    #[serde(default)]
    pub realtime: RealtimeConfig,
    /// Lockstep: longest wait for the plant's next state before the loop faults, ms.
    #[serde(default = "defaults::lockstep_timeout_ms")]
    pub lockstep_timeout_ms: f64,
    /// The controller: per-joint gains (lists in the robot's joint order), filter, model torque.
    pub control: PidConfig,
    /// Safety margins, velocity limits, the watchdog and the fault damping.
    #[serde(default)]
    pub safety: SafetyConfig,
    /// How playback approaches a skill's first posture.
    #[serde(default)]
    pub approach: ApproachConfig,
    /// Teaching options.
    #[serde(default)]
    pub teach: TeachConfig,
    /// Playback that follows the wearer (`play --follow`): pace bounds, estimator, stiffness
    /// schedule and yield.
    #[serde(default)]
    pub play: FollowConfig,
    /// The learner's options (also read by `exoteach train --config`).
    #[serde(default)]
    pub learn: LearnConfig,
    /// What the data folder may hold.
    #[serde(default)]
    pub storage: StorageLimits,
}

/// Shared-memory options.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IpcConfig {
    /// iceoryx2's root path (its `nodes/` and `services/` folders live there).
    #[serde(default = "defaults::ipc_root")]
    pub root_path: PathBuf,
}

impl Default for IpcConfig {
    fn default() -> Self {
        IpcConfig {
            root_path: defaults::ipc_root(),
        }
    }
}

/// Real-time options of the control thread; each falls back with one warning when refused.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RealtimeConfig {
    /// SCHED_FIFO priority (1..=99); 0 keeps the normal scheduler.
    #[serde(default = "defaults::fifo_priority")]
    pub fifo_priority: u8,
    /// Lock all memory (mlockall) so that no page fault stalls the loop.
    #[serde(default = "defaults::yes")]
    pub mlockall: bool,
    /// Pin the control thread to this CPU.
    #[serde(default)]
    pub cpu: Option<usize>,
    /// With SCHED_FIFO: sleep until this long before a deadline, then spin (microseconds).
    #[serde(default = "defaults::spin_us")]
    pub spin_us: u32,
}

impl RealtimeConfig {
    /// What the loop thread asks of the system.
    pub fn request(&self) -> shared_types::rt::RtRequest {
        shared_types::rt::RtRequest {
            fifo_priority: self.fifo_priority,
            mlockall: self.mlockall,
            cpu: self.cpu,
        }
    }
}

impl Default for RealtimeConfig {
    fn default() -> Self {
        RealtimeConfig {
            fifo_priority: defaults::fifo_priority(),
            mlockall: true,
            cpu: None,
            spin_us: defaults::spin_us(),
        }
    }
}

/// Teaching options.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TeachConfig {
    /// Longest demonstration recorded, s (the buffer is preallocated for it).
    #[serde(default = "defaults::teach_max_s")]
    pub max_seconds: f64,
}

impl Default for TeachConfig {
    fn default() -> Self {
        TeachConfig {
            max_seconds: defaults::teach_max_s(),
        }
    }
}

mod defaults {
    use std::path::PathBuf;

    use super::{Clock, IdleTorque};

    pub fn instance() -> String {
        "exoteach".into()
    }
    pub fn data() -> PathBuf {
        "data".into()
    }
    pub fn clock() -> Clock {
        Clock::Realtime
    }
    pub fn rate_hz() -> f64 {
        1000.0
    }
    pub fn robot() -> PathBuf {
        "robots/exo4.urdf".into()
    }
    pub fn idle() -> IdleTorque {
        IdleTorque::Gravity
    }
    pub fn ipc_root() -> PathBuf {
        shared_types::runtime::default_root_path()
    }
    pub fn fifo_priority() -> u8 {
        80
    }
    pub fn yes() -> bool {
        true
    }
    pub fn spin_us() -> u32 {
        150
    }
    pub fn lockstep_timeout_ms() -> f64 {
        500.0
    }
    pub fn teach_max_s() -> f64 {
        120.0
    }
}

/// Command-line values that take precedence over the file.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// `--instance`.
    pub instance: Option<String>,
    /// `--data` (relative to the current directory, as usual for a command-line path).
    pub data: Option<PathBuf>,
    /// `--clock`.
    pub clock: Option<Clock>,
}

/// The checked configuration, with overrides applied and absolute paths.
#[derive(Debug, Clone)]
pub struct DaemonConfig {
    /// The file it came from.
    pub source: PathBuf,
    /// The file's values (paths below are resolved; the ones in here are as written).
    pub file: FileConfig,
    /// Instance name.
    pub instance: String,
    /// Data folder.
    pub data_dir: PathBuf,
    /// The robot model's URDF.
    pub robot: PathBuf,
    /// The clock.
    pub clock: Clock,
    /// Control period, s.
    pub period_s: f64,
}

/// A configuration that cannot be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The file cannot be read.
    #[error("{}: cannot read: {source}", file.display())]
    Read {
        /// The file.
        file: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Not TOML, an unknown field or a value of the wrong type.
    #[error("{}:{line}:{column}: {message}", file.display())]
    Parse {
        /// The file.
        file: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The parser's message (names the field).
        message: String,
    },
    /// A value breaks a rule.
    #[error("{}: field `{field}`: {rule}", file.display())]
    Invalid {
        /// The file.
        file: PathBuf,
        /// The field, as a dotted TOML path.
        field: String,
        /// The rule broken.
        rule: String,
    },
}

impl DaemonConfig {
    /// Reads, parses and checks `path`, then applies `overrides`.
    pub fn load(path: &Path, overrides: &Overrides) -> Result<DaemonConfig, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            file: path.to_path_buf(),
            source,
        })?;
        Self::from_str(&text, path, overrides)
    }

    /// Parses and checks `text`, read from `path` (used for messages and relative paths).
    pub fn from_str(
        text: &str,
        path: &Path,
        overrides: &Overrides,
    ) -> Result<DaemonConfig, ConfigError> {
        let file: FileConfig = toml::from_str(text).map_err(|error| {
            let (line, column) = error
                .span()
                .map(|span| line_column(text, span.start))
                .unwrap_or((1, 1));
            ConfigError::Parse {
                file: path.to_path_buf(),
                line,
                column,
                message: error.message().trim().to_string(),
            }
        })?;
        let invalid = |field: &str, rule: String| ConfigError::Invalid {
            file: path.to_path_buf(),
            field: field.to_string(),
            rule,
        };
        let folder = path.parent().unwrap_or(Path::new("."));
        let folder = if folder.as_os_str().is_empty() {
            Path::new(".")
        } else {
            folder
        };
        let instance = overrides
            .instance
            .clone()
            .unwrap_or_else(|| file.instance.clone());
        shared_types::services::check_instance(&instance)
            .map_err(|error| invalid("instance", error.rule.to_string()))?;
        if !(file.rate_hz.is_finite() && file.rate_hz >= 1.0 && file.rate_hz <= 20_000.0) {
            return Err(invalid(
                "rate_hz",
                format!("must be between 1 and 20000 Hz, is {}", file.rate_hz),
            ));
        }
        if file.realtime.fifo_priority > 99 {
            return Err(invalid(
                "realtime.fifo_priority",
                format!(
                    "must be 0 (off) or 1..=99, is {}",
                    file.realtime.fifo_priority
                ),
            ));
        }
        // Spinning for a whole period would busy-wait the core (see the iceoryx2 notes).
        let period_us = 1e6 / file.rate_hz;
        if f64::from(file.realtime.spin_us) >= period_us {
            return Err(invalid(
                "realtime.spin_us",
                format!(
                    "must be less than the period ({period_us} us at {} Hz), is {} (the default \
                     is {} us: set a smaller one for this rate)",
                    file.rate_hz,
                    file.realtime.spin_us,
                    defaults::spin_us()
                ),
            ));
        }
        for (field, value) in [
            ("lockstep_timeout_ms", file.lockstep_timeout_ms),
            ("teach.max_seconds", file.teach.max_seconds),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(invalid(field, format!("must be positive, is {value}")));
            }
        }
        for (field, value) in [
            (
                "storage.max_demos_per_skill",
                u64::from(file.storage.max_demos_per_skill),
            ),
            ("storage.max_total_bytes", file.storage.max_total_bytes),
            ("storage.max_file_bytes", file.storage.max_file_bytes),
        ] {
            if value == 0 {
                return Err(invalid(field, "must be at least 1".into()));
            }
        }
        if !file.ipc.root_path.is_absolute() {
            return Err(invalid("ipc.root_path", "must be an absolute path".into()));
        }
        file.learn
            .validate()
            .map_err(|error| invalid("learn", error.to_string()))?;
        file.play.validate().map_err(|error| match error {
            exoteach_control::follow::FollowConfigError::Bad { key, value, rule } => {
                invalid(&format!("play.{key}"), format!("{rule}, is {value}"))
            }
            other => invalid("play", other.to_string()),
        })?;
        if file.teach.max_seconds * file.rate_hz > 10_000_000.0 {
            return Err(invalid(
                "teach.max_seconds",
                "the recording buffer would exceed 10 million samples".into(),
            ));
        }
        let data_dir = match &overrides.data {
            Some(data) => absolute(Path::new("."), data),
            None => absolute(folder, &file.data),
        };
        let robot = absolute(folder, &file.robot);
        let clock = overrides.clock.unwrap_or(file.clock);
        let period_s = 1.0 / file.rate_hz;
        Ok(DaemonConfig {
            source: path.to_path_buf(),
            instance,
            data_dir,
            robot,
            clock,
            period_s,
            file,
        })
    }

    /// The error for `field` breaking `rule`, naming this configuration's file.
    pub fn invalid(&self, field: &str, rule: impl Into<String>) -> ConfigError {
        ConfigError::Invalid {
            file: self.source.clone(),
            field: field.to_string(),
            rule: rule.into(),
        }
    }

    /// Control period in nanoseconds (rounded).
    pub fn period_ns(&self) -> u64 {
        (self.period_s * 1e9).round() as u64
    }

    /// Capacity of the teach recording, in samples.
    pub fn teach_capacity(&self) -> usize {
        (self.file.teach.max_seconds * self.file.rate_hz).ceil() as usize
    }
}

fn absolute(folder: &Path, path: &Path) -> PathBuf {
    let joined = if path.is_absolute() {
        path.to_path_buf()
    } else {
        folder.join(path)
    };
    if joined.is_absolute() {
        joined
    } else {
        std::env::current_dir()
            .map(|cwd| cwd.join(&joined))
            .unwrap_or(joined)
    }
}

fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before
        .rfind('\n')
        .map_or(before.len(), |nl| before.len() - nl - 1)
        + 1;
    (line, column)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(text: &str) -> Result<DaemonConfig, ConfigError> {
        DaemonConfig::from_str(
            text,
            Path::new("/etc/exo/exoteach.toml"),
            &Overrides::default(),
        )
    }

    #[test]
    fn a_minimal_file_gives_the_documented_defaults_relative_to_the_file() {
        let config = load("[control]\nkp = [1.0]\nkd = [1.0]\n").expect("defaults");
        assert_eq!(config.instance, "exoteach");
        assert_eq!(config.clock, Clock::Realtime);
        assert_eq!(config.period_ns(), 1_000_000);
        assert_eq!(config.data_dir, Path::new("/etc/exo/data"));
        assert_eq!(config.robot, Path::new("/etc/exo/robots/exo4.urdf"));
        assert_eq!(config.teach_capacity(), 120_000);
        assert_eq!(config.file.storage, StorageLimits::default());
    }

    #[test]
    fn storage_limits_are_read_and_zero_is_refused_by_name() {
        let base = "[control]\nkp = [1.0]\nkd = [1.0]\n[storage]\n";
        let config = load(&format!(
            "{base}max_demos_per_skill = 3\nmax_total_bytes = 1000\n"
        ))
        .expect("limits");
        assert_eq!(config.file.storage.max_demos_per_skill, 3);
        assert_eq!(config.file.storage.max_total_bytes, 1000);
        assert_eq!(
            config.file.storage.max_file_bytes,
            StorageLimits::default().max_file_bytes
        );
        let error = load(&format!("{base}max_file_bytes = 0\n"))
            .expect_err("zero")
            .to_string();
        assert!(error.contains("field `storage.max_file_bytes`"), "{error}");
        let error = load(&format!("{base}max_demos = 3\n"))
            .expect_err("unknown key")
            .to_string();
        assert!(error.contains("max_demos"), "{error}");
    }

    #[test]
    fn unknown_field_is_refused_with_file_line_and_name() {
        let error =
            load("rate_hz = 500.0\n[safety]\nwatchdog = 3\n[control]\nkp = [1.0]\nkd = [1.0]\n")
                .expect_err("unknown field")
                .to_string();
        assert!(error.starts_with("/etc/exo/exoteach.toml:3:"), "{error}");
        assert!(error.contains("watchdog"), "{error}");
    }

    #[test]
    fn bad_values_name_their_field() {
        let error = load("instance = \"a/b\"\n[control]\nkp = [1.0]\nkd = [1.0]\n")
            .expect_err("slash")
            .to_string();
        assert!(error.contains("field `instance`"), "{error}");
        let error = load("rate_hz = 0.0\n[control]\nkp = [1.0]\nkd = [1.0]\n")
            .expect_err("zero rate")
            .to_string();
        assert!(error.contains("field `rate_hz`"), "{error}");
        let error = load("clock = \"fast\"\n").expect_err("clock").to_string();
        assert!(error.contains(":1:"), "{error}");
        let error = load("[control]\nkp = [1.0]\nkd = [1.0]\n[ipc]\nroot_path = \"rel\"\n")
            .expect_err("relative root")
            .to_string();
        assert!(error.contains("field `ipc.root_path`"), "{error}");
        let error = load("[realtime]\nspin_us = 4000000000\n[control]\nkp = [1.0]\nkd = [1.0]\n")
            .expect_err("spinning for ever")
            .to_string();
        assert!(
            error.contains("field `realtime.spin_us`")
                && error.contains("less than the period (1000 us at 1000 Hz)"),
            "{error}"
        );
        load("[realtime]\nspin_us = 999\n[control]\nkp = [1.0]\nkd = [1.0]\n")
            .expect("below the period");
        // The default spin suits rates up to 6.6 kHz.
        load("rate_hz = 6000.0\n[control]\nkp = [1.0]\nkd = [1.0]\n").expect("default spin");
    }

    #[test]
    fn overrides_win() {
        let overrides = Overrides {
            instance: Some("test-1".into()),
            data: Some("/tmp/d".into()),
            clock: Some(Clock::Lockstep),
        };
        let text = "clock = \"realtime\"\n[control]\nkp = [10.0]\nkd = [1.0]\n";
        let config =
            DaemonConfig::from_str(text, Path::new("/c/x.toml"), &overrides).expect("valid");
        assert_eq!(config.instance, "test-1");
        assert_eq!(config.data_dir, Path::new("/tmp/d"));
        assert_eq!(config.clock, Clock::Lockstep);
        assert_eq!(config.file.control.kp, vec![10.0]);
    }

    #[test]
    fn the_shipped_configuration_round_trips_through_its_serialisation() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/exoteach.toml");
        let config = DaemonConfig::load(&path, &Overrides::default()).expect("shipped config");
        let text = toml::to_string(&config.file).expect("serialises");
        let again = DaemonConfig::from_str(&text, &path, &Overrides::default())
            .expect("the serialisation is a valid configuration");
        assert_eq!(toml::to_string(&again.file).expect("serialises"), text);
        // What the file says survives, and so does what it leaves to the defaults.
        assert_eq!(again.file.control.kp, [400.0, 400.0, 60.0, 150.0]);
        assert_eq!(again.file.lockstep_timeout_ms, 500.0);
        assert_eq!(again.robot, config.robot);
        assert_eq!(again.file.realtime.cpu, None);
        let learn = |c: &LearnConfig| toml::to_string(c).expect("serialises");
        assert_eq!(learn(&again.file.learn), learn(&LearnConfig::default()));
    }

    #[test]
    fn the_shipped_configuration_is_valid() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/exoteach.toml");
        let config = DaemonConfig::load(&path, &Overrides::default()).expect("shipped config");
        assert!(config.robot.ends_with("robots/exo4.urdf"));
        assert!(config.robot.exists(), "{}", config.robot.display());
    }
}

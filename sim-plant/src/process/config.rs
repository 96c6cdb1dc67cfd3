//! The plant's configuration file (TOML, unknown keys rejected), resolved against its robot.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use shared_types::Clock;

use crate::friction::FrictionMode;
use crate::integrator::Integrator;
use crate::model::Model;
use crate::simulator::SimOptions;
use crate::urdf::{self, UrdfError};

/// The file as written (see `config/plant.toml` for a commented example).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantFile {
    /// The iceoryx2 instance (service prefix); `--instance` overrides it.
    #[serde(default = "default_instance")]
    pub instance: String,
    /// The robot's URDF, relative to the folder of the configuration file (or absolute).
    pub urdf: PathBuf,
    /// Integration step, s (the realtime period too).
    #[serde(default = "default_dt")]
    pub dt: f64,
    /// Integration scheme.
    #[serde(default)]
    pub integrator: Integrator,
    /// Joint friction.
    #[serde(default)]
    pub friction: FrictionMode,
    /// Whether the joint limits push back.
    #[serde(default = "default_true")]
    pub limits: bool,
    /// A command (or interaction torque) older than this is replaced by zero torque, s. Realtime:
    /// measured on CLOCK_MONOTONIC from the message's stamp; lockstep: counted in steps
    /// (`round(command_timeout / dt)`).
    #[serde(default = "default_command_timeout")]
    pub command_timeout: f64,
    /// Realtime: a command answering a state more than this older than the newest one is refused,
    /// s (`round(command_state_age / dt)` steps): torque is never computed from stale data.
    #[serde(default = "default_command_state_age")]
    pub command_state_age: f64,
    /// How long to wait at start for the daemon to create the services, s.
    #[serde(default = "default_connect_timeout")]
    pub connect_timeout: f64,
    /// The clock; `--clock` overrides it.
    #[serde(default = "default_clock")]
    pub clock: Clock,
    /// Initial joint angles, rad, one per URDF joint; default the middle of every joint's limits.
    #[serde(default)]
    pub q0: Option<Vec<f64>>,
    /// Lockstep: integrate step k only once an interaction torque answering state k arrived too
    /// (a simulated human in the loop, as `exoteach sim` runs it). No effect in realtime.
    #[serde(default)]
    pub wait_for_interaction: bool,
    /// Sensor noise on the published state.
    #[serde(default)]
    pub noise: NoiseFile,
    /// Encoder quantisation of the published positions.
    #[serde(default)]
    pub encoder: EncoderFile,
    /// The real-time set-up of the step loop (realtime clock only).
    #[serde(default)]
    pub realtime: RealtimeFile,
    /// iceoryx2 settings.
    #[serde(default)]
    pub ipc: IpcFile,
}

/// `[noise]`: seeded Gaussian noise added to the published state (not to the simulated one).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseFile {
    /// The generator's seed (same seed, same noise).
    #[serde(default)]
    pub seed: u64,
    /// Standard deviation of the position noise per joint, rad (empty: none).
    #[serde(default)]
    pub position_std: Vec<f64>,
    /// Standard deviation of the velocity noise per joint, rad/s (empty: none).
    #[serde(default)]
    pub velocity_std: Vec<f64>,
}

/// `[encoder]`: positions are published as whole multiples of a resolution.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EncoderFile {
    /// Resolution per joint, rad per count (0 for a joint: not quantised; empty: none).
    #[serde(default)]
    pub resolution: Vec<f64>,
}

/// `[ipc]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IpcFile {
    /// The iceoryx2 root path (node and service files).
    #[serde(default = "default_root_path")]
    pub root_path: PathBuf,
}

impl Default for IpcFile {
    fn default() -> Self {
        IpcFile {
            root_path: default_root_path(),
        }
    }
}

fn default_instance() -> String {
    shared_types::services::DEFAULT_INSTANCE.to_owned()
}
fn default_dt() -> f64 {
    1e-3
}
fn default_true() -> bool {
    true
}
fn default_command_timeout() -> f64 {
    0.05
}
fn default_command_state_age() -> f64 {
    0.005
}
fn default_fifo_priority() -> u8 {
    70
}
fn default_connect_timeout() -> f64 {
    10.0
}
fn default_clock() -> Clock {
    Clock::Realtime
}
fn default_root_path() -> PathBuf {
    shared_types::runtime::default_root_path()
}

/// The `[realtime]` table: the step loop's scheduling (below the daemon's control loop, 80).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RealtimeFile {
    /// SCHED_FIFO priority (1..=99); 0 keeps the normal scheduler.
    #[serde(default = "default_fifo_priority")]
    pub fifo_priority: u8,
    /// Lock all memory (mlockall) so that no page fault stalls a step.
    #[serde(default = "default_true")]
    pub mlockall: bool,
    /// Pin the step loop to this CPU (none: wherever the scheduler puts it).
    #[serde(default)]
    pub cpu: Option<usize>,
    /// With SCHED_FIFO: sleep until this long before a deadline, then spin (microseconds, less
    /// than the period; 0: sleep to the deadline).
    #[serde(default)]
    pub spin_us: u32,
}

impl Default for RealtimeFile {
    fn default() -> Self {
        RealtimeFile {
            fifo_priority: default_fifo_priority(),
            mlockall: true,
            cpu: None,
            spin_us: 0,
        }
    }
}

/// A configuration, checked and resolved against its robot.
#[derive(Debug, Clone)]
pub struct PlantConfig {
    /// The file it came from.
    pub source: PathBuf,
    /// The iceoryx2 instance.
    pub instance: String,
    /// The resolved URDF path.
    pub urdf: PathBuf,
    /// The robot.
    pub model: Model,
    /// The simulator's options.
    pub options: SimOptions,
    /// The clock.
    pub clock: Clock,
    /// The command timeout, ns (realtime).
    pub command_timeout_ns: u64,
    /// The command timeout, steps (lockstep), at least 1.
    pub command_timeout_steps: u64,
    /// Realtime: the most steps a command's state may be behind the newest state.
    pub command_state_lag_steps: u64,
    /// The real-time set-up asked for (realtime clock only).
    pub realtime: shared_types::rt::RtRequest,
    /// With SCHED_FIFO: spin this long before each deadline, ns.
    pub spin_ns: u64,
    /// The wait for the daemon's services, s.
    pub connect_timeout: f64,
    /// Initial joint angles, one per joint.
    pub q0: Vec<f64>,
    /// Lockstep: wait for the interaction torque of every step as well as the command.
    pub wait_for_interaction: bool,
    /// The noise seed.
    pub noise_seed: u64,
    /// Position noise std per joint (zeros: none).
    pub position_std: Vec<f64>,
    /// Velocity noise std per joint (zeros: none).
    pub velocity_std: Vec<f64>,
    /// Encoder resolution per joint (zeros: none).
    pub encoder_resolution: Vec<f64>,
    /// The iceoryx2 root path.
    pub root_path: PathBuf,
}

/// A configuration problem, naming the file and the field.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: String,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The TOML is malformed, has an unknown key or a value of the wrong type.
    #[error("{file}: {source}")]
    Parse {
        /// The file.
        file: String,
        /// The parser's error (with line and column).
        source: toml::de::Error,
    },
    /// A field breaks a rule.
    #[error("{file}: field `{field}`: {rule}")]
    Field {
        /// The file.
        file: String,
        /// The field.
        field: &'static str,
        /// The rule broken.
        rule: String,
    },
    /// The robot could not be loaded.
    #[error("{file}: field `urdf`: {source}")]
    Urdf {
        /// The configuration file.
        file: String,
        /// Why the URDF was rejected (naming its file and line).
        source: UrdfError,
    },
    /// The robot has more joints than a message carries.
    #[error(
        "{file}: field `urdf`: {}: the robot has {joints} joints, the wire carries at most {}",
        urdf.display(),
        shared_types::MAX_JOINTS
    )]
    TooManyJoints {
        /// The configuration file.
        file: String,
        /// The URDF.
        urdf: PathBuf,
        /// The robot's joints.
        joints: usize,
    },
}

impl PlantConfig {
    /// Reads, checks and resolves `path`; `instance` and `clock` override the file.
    pub fn load(
        path: &Path,
        instance: Option<&str>,
        clock: Option<Clock>,
    ) -> Result<Self, ConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            file: file.clone(),
            source,
        })?;
        let parsed: PlantFile = toml::from_str(&text).map_err(|source| ConfigError::Parse {
            file: file.clone(),
            source,
        })?;
        Self::resolve(parsed, path, instance, clock)
    }

    /// Checks and resolves a parsed file (`path`: where it came from, for relative paths and
    /// messages).
    pub fn resolve(
        parsed: PlantFile,
        path: &Path,
        instance: Option<&str>,
        clock: Option<Clock>,
    ) -> Result<Self, ConfigError> {
        let file = path.display().to_string();
        let field = |field, rule: String| ConfigError::Field {
            file: file.clone(),
            field,
            rule,
        };
        let instance = instance.unwrap_or(&parsed.instance).to_owned();
        shared_types::services::check_instance(&instance)
            .map_err(|e| field("instance", e.to_string()))?;
        if !(parsed.dt.is_finite() && parsed.dt > 0.0 && parsed.dt <= 0.1) {
            return Err(field(
                "dt",
                format!("must be a step in (0, 0.1] s, got {}", parsed.dt),
            ));
        }
        if !(parsed.command_timeout.is_finite() && parsed.command_timeout > 0.0) {
            return Err(field(
                "command_timeout",
                format!(
                    "must be a positive number of seconds, got {}",
                    parsed.command_timeout
                ),
            ));
        }
        if !(parsed.command_state_age.is_finite() && parsed.command_state_age >= 0.0) {
            return Err(field(
                "command_state_age",
                format!(
                    "must be a non-negative number of seconds, got {}",
                    parsed.command_state_age
                ),
            ));
        }
        if parsed.realtime.fifo_priority > 99 {
            return Err(field(
                "realtime.fifo_priority",
                format!(
                    "must be 0 (normal scheduler) to 99, got {}",
                    parsed.realtime.fifo_priority
                ),
            ));
        }
        if f64::from(parsed.realtime.spin_us) * 1e-6 >= parsed.dt {
            return Err(field(
                "realtime.spin_us",
                format!(
                    "must be less than the period (dt = {} s), got {} us",
                    parsed.dt, parsed.realtime.spin_us
                ),
            ));
        }
        if !(parsed.connect_timeout.is_finite() && parsed.connect_timeout >= 0.0) {
            return Err(field(
                "connect_timeout",
                format!(
                    "must be a non-negative number of seconds, got {}",
                    parsed.connect_timeout
                ),
            ));
        }
        let folder = path.parent().unwrap_or(Path::new("."));
        let urdf_path = folder.join(&parsed.urdf);
        let read = urdf::read_file(&urdf_path).map_err(|source| ConfigError::Urdf {
            file: file.clone(),
            source,
        })?;
        for warning in &read.warnings {
            tracing::warn!("{warning}");
        }
        let model = read.model;
        let n = model.nv();
        if n > shared_types::MAX_JOINTS {
            return Err(ConfigError::TooManyJoints {
                file: file.clone(),
                urdf: urdf_path,
                joints: n,
            });
        }
        let names = model.joint_names().join(", ");
        let per_joint = |name: &'static str, values: &[f64], allow_empty: bool, nonneg: bool| {
            if values.is_empty() && allow_empty {
                return Ok(vec![0.0; n]);
            }
            if values.len() != n {
                return Err(field(
                    name,
                    format!(
                        "needs one value per joint ({n}: {names}), got {}",
                        values.len()
                    ),
                ));
            }
            if let Some(i) = values
                .iter()
                .position(|v| !v.is_finite() || (nonneg && *v < 0.0))
            {
                let rule = if nonneg { "finite and >= 0" } else { "finite" };
                return Err(field(
                    name,
                    format!("value {} (joint {i}) must be {rule}", values[i]),
                ));
            }
            Ok(values.to_vec())
        };
        let q0 = match &parsed.q0 {
            Some(q0) => per_joint("q0", q0, false, false)?,
            None => model.middle_posture(),
        };
        for (i, &q) in q0.iter().enumerate() {
            let Some(limits) = model.joint(i).limits.position else {
                continue;
            };
            if !(limits.lower..=limits.upper).contains(&q) {
                return Err(field(
                    "q0",
                    format!(
                        "value {q} of joint {} is outside its limits [{}, {}]",
                        model.joint_names()[i],
                        limits.lower,
                        limits.upper
                    ),
                ));
            }
        }
        let position_std = per_joint("noise.position_std", &parsed.noise.position_std, true, true)?;
        let velocity_std = per_joint("noise.velocity_std", &parsed.noise.velocity_std, true, true)?;
        let encoder_resolution =
            per_joint("encoder.resolution", &parsed.encoder.resolution, true, true)?;
        if !parsed.ipc.root_path.is_absolute() {
            return Err(field("ipc.root_path", "must be an absolute path".into()));
        }
        let options = SimOptions {
            dt: parsed.dt,
            integrator: parsed.integrator,
            friction: parsed.friction,
            limits: parsed.limits,
        };
        Ok(PlantConfig {
            source: path.to_owned(),
            instance,
            urdf: urdf_path,
            model,
            options,
            clock: clock.unwrap_or(parsed.clock),
            command_timeout_ns: (parsed.command_timeout * 1e9).round() as u64,
            command_timeout_steps: ((parsed.command_timeout / parsed.dt).round() as u64).max(1),
            command_state_lag_steps: (parsed.command_state_age / parsed.dt).round() as u64,
            realtime: shared_types::rt::RtRequest {
                fifo_priority: parsed.realtime.fifo_priority,
                mlockall: parsed.realtime.mlockall,
                cpu: parsed.realtime.cpu,
            },
            spin_ns: u64::from(parsed.realtime.spin_us) * 1000,
            connect_timeout: parsed.connect_timeout,
            wait_for_interaction: parsed.wait_for_interaction,
            q0,
            noise_seed: parsed.noise.seed,
            position_std,
            velocity_std,
            encoder_resolution,
            root_path: parsed.ipc.root_path,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../config")
            .join(name)
    }

    /// Loads `text` as a configuration file in a folder of its own (removed afterwards).
    fn load_text(text: &str) -> Result<PlantConfig, ConfigError> {
        let dir = std::env::temp_dir().join(format!(
            "exoteach-plant-config-{}-{:x}",
            std::process::id(),
            shared_types::time::monotonic_ns()
        ));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("plant.toml");
        std::fs::write(&path, text).unwrap();
        let result = PlantConfig::load(&path, None, None);
        std::fs::remove_dir_all(&dir).unwrap();
        result
    }

    fn exo4() -> String {
        format!(
            "urdf = {:?}\n",
            shipped("robots/exo4.urdf").display().to_string()
        )
    }

    #[test]
    fn shipped_configs_load() {
        let c = PlantConfig::load(&shipped("plant.toml"), None, None).unwrap();
        assert_eq!(c.model.nv(), 4);
        assert_eq!(c.q0, [0.0, 0.2, 0.0, 0.5]);
        assert_eq!(
            (c.clock, c.command_timeout_steps, c.command_timeout_ns),
            (Clock::Realtime, 50, 50_000_000)
        );
        assert_eq!(c.options.dt, 1e-3);
        assert_eq!(
            (c.realtime.cpu, c.spin_ns),
            (None, 0),
            "no pinning, no spin"
        );
        let c = PlantConfig::load(
            &shipped("plant-planar2.toml"),
            Some("other"),
            Some(Clock::Lockstep),
        )
        .unwrap();
        assert_eq!(c.model.nv(), 2);
        assert_eq!(c.q0, [0.0, 0.0], "the middle of the limits");
        assert_eq!(
            (c.instance.as_str(), c.clock),
            ("other", Clock::Lockstep),
            "overrides apply"
        );
        assert_eq!(c.position_std, [0.0, 0.0]);
    }

    #[test]
    fn the_step_loop_can_be_pinned_and_spin() {
        let c = load_text(&format!("{}[realtime]\ncpu = 1\nspin_us = 150\n", exo4())).unwrap();
        assert_eq!((c.realtime.cpu, c.spin_ns), (Some(1), 150_000));
    }

    #[test]
    fn defaults_fill_everything_but_the_urdf() {
        let c = load_text(&exo4()).unwrap();
        assert_eq!(c.instance, "exoteach");
        assert_eq!(c.options.integrator, Integrator::Rk4);
        assert_eq!(c.options.friction, FrictionMode::Full);
        assert!(c.options.limits);
        assert_eq!(c.root_path, shared_types::runtime::default_root_path());
        assert!(!c.wait_for_interaction, "no hand in the loop unless asked");
        assert!(
            matches!(load_text("dt = 0.001\n"), Err(ConfigError::Parse { .. })),
            "urdf is required"
        );
    }

    #[test]
    fn integrator_and_friction_are_read_and_written_by_name() {
        let integrators = [
            (Integrator::Rk4, "rk4"),
            (Integrator::SemiImplicitEuler, "semi-implicit"),
        ];
        let frictions = [
            (FrictionMode::Full, "full"),
            (FrictionMode::Viscous, "viscous"),
            (FrictionMode::None, "none"),
        ];
        for (integrator, i_name) in integrators {
            for (friction, f_name) in frictions {
                let text = format!(
                    "{}integrator = \"{i_name}\"\nfriction = \"{f_name}\"\n",
                    exo4()
                );
                let c = load_text(&text).unwrap();
                assert_eq!(
                    (c.options.integrator, c.options.friction),
                    (integrator, friction)
                );
                let file: PlantFile = toml::from_str(&text).unwrap();
                let written = toml::to_string(&file).unwrap();
                assert!(
                    written.contains(&format!("integrator = \"{i_name}\""))
                        && written.contains(&format!("friction = \"{f_name}\"")),
                    "{written}"
                );
            }
        }
    }

    #[test]
    fn errors_name_the_file_and_the_field() {
        let cases = [
            ("bogus = 1\n", "bogus"),
            ("[noise]\nsigma = 1\n", "sigma"),
            ("dt = -0.001\n", "field `dt`"),
            ("dt = \"fast\"\n", "dt"),
            ("integrator = \"euler\"\n", "euler"),
            ("command_timeout = 0.0\n", "field `command_timeout`"),
            (
                "q0 = [0.0, 0.1]\n",
                "field `q0`: needs one value per joint (4: shoulder_flexion",
            ),
            (
                "q0 = [3.0, 0.0, 0.0, 0.5]\n",
                "field `q0`: value 3 of joint shoulder_flexion is outside",
            ),
            (
                "[noise]\nposition_std = [0.1, 0.1, -0.1, 0.1]\n",
                "field `noise.position_std`",
            ),
            (
                "[encoder]\nresolution = [1.0]\n",
                "field `encoder.resolution`",
            ),
            ("instance = \"a/b\"\n", "field `instance`"),
            ("[ipc]\nroot_path = \"relative\"\n", "field `ipc.root_path`"),
            (
                "[realtime]\nspin_us = 1000\n",
                "field `realtime.spin_us`: must be less than the period (dt = 0.001 s), got 1000 us",
            ),
            ("[realtime]\ncpu = -1\n", "cpu"),
        ];
        for (extra, expected) in cases {
            let err = load_text(&format!("{}{extra}", exo4()))
                .unwrap_err()
                .to_string();
            assert!(err.contains(".toml"), "{err}");
            assert!(err.contains(expected), "{extra:?}: {err}");
        }
        let err = load_text("urdf = \"missing.urdf\"\n")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("field `urdf`") && err.contains("missing.urdf"),
            "{err}"
        );
        let err = PlantConfig::load(Path::new("/nonexistent/plant.toml"), None, None).unwrap_err();
        assert!(
            err.to_string()
                .starts_with("/nonexistent/plant.toml: cannot read"),
            "{err}"
        );
    }
}

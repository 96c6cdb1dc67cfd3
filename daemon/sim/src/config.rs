//! The daemon's and the plant's configurations of one run: the shipped files (embedded, so that
//! `sim` runs from any folder) with only what `sim` must change; on a user's robot
//! (`sim --urdf`), the exoskeleton's files with gains derived from the robot's inertia.

use std::path::{Path, PathBuf};

use exoteach_control::pid::PidConfig;
use exoteachd::config::{DaemonConfig, FileConfig, Overrides};
use serde::Serialize;
use serde::de::DeserializeOwned;
use shared_types::Clock;
use sim_plant::integrator::Integrator;
use sim_plant::model::Model;
use sim_plant::process::config::{EncoderFile, NoiseFile, PlantFile};
use sim_plant::simulator::{SimError, SimOptions, Simulator};

use super::task::{Task, TaskError, TaskKind, inertia_diagonal};

/// The closed-loop bandwidth the derived gains aim at, Hz (`kp = M w^2`, `kd = 2 M w`: damping
/// ratio 1 on each joint's inertia). exo4's shipped gains correspond to 4 to 9 Hz.
pub const GAIN_HZ: f64 = 5.0;

/// The shipped files of one robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shipped {
    /// The robot's name (its URDF is `robots/<name>.urdf`).
    pub robot: &'static str,
    /// The daemon's configuration.
    pub daemon: &'static str,
    /// The plant's configuration.
    pub plant: &'static str,
    /// The robot description.
    pub urdf: &'static str,
}

/// The exoskeleton's files.
pub const EXO4: Shipped = Shipped {
    robot: "exo4",
    daemon: include_str!("../../../config/exoteach.toml"),
    plant: include_str!("../../../config/plant.toml"),
    urdf: include_str!("../../../config/robots/exo4.urdf"),
};

/// The two-link planar arm's files.
pub const PLANAR2: Shipped = Shipped {
    robot: "planar2",
    daemon: include_str!("../../../config/exoteach-planar2.toml"),
    plant: include_str!("../../../config/plant-planar2.toml"),
    urdf: include_str!("../../../config/robots/planar2.urdf"),
};

impl Shipped {
    /// The files of `robot` (`exo4` or `planar2`).
    pub fn of(robot: &str) -> Shipped {
        if robot == PLANAR2.robot {
            PLANAR2
        } else {
            EXO4
        }
    }
}

/// A robot of the user's (`sim --urdf`).
#[derive(Debug, Clone, PartialEq)]
pub struct UserRobot {
    /// Its URDF.
    pub urdf: PathBuf,
    /// A daemon configuration to take the gains, safety settings and `[limits.<joint>]` from.
    pub config: Option<PathBuf>,
    /// The home posture (default: the middle of each joint's range, 0 on a continuous joint).
    pub q0: Option<Vec<f64>>,
}

/// A user's robot that `sim` cannot run; each names the file and the rule.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RobotError {
    /// The URDF cannot be read.
    #[error("--urdf {}: cannot read: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The URDF is not a robot `sim` can load.
    #[error("--urdf: {0}")]
    Urdf(#[from] sim_plant::urdf::UrdfError),
    /// The configuration is unusable.
    #[error("--config: {0}")]
    Config(#[from] exoteachd::config::ConfigError),
    /// The configuration does not fit the robot.
    #[error("--config: {0}")]
    Build(#[from] exoteachd::daemon::BuildError),
    /// No generic task fits the robot.
    #[error("--urdf: {0}")]
    Task(#[from] TaskError),
    /// The embedded files do not parse.
    #[error(transparent)]
    Shipped(#[from] ConfigError),
}

/// What a run is on: the task, the robot model (its `[limits.<joint>]` applied) and the files.
#[derive(Debug, Clone)]
pub struct Setup {
    /// The motion taught.
    pub task: Task,
    /// The robot.
    pub model: Model,
    /// The configuration files.
    pub files: RobotFiles,
}

impl Setup {
    /// The shipped robot of `kind`, or with `user` the generic reach and return on the user's.
    pub fn new(kind: TaskKind, user: Option<&UserRobot>) -> Result<Setup, RobotError> {
        let Some(user) = user else {
            let task = Task::new(kind);
            let shipped = Shipped::of(task.robot());
            let model = sim_plant::urdf::parse(shipped.urdf, shipped.robot)?;
            let files = RobotFiles::shipped(&shipped)?;
            return Ok(Setup { task, model, files });
        };
        let urdf = std::fs::read_to_string(&user.urdf).map_err(|source| RobotError::Read {
            path: user.urdf.clone(),
            source,
        })?;
        let mut model = sim_plant::urdf::parse(&urdf, &user.urdf.display().to_string())?;
        let daemon = match &user.config {
            Some(path) => {
                let config = DaemonConfig::load(path, &Overrides::default())?;
                exoteachd::daemon::override_limits(&mut model, &config)?;
                Some(config.file)
            }
            None => None,
        };
        let task = Task::reach_and_return(&model, user.q0.as_deref())?;
        let mass = inertia_diagonal(&model, &task.start());
        let name = user
            .urdf
            .file_name()
            .map_or("robot.urdf".into(), |n| n.to_string_lossy().into_owned());
        let files = RobotFiles::user(&model, &name, urdf, daemon, &mass)?;
        Ok(Setup { task, model, files })
    }
}

/// The parsed configuration files of one run's robot, before the run's changes.
#[derive(Debug, Clone)]
pub struct RobotFiles {
    /// The robot's name.
    pub name: String,
    /// The URDF's file name (it goes to `robots/` beside the configuration files).
    pub urdf_file: String,
    /// The robot description.
    pub urdf: String,
    /// The daemon's configuration.
    pub daemon: FileConfig,
    /// The plant's configuration.
    pub plant: PlantFile,
    /// What was derived rather than configured, for the report.
    pub notes: Vec<String>,
}

impl RobotFiles {
    /// A shipped robot's files.
    pub fn shipped(shipped: &Shipped) -> Result<RobotFiles, ConfigError> {
        Ok(RobotFiles {
            name: shipped.robot.to_string(),
            urdf_file: format!("{}.urdf", shipped.robot),
            urdf: shipped.urdf.to_string(),
            daemon: parse(shipped, "daemon", shipped.daemon)?,
            plant: parse(shipped, "plant", shipped.plant)?,
            notes: Vec::new(),
        })
    }

    /// A user's robot `model` (read from `urdf`, named `urdf_file`) held at `home`: the
    /// exoskeleton's files, with the daemon's configuration `daemon` if given (its gains and
    /// limits), else PD gains derived from the mass matrix's diagonal at `home` ([`GAIN_HZ`]);
    /// the plant integrates with RK4, or semi-implicitly where the model is too stiff for it.
    pub fn user(
        model: &Model,
        urdf_file: &str,
        urdf: String,
        daemon: Option<FileConfig>,
        mass: &[f64],
    ) -> Result<RobotFiles, ConfigError> {
        let mut files = RobotFiles::shipped(&EXO4)?;
        let mut notes = Vec::new();
        files.daemon = match daemon {
            Some(file) => file,
            None => {
                let w = std::f64::consts::TAU * GAIN_HZ;
                let kp: Vec<f64> = mass.iter().map(|m| m * w * w).collect();
                let kd: Vec<f64> = mass.iter().map(|m| 2.0 * m * w).collect();
                notes.push(format!(
                    "gains derived from the mass matrix's diagonal at the home posture ({GAIN_HZ} Hz, \
                     damping ratio 1): kp {kp:.4?} N m/rad, kd {kd:.4?} N m s/rad"
                ));
                let shipped = files.daemon.control;
                files.daemon.control = PidConfig {
                    derivative_cutoff_hz: shipped.derivative_cutoff_hz,
                    model: shipped.model,
                    ..PidConfig::pd(&kp, &kd)
                };
                files.daemon
            }
        };
        files.plant.noise = NoiseFile::default();
        files.plant.encoder = EncoderFile::default();
        let rk4 = SimOptions {
            integrator: Integrator::Rk4,
            ..SimOptions::default()
        };
        if let Err(e @ SimError::TooStiff { .. }) = Simulator::new(model.clone(), rk4) {
            files.plant.integrator = Integrator::SemiImplicitEuler;
            notes.push(format!("the plant integrates semi-implicitly: {e}"));
        }
        files.name = model.name.clone();
        files.urdf_file = urdf_file.to_string();
        files.urdf = urdf;
        files.notes = notes;
        Ok(files)
    }

    /// Where the URDF goes, relative to the configuration files.
    pub fn urdf_path(&self) -> PathBuf {
        Path::new("robots").join(&self.urdf_file)
    }
}

/// What one run changes in the shipped files.
#[derive(Debug, Clone, Copy)]
pub struct Run<'a> {
    /// The private instance.
    pub instance: &'a str,
    /// Its root path.
    pub root: &'a Path,
    /// The clock.
    pub clock: Clock,
    /// The arm's first posture (the task's start).
    pub q0: &'a [f64],
}

/// A shipped file that does not parse, or a configuration that does not print.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The embedded file breaks a rule of its format.
    #[error("the shipped configuration of {robot} ({what}): {source}")]
    Shipped {
        /// The robot.
        robot: &'static str,
        /// `daemon` or `plant`.
        what: &'static str,
        /// The parser's message.
        source: toml::de::Error,
    },
    /// The configuration cannot be written as TOML.
    #[error("the {what} configuration cannot be written: {source}")]
    Write {
        /// `daemon` or `plant`.
        what: &'static str,
        /// The serialiser's message.
        source: toml::ser::Error,
    },
}

/// The daemon's configuration of the run, as TOML.
pub fn daemon(files: &RobotFiles, run: &Run<'_>) -> Result<String, ConfigError> {
    let mut file = files.daemon.clone();
    file.instance = run.instance.to_owned();
    file.data = PathBuf::from("../data");
    file.clock = run.clock;
    file.robot = files.urdf_path();
    file.ipc.root_path = run.root.to_path_buf();
    // Lockstep: the teacher holds the simulation still while the daemon trains (simulated time
    // stops), so the loop must wait for the next state for that long without faulting.
    file.lockstep_timeout_ms = 600_000.0;
    match run.clock {
        // Simulated time gains nothing from real-time priority or locked memory, and a SCHED_FIFO
        // poller yields only to real-time threads: the plant and the teacher would wait behind it.
        Clock::Lockstep => {
            file.realtime.fifo_priority = 0;
            file.realtime.mlockall = false;
        }
        // A machine that is not real-time stalls for tens of milliseconds (a VM's pauses): 100 ms
        // instead of the exoskeleton's 20 ms, so that a stall is not a fault.
        Clock::Realtime => file.safety.watchdog_ms = 100.0,
    }
    written(
        "daemon",
        "exoteachd for `exoteach sim`: the shipped configuration with this run's instance, clock and data",
        &file,
    )
}

/// The plant's configuration of the run, as TOML.
pub fn plant(files: &RobotFiles, run: &Run<'_>) -> Result<String, ConfigError> {
    let mut file = files.plant.clone();
    file.instance = run.instance.to_owned();
    file.urdf = files.urdf_path();
    file.clock = run.clock;
    file.q0 = Some(run.q0.to_vec());
    // Lockstep: the simulated human is in the loop (step k waits for its torque).
    file.wait_for_interaction = run.clock == Clock::Lockstep;
    file.ipc.root_path = run.root.to_path_buf();
    written(
        "plant",
        "exoteach-plant for `exoteach sim`: the shipped configuration with this run's instance, clock and start",
        &file,
    )
}

/// Loads the written daemon configuration `path` as the daemon will and builds its control loop,
/// so that what the daemon would refuse is refused before anything starts; the robot as the
/// daemon sees it (its safety limits: the URDF's velocities times `velocity_scale`).
pub fn check_daemon(path: &Path) -> Result<exoteachd::daemon::Robot, RobotError> {
    let config = DaemonConfig::load(path, &Overrides::default())?;
    Ok(exoteachd::daemon::build_loop(&config)?.1)
}

/// The shipped file `text` (the `what` configuration of `shipped`), parsed.
fn parse<T: DeserializeOwned>(
    shipped: &Shipped,
    what: &'static str,
    text: &str,
) -> Result<T, ConfigError> {
    toml::from_str(text).map_err(|source| ConfigError::Shipped {
        robot: shipped.robot,
        what,
        source,
    })
}

/// `file` as TOML under a comment line saying what it is.
fn written(
    what: &'static str,
    comment: &str,
    file: &impl Serialize,
) -> Result<String, ConfigError> {
    let text = toml::to_string(file).map_err(|source| ConfigError::Write { what, source })?;
    Ok(format!("# {comment} (written by it).\n{text}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use exoteachd::config::{DaemonConfig, Overrides};
    use sim_plant::process::config::PlantConfig;

    fn run(clock: Clock) -> Run<'static> {
        Run {
            instance: "sim1",
            root: Path::new("/tmp/exoteach-sim1"),
            clock,
            q0: &[0.1, -0.2],
        }
    }

    /// What the daemon reads from the written file is the shipped file but for the run's values.
    #[test]
    fn the_daemon_reads_the_shipped_gains_and_the_runs_instance() {
        for shipped in [EXO4, PLANAR2] {
            let text = daemon(
                &RobotFiles::shipped(&shipped).unwrap(),
                &run(Clock::Lockstep),
            )
            .unwrap();
            let at = Path::new("/out/config/exoteachd.toml");
            let written = DaemonConfig::from_str(&text, at, &Overrides::default()).unwrap();
            let original: FileConfig = toml::from_str(shipped.daemon).unwrap();
            assert_eq!(written.instance, "sim1");
            assert_eq!(written.clock, Clock::Lockstep);
            assert_eq!(written.data_dir, Path::new("/out/config/../data"));
            assert_eq!(
                written.robot,
                Path::new(&format!("/out/config/robots/{}.urdf", shipped.robot))
            );
            assert_eq!(written.file.ipc.root_path, Path::new("/tmp/exoteach-sim1"));
            assert_eq!(written.file.control.kp, original.control.kp);
            assert_eq!(written.file.control.kd, original.control.kd);
            assert_eq!(written.file.safety, original.safety);
            assert_eq!(written.file.realtime.fifo_priority, 0);
            assert!(!written.file.realtime.mlockall);
            assert_eq!(written.file.lockstep_timeout_ms, 600_000.0);
            assert_eq!(original.approach, written.file.approach);
        }
        let text = daemon(&RobotFiles::shipped(&EXO4).unwrap(), &run(Clock::Realtime)).unwrap();
        let written: FileConfig = toml::from_str(&text).unwrap();
        assert_eq!(written.safety.watchdog_ms, 100.0);
        assert_eq!(written.realtime.fifo_priority, 80);
        assert_eq!(written.control.kp, vec![400.0, 400.0, 60.0, 150.0]);
    }

    /// The plant reads its robot, start and clock; the rest is the shipped file.
    #[test]
    fn the_plant_reads_the_runs_start_and_clock() {
        let dir = std::env::temp_dir().join(format!("exoteach-sim-config-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("robots")).unwrap();
        std::fs::write(dir.join("robots/planar2.urdf"), PLANAR2.urdf).unwrap();
        let text = plant(
            &RobotFiles::shipped(&PLANAR2).unwrap(),
            &run(Clock::Lockstep),
        )
        .unwrap();
        let file: PlantFile = toml::from_str(&text).unwrap();
        let config = PlantConfig::resolve(file, &dir.join("plant.toml"), None, None).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(config.instance, "sim1");
        assert_eq!(config.clock, Clock::Lockstep);
        assert_eq!(config.q0, vec![0.1, -0.2]);
        assert!(config.wait_for_interaction);
        assert_eq!(config.options.dt, 1e-3);
        assert_eq!(config.root_path, Path::new("/tmp/exoteach-sim1"));
        let realtime: PlantFile = toml::from_str(
            &plant(&RobotFiles::shipped(&EXO4).unwrap(), &run(Clock::Realtime)).unwrap(),
        )
        .unwrap();
        assert!(!realtime.wait_for_interaction);
        assert_eq!(realtime.urdf, Path::new("robots/exo4.urdf"));
    }
}

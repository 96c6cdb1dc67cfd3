//! The daemon's and the plant's configurations of one run: the shipped files (embedded, so that
//! `sim` runs from any folder) with only what `sim` must change.

use std::path::{Path, PathBuf};

use exoteach_control::minjerk::ApproachConfig;
use exoteachd::config::FileConfig;
use serde::Serialize;
use serde::de::DeserializeOwned;
use shared_types::Clock;
use sim_plant::process::config::PlantFile;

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

    /// Where the URDF goes, relative to the configuration files.
    pub fn urdf_path(&self) -> PathBuf {
        PathBuf::from(format!("robots/{}.urdf", self.robot))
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
pub fn daemon(shipped: &Shipped, run: &Run<'_>) -> Result<String, ConfigError> {
    let mut file: FileConfig = parse(shipped, "daemon", shipped.daemon)?;
    file.instance = run.instance.to_owned();
    file.data = PathBuf::from("../data");
    file.clock = run.clock;
    file.robot = shipped.urdf_path();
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

/// The daemon's approach rule in the shipped configuration (a run does not change it).
pub fn approach(shipped: &Shipped) -> Result<ApproachConfig, ConfigError> {
    let file: FileConfig = parse(shipped, "daemon", shipped.daemon)?;
    Ok(file.approach)
}

/// The plant's configuration of the run, as TOML.
pub fn plant(shipped: &Shipped, run: &Run<'_>) -> Result<String, ConfigError> {
    let mut file: PlantFile = parse(shipped, "plant", shipped.plant)?;
    file.instance = run.instance.to_owned();
    file.urdf = shipped.urdf_path();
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
            let text = daemon(&shipped, &run(Clock::Lockstep)).unwrap();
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
            assert_eq!(approach(&shipped).unwrap(), written.file.approach);
        }
        let text = daemon(&EXO4, &run(Clock::Realtime)).unwrap();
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
        let text = plant(&PLANAR2, &run(Clock::Lockstep)).unwrap();
        let file: PlantFile = toml::from_str(&text).unwrap();
        let config = PlantConfig::resolve(file, &dir.join("plant.toml"), None, None).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(config.instance, "sim1");
        assert_eq!(config.clock, Clock::Lockstep);
        assert_eq!(config.q0, vec![0.1, -0.2]);
        assert!(config.wait_for_interaction);
        assert_eq!(config.options.dt, 1e-3);
        assert_eq!(config.root_path, Path::new("/tmp/exoteach-sim1"));
        let realtime: PlantFile =
            toml::from_str(&plant(&EXO4, &run(Clock::Realtime)).unwrap()).unwrap();
        assert!(!realtime.wait_for_interaction);
        assert_eq!(realtime.urdf, Path::new("robots/exo4.urdf"));
    }
}

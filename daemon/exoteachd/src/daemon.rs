//! `exoteachd`: start-up (configuration, robot model, storage, shared memory), the three threads
//! (control loop, requests, training) and the clean shutdown on SIGTERM/SIGINT.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::Ordering;

use shared_types::Clock;
use shared_types::ipc::{Ipc, IpcError, IpcSettings};
use shared_types::services;
use sim_plant::model::{JointKind, Limits, MissingLimit, Model};
use sim_plant::urdf::UrdfError;

use super::config::{ConfigError, DaemonConfig, Overrides};
use super::loop_thread::{self, LoopOptions, LoopShared};
use super::ports::open_ipc;
use super::requests::{RequestSetup, Requests, connect};
use super::skills::SkillBook;
use super::storage::StorageError;
use super::training::TrainerError;
use exoteach_control::control_loop::{ControlLoop, LoopSetup};
use exoteach_control::minjerk::{MinJerk, MinJerkError};
use exoteach_control::pid::{Gains, GainsError, Pid};
use exoteach_control::safety::{LimitsError, SafetyLimits, joint_limits};
use exoteach_learn::limits::JointRange;

/// The name of the daemon's main node: one live node of this name per instance.
const DAEMON_NODE: &str = "exoteachd";

/// The arguments of `exoteachd`.
#[derive(Debug, clap::Parser)]
#[command(name = "exoteachd", version, about = "The exoteach control daemon.")]
pub struct Args {
    /// The configuration file (TOML).
    #[arg(long)]
    pub config: PathBuf,
    /// The instance (service prefix); overrides the file.
    #[arg(long)]
    pub instance: Option<String>,
    /// The data folder (demonstrations and skills); overrides the file.
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// The clock; overrides the file.
    #[arg(long, value_enum)]
    pub clock: Option<Clock>,
}

/// The robot as the request thread needs it.
pub struct Robot {
    /// Joint names in URDF order.
    pub joints: Vec<String>,
    /// Their position ranges.
    pub ranges: Vec<JointRange>,
    /// The safety limits (soft position limits, velocity limits) a skill is checked against.
    pub limits: SafetyLimits,
}

/// Each joint's position range as the learner takes it (training clamps to it), from the robot
/// model's limits (a continuous joint's is unbounded); a joint without one is an error naming it.
pub fn joint_ranges(model: &Model) -> Result<Vec<JointRange>, MissingLimit> {
    model
        .joints()
        .iter()
        .map(|joint| {
            let range = joint.position_range().ok_or_else(|| MissingLimit {
                joint: joint.name.clone(),
                what: sim_plant::model::LimitKind::Position,
            })?;
            Ok(JointRange {
                name: joint.name.clone(),
                lower: range.lower,
                upper: range.upper,
            })
        })
        .collect()
}

/// A configuration that does not fit its robot model; each names the configuration file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BuildError {
    /// The robot model cannot be loaded.
    #[error("{}: field `robot`: {source}", file.display())]
    Robot {
        /// The configuration file.
        file: PathBuf,
        /// Why.
        source: UrdfError,
    },
    /// A `[limits.<joint>]` table does not fit the robot.
    #[error("{}: field `limits.{joint}`: {rule}", file.display())]
    LimitOverride {
        /// The configuration file.
        file: PathBuf,
        /// The joint named.
        joint: String,
        /// The rule broken.
        rule: String,
    },
    /// The safety limits are unusable.
    #[error("{}: {source}", file.display())]
    Limits {
        /// The configuration file.
        file: PathBuf,
        /// Why.
        source: LimitsError,
    },
    /// The gains are unusable.
    #[error("{}: {source}", file.display())]
    Gains {
        /// The configuration file.
        file: PathBuf,
        /// Why.
        source: GainsError,
    },
    /// The approach settings are unusable.
    #[error("{}: {source}", file.display())]
    Approach {
        /// The configuration file.
        file: PathBuf,
        /// Why.
        source: MinJerkError,
    },
}

/// Overlays the configuration's `[limits.<joint>]` tables on the robot model's limits.
pub fn override_limits(model: &mut Model, config: &DaemonConfig) -> Result<(), BuildError> {
    for (joint, given) in &config.file.limits {
        let refuse = |rule: String| BuildError::LimitOverride {
            file: config.source.clone(),
            joint: joint.clone(),
            rule,
        };
        // Checked when the configuration was read.
        let limits = given.joint_limits().map_err(|e| refuse(e.to_string()))?;
        let kind = model
            .joints()
            .iter()
            .find(|j| &j.name == joint)
            .map(|j| j.kind);
        if kind == Some(JointKind::Continuous) && limits.position.is_some() {
            return Err(refuse(
                "a continuous joint has no position limits (leave out lower and upper)".into(),
            ));
        }
        if !model.override_limits(joint, &limits) {
            return Err(refuse(format!(
                "not a moving joint of the robot (its joints: {})",
                model.joint_names().join(", ")
            )));
        }
    }
    Ok(())
}

/// Configures the control loop from a checked configuration: loads the robot model and validates
/// the gains and safety limits against it (errors name the file and field). The loop has no
/// teach recording: the request thread lends one when teaching starts (docs/decisions.md, Memory).
pub fn build_loop(config: &DaemonConfig) -> Result<(ControlLoop, Robot), BuildError> {
    let file = || config.source.clone();
    let mut model =
        sim_plant::urdf::from_file(&config.robot).map_err(|source| BuildError::Robot {
            file: file(),
            source,
        })?;
    override_limits(&mut model, config)?;
    let joints: Vec<String> = model.joint_names().to_vec();
    let limits = joint_limits(&model).map_err(|source| BuildError::Limits {
        file: file(),
        source,
    })?;
    let safety =
        SafetyLimits::new(&limits, &config.file.safety).map_err(|source| BuildError::Limits {
            file: file(),
            source,
        })?;
    let effort: Vec<f64> = limits.iter().map(|l| l.effort).collect();
    let gains = Gains::new(&config.file.control, &effort).map_err(|source| BuildError::Gains {
        file: file(),
        source,
    })?;
    // A dry run of the approach checks its configuration now rather than at the first play.
    let velocity: Vec<f64> = limits.iter().map(|l| l.velocity).collect();
    let rest: Vec<f64> = limits.iter().map(Limits::middle).collect();
    MinJerk::approach(&rest, &rest, &velocity, &config.file.approach).map_err(|source| {
        BuildError::Approach {
            file: file(),
            source,
        }
    })?;
    let ranges = joint_ranges(&model).map_err(|source| BuildError::Limits {
        file: file(),
        source: source.into(),
    })?;
    let core = ControlLoop::new(
        LoopSetup {
            model,
            limits: safety,
            pid: Pid::new(gains),
            model_torque: config.file.control.model,
            approach: config.file.approach,
            idle: config.file.idle,
            follow: config.file.play,
        },
        0,
    );
    Ok((
        core,
        Robot {
            joints,
            ranges,
            limits: safety,
        },
    ))
}

/// Why the daemon could not start, or stopped on an error.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// The configuration file is unusable.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The configuration does not fit the robot.
    #[error(transparent)]
    Build(#[from] BuildError),
    /// The stop signals cannot be caught.
    #[error(transparent)]
    Signals(#[from] shared_types::signals::SignalError),
    /// The shared-memory settings of the configuration file are unusable.
    #[error("{}: {source}", file.display())]
    Settings {
        /// The configuration file.
        file: PathBuf,
        /// Why.
        source: IpcError,
    },
    /// Shared memory failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// Another daemon serves the instance.
    #[error(
        "another exoteachd runs instance {instance:?} (pid {}); stop it first or choose another instance",
        pids.iter().map(u32::to_string).collect::<Vec<_>>().join(", ")
    )]
    AnotherDaemon {
        /// The instance.
        instance: String,
        /// The other daemon's process ids.
        pids: Vec<u32>,
    },
    /// The data folder cannot be opened.
    #[error(transparent)]
    Storage(#[from] StorageError),
    /// The emergency stop's socket cannot be served.
    #[error(transparent)]
    Estop(#[from] super::estop::EstopError),
    /// The training worker cannot start.
    #[error(transparent)]
    Trainer(#[from] TrainerError),
    /// The control thread cannot start.
    #[error("cannot start the control thread: {0}")]
    Spawn(std::io::Error),
    /// The control thread ended before it was set up.
    #[error("the control thread stopped while starting")]
    LoopStart,
    /// The control thread panicked.
    #[error("the control thread panicked")]
    LoopPanic,
}

/// Runs the daemon until SIGTERM or SIGINT.
pub fn run(args: Args) -> Result<(), RunError> {
    let overrides = Overrides {
        instance: args.instance,
        data: args.data,
        clock: args.clock,
    };
    let config = DaemonConfig::load(&args.config, &overrides)?;
    let (core, robot) = build_loop(&config)?;
    let Robot {
        joints,
        ranges,
        limits,
    } = robot;

    shared_types::signals::catch_stop().map_err(RunError::Signals)?;
    let settings = IpcSettings::new(&config.instance, config.file.ipc.root_path.clone()).map_err(
        |source| RunError::Settings {
            file: config.source.clone(),
            source,
        },
    )?;
    // Nothing another user could have made or could change: the root path, the folders above
    // it and every file of the instance (docs/safety.md, "Trust boundary").
    let ipc = Ipc::new_checked(&settings, DAEMON_NODE)?;
    let cleanup = ipc.cleanup_dead_nodes();
    if cleanup.cleaned > 0 || cleanup.failed > 0 {
        tracing::warn!(
            "removed the shared memory of {} dead process(es) of instance {:?} \
             ({} could not be removed)",
            cleanup.cleaned,
            config.instance,
            cleanup.failed
        );
    }
    // A live daemon keeps its node; a crashed one's was cleaned just now. Checking after creating
    // our own node means two daemons starting together see each other (both refuse rather than
    // both run).
    let live = ipc.live_nodes_named(DAEMON_NODE)?;
    if !live.is_empty() {
        return Err(RunError::AnotherDaemon {
            instance: config.instance.clone(),
            pids: live,
        });
    }
    // The daemon creates every service, or opens it with the same QoS when a plant or client
    // that outlived a crashed daemon still holds it; the plant and clients only open them.
    let services = (
        ipc.open_or_create_plant_state(services::PLANT_STATE_QOS)?,
        ipc.open_or_create_plant_command(services::PLANT_COMMAND_QOS)?,
        ipc.open_or_create_plant_interaction(services::PLANT_INTERACTION_QOS)?,
        ipc.open_or_create_control()?,
        ipc.open_or_create_demos()?,
        ipc.open_or_create_status(services::STATUS_QOS)?,
        ipc.open_or_create_tracking(services::tracking_qos(config.clock))?,
    );
    ipc.check_files()?;

    // Only the daemon that owns the instance's services touches its data folder.
    let (book, problems) = SkillBook::open(
        &config.data_dir,
        &joints,
        limits,
        config.file.storage,
        config.file.play.spread_floor_rad,
    )?;
    for problem in &problems {
        tracing::warn!("{problem}");
    }
    let (queues, request_queues) = connect();
    let shared = Arc::new(LoopShared::default());
    let options = LoopOptions {
        clock: config.clock,
        period_ns: config.period_ns(),
        lockstep_timeout_ns: (config.file.lockstep_timeout_ms * 1e6) as u64,
        realtime: config.file.realtime.clone(),
    };
    let (rt_out, rt_in) = std::sync::mpsc::channel();
    let loop_shared = Arc::clone(&shared);
    let loop_settings = settings.clone();
    let control = std::thread::Builder::new()
        .name("exoteachd-loop".into())
        .stack_size(shared_types::rt::LOOP_STACK_BYTES)
        .spawn(move || {
            let open = || open_ipc(&loop_settings);
            loop_thread::run(core, queues, loop_shared, options, open, |report| {
                let _ = rt_out.send(report);
            })
        })
        .map_err(RunError::Spawn)?;
    let report = rt_in.recv().map_err(|_| RunError::LoopStart)?;
    let estop_path = shared_types::runtime::estop_socket(settings.root_path(), &config.instance);
    let estop = super::estop::serve(&estop_path, Arc::clone(&shared))?;
    if let Some(warning) = &report.warning {
        tracing::warn!("{warning}");
    }
    tracing::info!(
        "instance {:?}, {} clock at {} Hz, {} joints, {} skill(s), data {}",
        config.instance,
        config.clock,
        config.file.rate_hz,
        joints.len(),
        book.names().len(),
        config.data_dir.display()
    );
    let mut requests = Requests::new(
        RequestSetup {
            ipc: settings.clone(),
            joints,
            ranges,
            learn: config.file.learn.clone(),
            clock: config.clock,
            fifo: report.fifo,
            teach_capacity: config.teach_capacity(),
            play: config.file.play,
        },
        request_queues,
        Arc::clone(&shared),
        book,
    )?;
    // Every service exists and the loop runs: tell systemd (Type=notify), where it asks.
    if let Err(e) = super::notify::ready() {
        tracing::warn!("{e}");
    }
    // The request thread is this one: it runs until a signal or the loop's end.
    let served = requests.run(shared_types::signals::stop_flag(), &control);
    if let Err(e) = super::notify::stopping() {
        tracing::warn!("{e}");
    }
    shared.stop.store(true, Ordering::SeqCst);
    let looped = control.join().map_err(|_| RunError::LoopPanic)?;
    drop(requests);
    drop(estop);
    drop(services);
    // The last process of the instance also removes iceoryx2's global segment.
    ipc.close();
    tracing::info!("stopped");
    served.and(looped).map_err(RunError::from)
}

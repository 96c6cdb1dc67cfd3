//! `exoteachd`: start-up (configuration, robot model, storage, shared memory), the three threads
//! (control loop, requests, training) and the clean shutdown on SIGTERM/SIGINT.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::Ordering;

use shared_types::ipc::{Ipc, IpcError, IpcSettings};

/// The name of the daemon's main node: one live node of this name per instance.
const DAEMON_NODE: &str = "exoteachd";
use sim_plant::model::Model;

use super::config::{DaemonConfig, Overrides};
use super::loop_thread::{self, LoopOptions, LoopShared};
use super::ports::open_ipc;
use super::requests::{RequestSetup, Requests, connect};
use super::skills::SkillBook;
use exoteach_control::control_loop::{ControlLoop, LoopSetup};
use exoteach_control::minjerk::MinJerk;
use exoteach_control::pid::{Gains, Pid};
use exoteach_control::safety::{SafetyLimits, joint_limits};
use exoteach_learn::limits::JointRange;
use shared_types::Clock;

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
}

/// Each joint's position range as the learner takes it (training clamps to it), from the robot
/// model's limits.
pub fn joint_ranges(model: &Model) -> Vec<JointRange> {
    model
        .joints()
        .iter()
        .map(|joint| JointRange {
            name: joint.name.clone(),
            lower: joint.limits.lower,
            upper: joint.limits.upper,
        })
        .collect()
}

/// Configures the control loop from a checked configuration: loads the robot model, validates
/// the gains and safety limits against it (errors name the file and field) and preallocates
/// the teach recording.
pub fn build_loop(config: &DaemonConfig) -> Result<(ControlLoop, Robot), String> {
    let source = config.source.display().to_string();
    let model = Model::from_urdf_file(&config.robot)
        .map_err(|e| format!("{source}: field `robot`: {e}"))?;
    let joints: Vec<String> = model.joint_names().to_vec();
    let limits = joint_limits(&model);
    let safety =
        SafetyLimits::new(&limits, &config.file.safety).map_err(|e| format!("{source}: {e}"))?;
    let effort: Vec<f64> = limits.iter().map(|l| l.effort).collect();
    let gains = Gains::new(&config.file.control, &effort).map_err(|e| format!("{source}: {e}"))?;
    // A dry run of the approach checks its configuration now rather than at the first play.
    let velocity: Vec<f64> = limits.iter().map(|l| l.velocity).collect();
    let rest: Vec<f64> = limits.iter().map(|l| 0.5 * (l.lower + l.upper)).collect();
    MinJerk::approach(&rest, &rest, &velocity, &config.file.approach)
        .map_err(|e| format!("{source}: {e}"))?;
    let ranges = joint_ranges(&model);
    let core = ControlLoop::new(
        LoopSetup {
            model,
            limits: safety,
            pid: Pid::new(gains),
            model_torque: config.file.control.model,
            approach: config.file.approach,
            idle: config.file.idle,
        },
        config.teach_capacity(),
    );
    Ok((core, Robot { joints, ranges }))
}

/// Runs the daemon until SIGTERM or SIGINT; the error is the message for the user.
pub fn run(args: Args) -> Result<(), String> {
    let overrides = Overrides {
        instance: args.instance,
        data: args.data,
        clock: args.clock,
    };
    let config = DaemonConfig::load(&args.config, &overrides).map_err(|e| e.to_string())?;
    let source = config.source.display().to_string();
    let (core, robot) = build_loop(&config)?;
    let Robot { joints, ranges } = robot;

    shared_types::signals::catch_stop()?;
    let settings = IpcSettings::new(&config.instance, config.file.ipc.root_path.clone())
        .map_err(|e| format!("{source}: {e}"))?;
    let ipc = Ipc::new(&settings, DAEMON_NODE).map_err(|e| e.to_string())?;
    let cleanup = ipc.cleanup_dead_nodes();
    if cleanup.cleaned > 0 || cleanup.failed > 0 {
        eprintln!(
            "exoteachd: removed the shared memory of {} dead process(es) of instance {:?} \
             ({} could not be removed)",
            cleanup.cleaned, config.instance, cleanup.failed
        );
    }
    // A live daemon keeps its node; a crashed one's was cleaned just now. Checking after creating
    // our own node means two daemons starting together see each other (both refuse rather than
    // both run).
    let live = ipc
        .live_nodes_named(DAEMON_NODE)
        .map_err(|e| e.to_string())?;
    if !live.is_empty() {
        return Err(format!(
            "another exoteachd runs instance {:?} (pid {}); stop it first or choose another instance",
            config.instance,
            live.iter()
                .map(u32::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    // The daemon creates every service, or opens it with the same QoS when a plant or client
    // that outlived a crashed daemon still holds it; the plant and clients only open them.
    let text = |e: IpcError| e.to_string();
    let services = (
        ipc.open_or_create_plant_state().map_err(text)?,
        ipc.open_or_create_plant_command().map_err(text)?,
        ipc.open_or_create_plant_interaction().map_err(text)?,
        ipc.open_or_create_control().map_err(text)?,
        ipc.open_or_create_demos().map_err(text)?,
        ipc.open_or_create_status().map_err(text)?,
        ipc.open_or_create_tracking().map_err(text)?,
    );

    // Only the daemon that owns the instance's services touches its data folder.
    let (book, problems) = SkillBook::open(&config.data_dir, &joints).map_err(|e| e.to_string())?;
    for problem in &problems {
        eprintln!("exoteachd: {problem}");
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
        .spawn(move || {
            let open = || open_ipc(&loop_settings);
            loop_thread::run(core, queues, loop_shared, options, open, |report| {
                let _ = rt_out.send(report);
            })
        })
        .map_err(|e| format!("cannot start the control thread: {e}"))?;
    let report = rt_in
        .recv()
        .map_err(|_| "the control thread stopped while starting".to_string())?;
    if let Some(warning) = &report.warning {
        eprintln!("exoteachd: warning: {warning}");
    }
    eprintln!(
        "exoteachd: instance {:?}, {} clock at {} Hz, {} joints, {} skill(s), data {}",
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
        },
        request_queues,
        Arc::clone(&shared),
        book,
    )?;
    // Every service exists and the loop runs: tell systemd (Type=notify), where it asks.
    if let Err(e) = super::notify::ready() {
        eprintln!("exoteachd: warning: {e}");
    }
    // The request thread is this one: it runs until a signal or the loop's end.
    let served = requests.run(shared_types::signals::stop_flag(), &control);
    if let Err(e) = super::notify::stopping() {
        eprintln!("exoteachd: warning: {e}");
    }
    shared.stop.store(true, Ordering::SeqCst);
    let looped = control
        .join()
        .map_err(|_| "the control thread panicked".to_string())?
        .map_err(|e| e.to_string());
    drop(requests);
    drop(services);
    // The last process of the instance also removes iceoryx2's global segment.
    ipc.close();
    eprintln!("exoteachd: stopped");
    served.and(looped)
}

//! One `exoteach sim` run from start to end: the output folder, the private instance, the
//! configuration of the children, the children themselves, the session, the clean stop, and what
//! is written afterwards (tracking log, plots, report, summary).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use exoteach_client::Client;
use shared_types::ipc::{IpcSettings, instance_files, remove_instance_files};
use shared_types::{Clock, MAX_JOINTS, Mode, TrackingSample};

use exoteach_control::Motion as ControlMotion;
use exoteach_control::pid::{Gains, GainsError, Pid, PidConfig};
use exoteach_learn::demo::{Demo, DemoError};
use exoteach_learn::skill::{Skill, SkillError};
use exoteach_learn::trajectory::{Trajectory, TrajectoryError};

use sim_plant::data::Data;
use sim_plant::kinematics::tip_position;
use sim_plant::model::Model;
use sim_plant::rnea::rnea;
use sim_plant::simulator::{SimOptions, Simulator, State};

use super::children::{ChildError, Supervisor, catch_stop_signals, sibling};
use super::config::{self, ConfigError, RobotError, Run, Setup, UserRobot};
use super::link::{
    ANSWER_TIMEOUT, Daemon, Hand, Outcome, SessionError, private_instance, run_lockstep,
    run_realtime,
};
use super::metrics::{Errors, Motion, digest, normalised_mean, normalised_rms};
use super::patient::{PatientPlan, PatientSummary};
use super::patient_report::{patient_csv, patient_figure, patient_section};
use super::plots::{PlotData, Track, hand_figure, joints_figure};
use super::report::{CycleCost, DemoNote, Report, Summary};
use super::script::{PatientSetup, Script, SkillSource};
use super::task::{Task, TaskKind};

/// Control period, s.
const DT: f64 = 1e-3;

/// What to run.
#[derive(Debug, Clone)]
pub struct Options {
    /// The task (which also picks the robot).
    pub task: TaskKind,
    /// A robot of the user's instead of the task's (`--urdf`): the generic reach and return.
    pub user_robot: Option<UserRobot>,
    /// Number of demonstrations.
    pub demos: usize,
    /// The clock.
    pub clock: Clock,
    /// The output folder.
    pub out: PathBuf,
    /// The seed of the teacher's variations.
    pub seed: u64,
    /// The command line, for the report.
    pub command_line: String,
    /// After the teacher's playback, play the skill to this patient (fixed pace, then follow).
    pub patient: Option<PatientPlan>,
}

/// Why a run failed; the message says what to do.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// The session stopped early.
    #[error(transparent)]
    Session(#[from] SessionError),
    /// A child could not be started or stopped.
    #[error(transparent)]
    Child(#[from] ChildError),
    /// The configuration of the children could not be made.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The robot cannot be run.
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// The output folder already holds something.
    #[error(
        "{} exists and is not empty: give a new folder with --out (nothing was changed)",
        path.display()
    )]
    OutNotEmpty {
        /// The folder.
        path: PathBuf,
    },
    /// A file or folder could not be read or written.
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        /// `read`, `write` or `create`.
        action: &'static str,
        /// The file or folder.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The instance's shared memory could not be removed.
    #[error("cannot remove the shared memory of {instance}: {source}")]
    Cleanup {
        /// The instance.
        instance: String,
        /// Why.
        source: std::io::Error,
    },
    /// A stored demonstration does not read back.
    #[error(transparent)]
    Demo(#[from] DemoError),
    /// The trained skill does not read back.
    #[error(transparent)]
    Skill(#[from] SkillError),
    /// The skill's trajectory cannot be built.
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    /// The cost measurement's simulator could not be made.
    #[error(transparent)]
    Simulator(#[from] sim_plant::simulator::SimError),
    /// The robot description leaves out a limit the gains need.
    #[error(transparent)]
    Limits(#[from] sim_plant::model::MissingLimit),
    /// The cost measurement's gains are refused.
    #[error(transparent)]
    Gains(#[from] GainsError),
}

impl From<shared_types::ipc::IpcError> for SimError {
    fn from(error: shared_types::ipc::IpcError) -> Self {
        SimError::Session(error.into())
    }
}

impl From<exoteach_client::ClientError> for SimError {
    fn from(error: exoteach_client::ClientError) -> Self {
        SimError::Session(error.into())
    }
}

/// The error of `action` on `path`.
fn io(action: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> SimError {
    let path = path.to_path_buf();
    move |source| SimError::Io {
        action,
        path,
        source,
    }
}

/// How to start a child: its own program, next to this one.
struct Program {
    command: Command,
    how: String,
}

fn program(name: &str) -> Result<Program, ChildError> {
    let path = sibling(name)?;
    Ok(Program {
        command: Command::new(&path),
        how: format!("{name}: {}", path.display()),
    })
}

/// Removes the instance's files and root folder when dropped (after the children stopped).
struct InstanceFiles(IpcSettings);

impl Drop for InstanceFiles {
    fn drop(&mut self) {
        let _ = remove_instance_files(&self.0);
        let _ = std::fs::remove_dir_all(self.0.root_path());
    }
}

fn write(path: &Path, text: &str) -> Result<(), SimError> {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(io("create", parent))?;
    }
    std::fs::write(path, text).map_err(io("write", path))
}

/// The output folder: created, or accepted if it exists and is empty.
fn prepare_out(out: &Path) -> Result<(), SimError> {
    if out.exists() {
        let mut entries = std::fs::read_dir(out).map_err(io("read", out))?;
        if entries.next().is_some() {
            return Err(SimError::OutNotEmpty {
                path: out.to_path_buf(),
            });
        }
    }
    std::fs::create_dir_all(out).map_err(io("create", out))
}

fn announce(children: &Supervisor, name: &str) {
    if let Some(pid) = children.pid(name) {
        tracing::info!("exoteach sim: started {name} (pid {pid})");
    }
}

/// Runs `sim` and returns its summary (the caller prints it last).
pub fn run(options: &Options) -> Result<Summary, SimError> {
    let wall = Instant::now();
    let Setup { task, model, files } = Setup::new(options.task, options.user_robot.as_ref())?;
    let robot = task.robot();
    let skill = options.task.to_string();
    let out = &options.out;
    prepare_out(out)?;
    let config_dir = out.join("config");
    write(&config_dir.join(files.urdf_path()), &files.urdf)?;
    let ipc = private_instance()?;
    let _files = InstanceFiles(ipc.clone());
    let run = Run {
        instance: ipc.instance(),
        root: ipc.root_path(),
        clock: options.clock,
        q0: &task.start(),
    };
    let daemon_toml = config_dir.join("exoteachd.toml");
    let plant_toml = config_dir.join("exoteach-plant.toml");
    write(&daemon_toml, &config::daemon(&files, &run)?)?;
    write(&plant_toml, &config::plant(&files, &run)?)?;
    // The daemon's own checks (limits, gains) before any child starts.
    let daemon_robot = config::check_daemon(&daemon_toml)?;
    catch_stop_signals()?;
    shared_types::time::set_timer_slack(1_000);

    let mut notes = files.notes.clone();
    let mut children = Supervisor::new();
    let logs = out.join("logs");
    std::fs::create_dir_all(&logs).map_err(io("create", &logs))?;
    let mut daemon = program("exoteachd")?;
    daemon.command.arg("--config").arg(&daemon_toml);
    notes.push(format!("ran {}", daemon.how));
    children.spawn("exoteachd", daemon.command, &logs.join("exoteachd.log"))?;
    announce(&children, "exoteachd");
    let client = Client::builder(ipc.clone())
        .node_name("exoteach-sim")
        .timeout(ANSWER_TIMEOUT)
        .create()?;
    tracing::info!(
        "exoteach sim: starting the daemon and the plant ({robot}, {} clock)",
        options.clock.name()
    );
    let mut link = Daemon::connect(client, &skill, &mut children)?;
    // Before the plant starts, so that the teacher sees its first state.
    let hand = Hand::open(link.node())?;
    let mut plant = program("exoteach-plant")?;
    plant.command.arg("run").arg("--config").arg(&plant_toml);
    notes.push(format!("ran {}", plant.how));
    children.spawn(
        "exoteach-plant",
        plant.command,
        &logs.join("exoteach-plant.log"),
    )?;
    announce(&children, "exoteach-plant");

    let mut script = Script::new(task.clone(), options.demos, options.seed, DT);
    if let Some(plan) = options.patient {
        let (data, name) = (out.join("data"), skill.clone());
        script = script.with_patient(PatientSetup {
            plan,
            seed: options.seed,
            approach: files.daemon.approach,
            // The limits the daemon's approach is timed by.
            velocity: daemon_robot.limits.velocity()[..task.n_joints()].to_vec(),
            skill: SkillSource(Box::new(move || {
                trained(&data, &name)
                    .map(|(_, trajectory)| trajectory)
                    .map_err(|e| e.to_string())
            })),
        });
    }
    let mut progress = |p: &str| tracing::info!("exoteach sim: {p}");
    let outcome = match options.clock {
        Clock::Lockstep => {
            run_lockstep(&mut script, &mut link, &hand, &mut children, &mut progress)?
        }
        Clock::Realtime => run_realtime(
            &mut script,
            &mut link,
            &hand,
            Duration::from_secs_f64(DT),
            &mut children,
            &mut progress,
        )?,
    };
    tracing::info!("exoteach sim: stopping");
    drop(hand);
    drop(link);
    for (name, how) in children.stop_all(Duration::from_secs(5)) {
        if how != "exited with code 0" {
            notes.push(format!("{name} {how} when asked to stop"));
        }
    }
    remove_instance_files(&ipc).map_err(|source| SimError::Cleanup {
        instance: ipc.instance().to_owned(),
        source,
    })?;
    let left = instance_files(&ipc);
    if !left.is_empty() {
        notes.push(format!("files left behind: {left:?}"));
    }

    tracing::info!("exoteach sim: writing {}", out.display());
    finish(options, &task, &model, &script, &outcome, notes, wall)
}

/// The tracking log: one row per playback cycle, every value at full precision.
pub fn tracking_csv(joints: &[String], samples: &[TrackingSample]) -> String {
    let n = joints.len();
    let mut out = String::from("cycle,t,mode");
    for field in ["q_des", "q", "dq_des", "dq", "tau"] {
        for joint in joints {
            let _ = write!(out, ",{joint}.{field}");
        }
    }
    out.push('\n');
    for s in samples {
        let mode = Mode::try_from(s.mode).map_or("unknown", |m| m.name());
        let (seconds, nanos) = (s.sim_time_ns / 1_000_000_000, s.sim_time_ns % 1_000_000_000);
        let _ = write!(out, "{},{seconds}.{nanos:09},{mode}", s.seq);
        for values in [&s.q_des, &s.q, &s.dq_des, &s.dq, &s.tau] {
            for v in &values[..n] {
                let _ = write!(out, ",{v:?}");
            }
        }
        out.push('\n');
    }
    out
}

/// The skill the daemon trained and its trajectory.
fn trained(data: &Path, skill_name: &str) -> Result<(Skill, Trajectory), SimError> {
    let skill_path = data.join("skills").join(format!("{skill_name}.toml"));
    let text = std::fs::read_to_string(&skill_path).map_err(io("read", &skill_path))?;
    let skill = Skill::from_toml_str(&text, &skill_path.display().to_string())?;
    let trajectory = Trajectory::from_skill(&skill, None)?;
    Ok((skill, trajectory))
}

/// The demonstrations the daemon stored, in the order of their numbers.
fn stored_demos(data: &Path, skill: &str) -> Result<Vec<Demo>, SimError> {
    let folder = data.join("demos").join(skill);
    let entries = std::fs::read_dir(&folder).map_err(io("read", &folder))?;
    let mut files: Vec<(u64, PathBuf)> = entries
        .flatten()
        .map(|e| e.path())
        .filter_map(|p| {
            let n = p.file_stem()?.to_str()?.parse().ok()?;
            (p.extension()? == "csv").then_some((n, p))
        })
        .collect();
    files.sort();
    Ok(files
        .iter()
        .map(|(_, p)| Demo::read_csv(p))
        .collect::<Result<_, _>>()?)
}

/// A demonstration's samples as rows, over `range`.
fn rows(demo: &Demo, range: std::ops::RangeInclusive<usize>) -> Track {
    let n = demo.joints().len();
    let t0 = demo.t()[*range.start()];
    Track {
        t: demo.t()[range.clone()].iter().map(|t| t - t0).collect(),
        q: range
            .map(|l| (0..n).map(|i| demo.q(i)[l]).collect())
            .collect(),
    }
}

/// Median over a few batches of the time of `f`, in microseconds per call.
fn time_per_call(calls: usize, mut f: impl FnMut(usize)) -> f64 {
    let mut batches: Vec<f64> = (0..7)
        .map(|_| {
            let started = Instant::now();
            for i in 0..calls {
                f(i);
            }
            started.elapsed().as_secs_f64() * 1e6 / calls as f64
        })
        .collect();
    batches.sort_by(f64::total_cmp);
    batches[batches.len() / 2]
}

/// What one cycle's computation costs, measured here on the same model, us.
struct Computation {
    /// One plant step (RK4, friction, limits).
    dynamics_us: f64,
    /// The controller's work (q*(t), inverse dynamics, PD).
    control_us: f64,
}

/// The computation of one cycle, measured on `model` along `trajectory`.
fn computation_costs(
    model: &Model,
    trajectory: &Trajectory,
    start: &[f64],
) -> Result<Computation, SimError> {
    let n = model.nv();
    let mut simulator = Simulator::new(model.clone(), SimOptions::default())?;
    let mut state = State::at_rest(start.to_vec());
    let tau = vec![0.0; n];
    let dynamics = time_per_call(500, |_| {
        let _ = simulator.step(&mut state, &tau);
    });
    let effort: Vec<f64> = model.complete_limits()?.iter().map(|l| l.effort).collect();
    let gains = Gains::new(&PidConfig::pd(&vec![100.0; n], &vec![5.0; n]), &effort)?;
    let mut pid = Pid::new(gains);
    let mut data = Data::new(model);
    let (mut q, mut dq, mut ddq) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
    let mut out = [0.0; MAX_JOINTS];
    let duration = trajectory.duration();
    let control = time_per_call(2000, |i| {
        trajectory.evaluate(
            i as f64 * 1e-3 % duration,
            &mut q[..n],
            &mut dq[..n],
            &mut ddq[..n],
        );
        let mut feed = [0.0; MAX_JOINTS];
        feed[..n].copy_from_slice(rnea(model, &mut data, &q[..n], &dq[..n], &ddq[..n]));
        let reference = ControlMotion { q, dq };
        pid.update(&reference, &reference, &feed, 1e-3, &mut out);
    });
    Ok(Computation {
        dynamics_us: dynamics,
        control_us: control,
    })
}

fn finish(
    options: &Options,
    task: &Task,
    model: &Model,
    script: &Script,
    outcome: &Outcome,
    mut notes: Vec<String>,
    wall: Instant,
) -> Result<Summary, SimError> {
    let out = &options.out;
    let skill_name = options.task.to_string();
    let data = out.join("data");
    let joints = &task.joints;
    let n = joints.len();
    let robot = task.robot();

    // The teacher's playback, then the patient's (recorded from their first cycles on).
    let patient = script.patient();
    let patient_from = patient
        .and_then(|(playbacks, _)| playbacks.first())
        .map_or(u64::MAX, |p| p.from);
    let split = outcome
        .tracking
        .partition_point(|s| s.state_seq < patient_from);
    let (teacher, patient_samples) = outcome.tracking.split_at(split);

    // The tracking log and its digest.
    let csv = tracking_csv(joints, teacher);
    write(&out.join("tracking.csv"), &csv)?;
    let log_digest = digest(csv.as_bytes());
    let mut tracking = Errors::default();
    for s in teacher {
        for j in 0..n {
            tracking.add(s.q_des[j] - s.q[j]);
        }
    }

    // The skill, its trajectory and the demonstrations it was trained on, trimmed as it did.
    let (skill, trajectory) = trained(&data, &skill_name)?;
    let demos = stored_demos(&data, &skill_name)?;
    let mut trimmed = Vec::new();
    for record in &skill.demos {
        let Some(demo) = demos.iter().find(|d| d.sha256() == record.sha256) else {
            notes.push(format!(
                "the skill's demonstration {} is not among the stored ones",
                record.source
            ));
            continue;
        };
        let [first, last] = record.trimmed;
        trimmed.push(rows(demo, first..=last.min(demo.len() - 1)));
    }
    let motions: Vec<Motion<'_>> = trimmed
        .iter()
        .map(|d| Motion { t: &d.t, q: &d.q })
        .collect();
    let duration = trajectory.duration();
    let (mut dq, mut ddq) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
    let generated_vs_demos = normalised_rms(&motions, 501, &mut |u, q| {
        trajectory.evaluate(u * duration, q, &mut dq[..n], &mut ddq[..n])
    });
    let mean_vs_demos = normalised_rms(&motions, 501, &mut |u, q| normalised_mean(&motions, u, q));

    // The figures: the tracked part of the playback is its last `duration` seconds (the
    // approach comes before).
    let steps = (duration / DT).round() as usize;
    let generated = Track {
        t: (0..=steps).map(|i| i as f64 * DT).collect(),
        q: (0..=steps)
            .map(|i| {
                let mut q = vec![0.0; n];
                trajectory.evaluate(i as f64 * DT, &mut q, &mut dq[..n], &mut ddq[..n]);
                q
            })
            .collect(),
    };
    let played = &teacher[teacher.len().saturating_sub(steps + 1)..];
    let tracked = Track {
        t: (0..played.len()).map(|i| i as f64 * DT).collect(),
        q: played.iter().map(|s| s.q[..n].to_vec()).collect(),
    };
    let title = format!("exoteach sim: {} on {robot}", options.task);
    let plot = PlotData {
        title: &title,
        joints,
        demos: &trimmed,
        generated: &generated,
        tracked: &tracked,
    };
    write(&out.join("joints.svg"), &joints_figure(&plot).to_svg())?;
    let mut kinematics = Data::new(model);
    let mut tip = |q: &[f64]| {
        let p = tip_position(model, &mut kinematics, q);
        [p.x, p.y, p.z]
    };
    let views: &[(&str, usize, usize)] = if robot == "planar2" {
        &[("the arm's plane (x-z)", 0, 2)]
    } else {
        &[("side view (x-z)", 0, 2), ("top view (x-y)", 0, 1)]
    };
    write(
        &out.join("hand.svg"),
        &hand_figure(&plot, views, &mut tip).to_svg(),
    )?;

    // Where a cycle's time goes.
    let computation = computation_costs(model, &trajectory, &task.start())?;
    let cycles = outcome.cycles.max(1) as f64;
    let cost = CycleCost {
        total_us: outcome.wall_seconds * 1e6 / cycles,
        state_us: outcome.wait_state_us,
        tracking_us: outcome.wait_tracking_us,
        teacher_us: outcome.teacher_us,
        dynamics_us: computation.dynamics_us,
        control_us: computation.control_us,
    };
    // The daemon's control-loop overruns (in lockstep: waits for a state that timed out).
    let overruns = outcome.daemon_overruns;
    if options.clock == Clock::Realtime {
        notes.push(format!(
            "overruns: daemon {}, plant {}, teacher {} (missed 1 ms ticks)",
            outcome.daemon_overruns, outcome.plant_overruns, outcome.teacher_overruns
        ));
    }
    let summary = Summary {
        tracking_rms_rad: tracking.rms(),
        tracking_max_rad: tracking.max,
        generated_vs_demos_rms_rad: generated_vs_demos,
        demos: options.demos,
        sim_seconds: outcome.sim_seconds,
        wall_seconds: outcome.wall_seconds,
        speed: outcome.sim_seconds / outcome.wall_seconds,
        overruns,
        digest: log_digest,
        mean_vs_demos_rms_rad: mean_vs_demos,
        robot: robot.into(),
        task: skill_name.clone(),
        clock: options.clock.name().into(),
        seed: options.seed,
        patient: None,
    };
    let demo_notes = script
        .performances()
        .iter()
        .zip(outcome.demo_cycles.iter().chain(std::iter::repeat(&(0, 0))))
        .map(|(p, (from, to))| {
            let (centre, _, depth) = p.warp.hesitation();
            DemoNote {
                duration: p.duration(),
                rest_start: p.rest_start,
                motion: p.motion,
                rest_end: p.rest_end,
                hesitation: (centre, depth),
                tremor_hz: p.tremor.hz,
                samples: (to - from) as usize,
            }
        })
        .collect();
    let mut files = vec![
        (
            format!("data/demos/{skill_name}/*.csv"),
            "the demonstrations the daemon recorded (t, joint angles)".to_string(),
        ),
        (
            format!("data/skills/{skill_name}.toml"),
            "the trained skill".to_string(),
        ),
        (
            "tracking.csv".to_string(),
            "every control cycle of the playback: q*, q, dq*, dq, tau".to_string(),
        ),
        (
            "joints.svg".to_string(),
            "each joint: demonstrations, generated and tracked trajectories".to_string(),
        ),
        (
            "hand.svg".to_string(),
            "the hand's path through forward kinematics".to_string(),
        ),
        (
            "config/".to_string(),
            "the configuration the daemon and the plant ran with".to_string(),
        ),
        (
            "logs/".to_string(),
            "the daemon's and the plant's output".to_string(),
        ),
    ];
    let mut figures = vec!["joints.svg".to_string(), "hand.svg".to_string()];
    let mut summary = summary;
    let mut section = None;
    if let (Some(plan), Some((playbacks, _))) = (options.patient, patient) {
        if let [fixed, follow] = playbacks {
            let csv = patient_csv(joints, DT, playbacks, patient_samples);
            write(&out.join("patient.csv"), &csv)?;
            let figure = patient_figure(&title, joints, DT, playbacks, patient_samples);
            write(&out.join("patient.svg"), &figure.to_svg())?;
            let p = PatientSummary {
                pace: plan.pace,
                stop_s: plan.stop_s,
                stop_at: plan.stop_at,
                assist: plan.assist,
                fixed: fixed.figures(n, patient_samples),
                follow: follow.following(n, patient_samples),
                digest: digest(csv.as_bytes()),
            };
            section = Some(patient_section(&p, playbacks));
            summary.patient = Some(p);
            figures.push("patient.svg".into());
            files.push((
                "patient.csv".into(),
                "every cycle of the two playbacks to the patient: true, reference and estimated phase, the hand's torque".into(),
            ));
        } else {
            notes.push(format!(
                "the patient saw {} of its two playbacks",
                playbacks.len()
            ));
        }
    }
    notes.push(format!(
        "the whole command took {:.2} s",
        wall.elapsed().as_secs_f64()
    ));
    let report = Report {
        command: options.command_line.clone(),
        summary: summary.clone(),
        demos: demo_notes,
        training_seconds: outcome.training_seconds,
        playback_seconds: duration,
        cost,
        files,
        figures,
        notes,
        patient: section,
    };
    write(&out.join("report.md"), &report.to_markdown())?;
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tracking_log_has_a_header_and_a_row_per_sample_at_full_precision() {
        let joints = vec!["a".to_string(), "b".to_string()];
        let mut sample = TrackingSample {
            seq: 7,
            sim_time_ns: 1_500_000,
            mode: Mode::Play.as_u32(),
            count: 2,
            ..TrackingSample::default()
        };
        sample.q_des[0] = 0.1 + 0.2;
        sample.tau[1] = -3.5;
        let csv = tracking_csv(&joints, &[sample]);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(
            lines[0],
            "cycle,t,mode,a.q_des,b.q_des,a.q,b.q,a.dq_des,b.dq_des,a.dq,b.dq,a.tau,b.tau"
        );
        assert_eq!(
            lines[1],
            "7,0.001500000,play,0.30000000000000004,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,-3.5"
        );
    }

    #[test]
    fn a_folder_with_files_is_refused_and_left_alone() {
        let dir = std::env::temp_dir().join(format!("exoteach-sim-out-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("keep.txt"), "mine").unwrap();
        let error = prepare_out(&dir).unwrap_err().to_string();
        assert!(error.contains("exists and is not empty"), "{error}");
        assert_eq!(
            std::fs::read_to_string(dir.join("keep.txt")).unwrap(),
            "mine"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

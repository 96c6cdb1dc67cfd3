//! The online subcommands (`status | upload | teach | train-skill | play | hold | stop | reset |
//! skills`), through [`exoteach_client`]: a refusal exits non-zero with the daemon's reason, and
//! without a daemon the message says so.

use std::path::{Path, PathBuf};
use std::time::Duration;

use exoteach_client::{Client, Demonstration, SkillInfo};
use shared_types::ipc::IpcSettings;
use shared_types::{Clock, ControlResponse, DaemonStatus, Mode, Request, SchedMode, TrainingState};

use super::{CliError, CliResult, out, outln};
use exoteach_learn::demo::Demo;
use exoteachd::config::{DaemonConfig, Overrides};
use shared_types::time::monotonic_ns;

/// What every online subcommand takes.
#[derive(Debug, Clone, clap::Args)]
pub struct Connection {
    /// The daemon's configuration file (its instance and shared-memory root are read from it).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The daemon's instance; overrides the file.
    #[arg(long)]
    pub instance: Option<String>,
    /// How long to wait for the daemon's answer, ms.
    #[arg(long, default_value_t = 2000)]
    pub timeout_ms: u64,
}

/// `exoteach status`.
#[derive(Debug, clap::Args)]
pub struct StatusArgs {
    #[command(flatten)]
    connection: Connection,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Keep printing (5 times a second) until interrupted.
    #[arg(long)]
    watch: bool,
}

/// `exoteach upload SKILL DEMO.csv...`.
#[derive(Debug, clap::Args)]
pub struct UploadArgs {
    #[command(flatten)]
    connection: Connection,
    /// The skill the demonstrations show.
    skill: String,
    /// Demonstrations (CSV: `t,<joint names>`).
    #[arg(required = true)]
    demos: Vec<PathBuf>,
}

/// `exoteach teach SKILL` or `exoteach teach --stop`.
#[derive(Debug, clap::Args)]
pub struct TeachArgs {
    #[command(flatten)]
    connection: Connection,
    /// The skill to record a demonstration of.
    #[arg(required_unless_present = "stop", conflicts_with = "stop")]
    skill: Option<String>,
    /// Finish the recording and store it.
    #[arg(long)]
    stop: bool,
}

/// `exoteach train-skill SKILL`.
#[derive(Debug, clap::Args)]
pub struct TrainSkillArgs {
    #[command(flatten)]
    connection: Connection,
    /// The skill to train from its stored demonstrations.
    skill: String,
    /// Return once training started instead of waiting for its end.
    #[arg(long)]
    no_wait: bool,
}

/// `exoteach play SKILL`.
#[derive(Debug, clap::Args)]
pub struct PlayArgs {
    #[command(flatten)]
    connection: Connection,
    /// The trained skill to play.
    skill: String,
    /// Speed as a fraction of the taught speed, from 0.05 to 4.
    #[arg(long, default_value_t = 1.0, value_parser = play_speed)]
    speed: f64,
}

/// `--speed`: a number in `PLAY_SPEED_MIN..=PLAY_SPEED_MAX`.
fn play_speed(text: &str) -> Result<f64, String> {
    let (min, max) = (shared_types::PLAY_SPEED_MIN, shared_types::PLAY_SPEED_MAX);
    match text.parse::<f64>() {
        Ok(speed) if (min..=max).contains(&speed) => Ok(speed),
        _ => Err(format!(
            "must be a number from {min} to {max} (a fraction of the taught speed)"
        )),
    }
}

/// `exoteach hold | stop | reset | skills`.
#[derive(Debug, clap::Args)]
pub struct PlainArgs {
    #[command(flatten)]
    connection: Connection,
}

/// The instance named by `--config` (its instance and root path) and `--instance`, and the
/// configuration when a file is given.
pub fn instance(
    config: Option<&Path>,
    instance: Option<&str>,
) -> Result<(IpcSettings, Option<DaemonConfig>), CliError> {
    match config {
        Some(path) => {
            let overrides = Overrides {
                instance: instance.map(str::to_owned),
                ..Overrides::default()
            };
            let config = DaemonConfig::load(path, &overrides)?;
            let settings = IpcSettings::new(&config.instance, config.file.ipc.root_path.clone())?;
            Ok((settings, Some(config)))
        }
        None => {
            let default = IpcSettings::default_instance();
            let instance = instance.unwrap_or(default.instance());
            Ok((IpcSettings::new(instance, default.root_path())?, None))
        }
    }
}

/// A client of the daemon `connection` names.
fn connect(connection: &Connection) -> Result<Client, CliError> {
    let (settings, _) = instance(connection.config.as_deref(), connection.instance.as_deref())?;
    Ok(Client::builder(settings)
        .node_name(&format!("exoteach-{}", std::process::id()))
        .timeout(Duration::from_millis(connection.timeout_ms))
        .create()?)
}

use exoteach_client::{code_name as name, status_json};

fn status_text(status: &DaemonStatus, skills: &[SkillInfo]) -> String {
    let mut out = format!(
        "mode {}{}\ncycles {}  overruns {}  failed commands {}  sched {}  clock {}  lateness median/p99/max {:.1}/{:.1}/{:.1} us\n",
        name::<Mode>(status.mode, "unknown"),
        if status.mode == Mode::Fault.as_u32() {
            format!(" ({})", status.fault_reason_text().unwrap_or(""))
        } else {
            String::new()
        },
        status.cycles,
        status.overruns,
        status.command_failures,
        name::<SchedMode>(status.sched, "unknown"),
        name::<Clock>(status.clock, "unknown"),
        status.lateness_median_ns as f64 * 1e-3,
        status.lateness_p99_ns as f64 * 1e-3,
        status.lateness_max_ns as f64 * 1e-3,
    );
    out.push_str(&format!(
        "training {} {} {:.0}%\n",
        name::<TrainingState>(status.training, "unknown"),
        status.training_skill_name().unwrap_or(""),
        status.training_progress * 100.0
    ));
    for s in skills {
        out.push_str(&skill_line(s));
        out.push('\n');
    }
    out
}

fn skill_line(s: &SkillInfo) -> String {
    format!(
        "{}  demos {}  {}",
        s.name,
        s.demos,
        if s.trained {
            format!("trained ({:.2} s)", s.duration_s)
        } else {
            "not trained".into()
        }
    )
}

/// `exoteach status`.
pub fn status(args: StatusArgs) -> CliResult {
    let mut client = connect(&args.connection)?;
    let mut stream = client.status_stream()?;
    loop {
        let status = stream.after(&client, 0)?;
        let skills = client.skills()?;
        if args.json {
            outln!("{}", status_json(&status, &skills));
        } else {
            out!("{}", status_text(&status, &skills));
        }
        if !args.watch {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// `exoteach upload`.
pub fn upload(args: UploadArgs) -> CliResult {
    let mut demos = Vec::with_capacity(args.demos.len());
    for path in &args.demos {
        demos.push(demonstration(&Demo::read_csv(path)?));
    }
    let mut client = connect(&args.connection)?;
    for (path, demo) in args.demos.iter().zip(&demos) {
        let message = client.upload(&args.skill, demo).map_err(|e| match e {
            // Not the file's fault.
            e if e.is_no_daemon() => CliError::from(e),
            e => format!("{}: {e}", path.display()).into(),
        })?;
        outln!("{}: {message}", path.display());
    }
    Ok(())
}

/// A demonstration read from CSV, as the client uploads it.
fn demonstration(demo: &Demo) -> Demonstration {
    let columns: Vec<&[f64]> = (0..demo.joints().len()).map(|i| demo.q(i)).collect();
    Demonstration::from_columns(demo.joints(), demo.t(), &columns)
}

fn print_mode(response: &ControlResponse) -> CliResult {
    let reason = response.reason_text()?;
    let mode = name::<Mode>(response.mode, "unknown");
    if reason.is_empty() {
        outln!("mode {mode}");
    } else {
        outln!("mode {mode}: {reason}");
    }
    Ok(())
}

/// Sends `request` to the daemon `connection` names and prints the mode it answers.
fn request_mode(connection: &Connection, request: &Request<'_>) -> CliResult {
    let response = connect(connection)?.request(request)?;
    print_mode(&response)
}

/// `exoteach teach`.
pub fn teach(args: TeachArgs) -> CliResult {
    match &args.skill {
        Some(skill) if !args.stop => request_mode(&args.connection, &Request::Teach { skill }),
        _ => request_mode(&args.connection, &Request::TeachStop),
    }
}

/// `exoteach play`.
pub fn play(args: PlayArgs) -> CliResult {
    let request = Request::Play {
        skill: &args.skill,
        speed: args.speed,
    };
    request_mode(&args.connection, &request)
}

/// `exoteach hold`.
pub fn hold(args: PlainArgs) -> CliResult {
    request_mode(&args.connection, &Request::Hold)
}

/// `exoteach stop`.
pub fn stop(args: PlainArgs) -> CliResult {
    request_mode(&args.connection, &Request::Stop)
}

/// `exoteach reset`.
pub fn reset(args: PlainArgs) -> CliResult {
    request_mode(&args.connection, &Request::Reset)
}

/// `exoteach skills`.
pub fn skills(args: PlainArgs) -> CliResult {
    for skill in connect(&args.connection)?.skills()? {
        outln!("{}", skill_line(&skill));
    }
    Ok(())
}

/// `exoteach train-skill`.
pub fn train_skill(args: TrainSkillArgs) -> CliResult {
    let mut client = connect(&args.connection)?;
    let mut stream = client.status_stream()?;
    client.request(&Request::Train { skill: &args.skill })?;
    let started = monotonic_ns();
    if args.no_wait {
        outln!("training {} started", args.skill);
        return Ok(());
    }
    let mut shown = -1.0;
    loop {
        let status = stream.after(&client, started)?;
        let training = TrainingState::try_from(status.training).unwrap_or(TrainingState::Failed);
        let progress = (status.training_progress * 100.0).floor();
        if training == TrainingState::Running && progress != shown {
            tracing::info!("training {}: {progress:.0}%", args.skill);
            shown = progress;
        }
        match training {
            TrainingState::Done => {
                let skills = client.skills()?;
                let line = skills
                    .iter()
                    .find(|s| s.name == args.skill)
                    .map(skill_line)
                    .unwrap_or_else(|| args.skill.clone());
                outln!("trained: {line}");
                return Ok(());
            }
            TrainingState::Failed => {
                let reason = client.ask(&Request::Status)?;
                return Err(CliError {
                    message: format!("training {} failed: {}", args.skill, reason.reason_text()?),
                });
            }
            TrainingState::Running | TrainingState::Idle => {}
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[cfg(test)]
mod tests {
    use super::play_speed;

    #[test]
    fn play_speed_takes_the_wire_range_and_names_it() {
        assert_eq!(play_speed("0.05"), Ok(0.05));
        assert_eq!(play_speed("4"), Ok(4.0));
        for bad in ["5", "0.01", "-1", "NaN", "fast"] {
            let error = play_speed(bad).expect_err(bad);
            assert!(error.contains("from 0.05 to 4"), "{bad}: {error}");
        }
        // The range is the one the daemon checks on the wire.
        assert_eq!(
            (shared_types::PLAY_SPEED_MIN, shared_types::PLAY_SPEED_MAX),
            (0.05, 4.0)
        );
    }
}

//! The online subcommands (`status | upload | teach | train-skill | play | hold | stop | reset |
//! skills`), through [`exoteach_client`]: a refusal exits non-zero with the daemon's reason, and
//! without a daemon the message says so.

use std::io::Read;
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::time::Duration;

use exoteach_client::{Client, Demonstration, SkillInfo};
use shared_types::ipc::IpcSettings;
use shared_types::{
    Clock, ControlResponse, DaemonStatus, Mode, PlayOptions, Request, SchedMode, TrainingState,
};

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
    /// How long a command waits for the daemon at most, ms (each answer at most three quarters
    /// of it, so that a command whose answer timed out still closes its connection in time).
    #[arg(long, default_value_t = 2000)]
    pub timeout_ms: u64,
}

impl Connection {
    /// How long one answer is awaited: three quarters of `--timeout-ms`.
    fn answer_timeout(&self) -> Duration {
        Duration::from_millis(self.timeout_ms.saturating_mul(3) / 4).max(Duration::from_millis(1))
    }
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
    /// Speed as a fraction of the taught speed, from 0.05 to 4 (with --follow: the starting pace).
    #[arg(long, default_value_t = 1.0, value_parser = play_speed)]
    speed: f64,
    /// Follow the wearer: estimate where they are in the motion and adapt the pace to them (the
    /// daemon's [play] table bounds it), stiff only where the demonstrations agree.
    #[arg(long)]
    follow: bool,
    /// With --follow: 0 (transparent, gravity compensation only) to 1 (full tracking).
    #[arg(long, requires = "follow", value_parser = play_assist)]
    assist: Option<f64>,
}

/// `--assist`: a number in 0..=1.
fn play_assist(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(assist) if (0.0..=1.0).contains(&assist) => Ok(assist),
        _ => Err("must be a number from 0 (transparent) to 1 (full tracking)".into()),
    }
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

/// A client of the daemon `connection` names, created within its `--timeout-ms` ([`within`]).
fn connect(connection: &Connection) -> Result<Client, CliError> {
    let connection_ = connection.clone();
    within(connection, move || connect_now(&connection_))
}

/// A client of the daemon `connection` names, without a deadline of its own (inside [`within`]).
fn connect_now(connection: &Connection) -> Result<Client, CliError> {
    let (settings, _) = instance(connection.config.as_deref(), connection.instance.as_deref())?;
    Ok(Client::builder(settings)
        .node_name(&format!("exoteach-{}", std::process::id()))
        .timeout(connection.answer_timeout())
        .create()?)
}

/// Runs `work` on a thread of its own and gives up when `--timeout-ms` has passed, whatever
/// iceoryx2 does meanwhile (a truncated segment in /dev/shm blocked it for 30 s): the command
/// then fails with a message naming the instance, its root path and `exoteach estop`.
fn within<T: Send + 'static>(
    connection: &Connection,
    work: impl FnOnce() -> Result<T, CliError> + Send + 'static,
) -> Result<T, CliError> {
    let (settings, _) = instance(connection.config.as_deref(), connection.instance.as_deref())?;
    let (sender, receiver) = std::sync::mpsc::channel();
    std::thread::Builder::new()
        .name("exoteach-ipc".into())
        .spawn(move || {
            let _ = sender.send(work());
        })
        .map_err(|e| format!("cannot start the client's thread: {e}"))?;
    let give_up = || CliError {
        message: format!(
            "instance {:?} (root path {}): no answer within --timeout-ms {}: the daemon or the \
             instance's shared memory does not respond; `exoteach estop` stops the arm without it",
            settings.instance(),
            settings.root_path().display(),
            connection.timeout_ms
        ),
    };
    receiver
        .recv_timeout(Duration::from_millis(connection.timeout_ms))
        .map_err(|_| give_up())?
}

use exoteach_client::{code_name as name, status_json};

fn status_text(status: &DaemonStatus, skills: &[SkillInfo]) -> String {
    let mut out = format!(
        "mode {}{}\ncycles {}  overruns {}  failed commands {}  sched {}  clock {}  lateness median/p99/max {:.1}/{:.1}/{:.1} us\n",
        name::<Mode>(status.mode, "unknown"),
        if status.mode == Mode::Fault.as_u32() {
            format!(" ({})", status.fault_reason_text().unwrap_or(""))
        } else if let Some(follow) = exoteach_client::follow_text(status) {
            format!(" ({follow})")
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

/// `exoteach status`: within `--timeout-ms` (only the connection, with `--watch`).
pub fn status(args: StatusArgs) -> CliResult {
    if args.watch {
        let client = connect(&args.connection)?;
        return print_status(client, &args);
    }
    let connection = args.connection.clone();
    within(&connection, move || {
        print_status(connect_now(&args.connection)?, &args)
    })
}

fn print_status(mut client: Client, args: &StatusArgs) -> CliResult {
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

/// Sends the request `make` builds from `args` to the daemon `connection` names and prints the
/// mode it answers, all within `--timeout-ms`.
fn request_mode<A: Send + 'static>(
    connection: &Connection,
    args: A,
    make: for<'a> fn(&'a A) -> Request<'a>,
) -> CliResult {
    let connection_ = connection.clone();
    within(connection, move || {
        let response = connect_now(&connection_)?.request(&make(&args))?;
        print_mode(&response)
    })
}

/// `exoteach teach`.
pub fn teach(args: TeachArgs) -> CliResult {
    let connection = args.connection.clone();
    request_mode(&connection, args, |args| match &args.skill {
        Some(skill) if !args.stop => Request::Teach { skill },
        _ => Request::TeachStop,
    })
}

/// `exoteach play`.
pub fn play(args: PlayArgs) -> CliResult {
    let connection = args.connection.clone();
    request_mode(&connection, args, |args| Request::Play {
        skill: &args.skill,
        options: if args.follow {
            PlayOptions::following(args.speed, args.assist.unwrap_or(1.0))
        } else {
            PlayOptions::fixed(args.speed)
        },
    })
}

/// `exoteach hold`.
pub fn hold(args: PlainArgs) -> CliResult {
    request_mode(&args.connection, (), |()| Request::Hold)
}

/// `exoteach stop`.
pub fn stop(args: PlainArgs) -> CliResult {
    request_mode(&args.connection, (), |()| Request::Stop)
}

/// `exoteach reset`.
pub fn reset(args: PlainArgs) -> CliResult {
    request_mode(&args.connection, (), |()| Request::Reset)
}

/// `exoteach skills`, within `--timeout-ms`.
pub fn skills(args: PlainArgs) -> CliResult {
    let connection = args.connection.clone();
    within(&args.connection, move || {
        for skill in connect_now(&connection)?.skills()? {
            outln!("{}", skill_line(&skill));
        }
        Ok(())
    })
}

/// `exoteach estop`: the emergency stop over the daemon's Unix socket, not through iceoryx2
/// (docs/safety.md); succeeds once the daemon confirms that the arm left every motion mode.
pub fn estop(args: PlainArgs) -> CliResult {
    let (settings, _) = instance(
        args.connection.config.as_deref(),
        args.connection.instance.as_deref(),
    )?;
    let path = shared_types::runtime::estop_socket(settings.root_path(), settings.instance());
    let timeout = args.connection.answer_timeout();
    within(&args.connection, move || {
        let unreachable = |e: std::io::Error| CliError {
            message: format!(
                "{}: {e}: is exoteachd running on instance {:?}, and are you its user or root?",
                path.display(),
                settings.instance()
            ),
        };
        let mut stream = UnixStream::connect(&path).map_err(unreachable)?;
        stream
            .set_read_timeout(Some(timeout))
            .map_err(unreachable)?;
        let mut answer = String::new();
        stream.read_to_string(&mut answer).map_err(unreachable)?;
        let answer = answer.trim();
        match answer.split_whitespace().next() {
            Some("stopped") => {
                outln!("emergency stop: {answer}");
                Ok(())
            }
            _ => Err(CliError {
                message: format!("emergency stop: {}: {answer}", path.display()),
            }),
        }
    })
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
    use super::{play_assist, play_speed};

    #[test]
    fn play_assist_takes_0_to_1_and_names_it() {
        assert_eq!(play_assist("0"), Ok(0.0));
        assert_eq!(play_assist("1"), Ok(1.0));
        assert_eq!(play_assist("0.4"), Ok(0.4));
        for bad in ["-0.1", "1.01", "nan", "inf", "x", ""] {
            let error = play_assist(bad).expect_err(bad);
            assert!(error.contains("0 (transparent) to 1"), "{bad}: {error}");
        }
    }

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

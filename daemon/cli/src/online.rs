//! The online subcommands: they talk to a running `exoteachd` over its `control`, `demos` and
//! `status` services (`exoteach status | upload | teach | train-skill | play | hold | stop | reset
//! | skills`). Every refusal exits non-zero with the daemon's reason; with no daemon a request
//! times out with a message saying so.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use serde_json::json;
use shared_types::ipc::{ControlClient, DemosClient, Ipc, IpcError, IpcSettings, StatusSubscriber};
use shared_types::{
    Clock, ControlRequest, ControlResponse, DaemonStatus, DemoChunk, FaultRule, Mode, Request,
    ResponseCode, SchedMode, TrainingState,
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

/// A connection to a daemon.
struct Client {
    control: Option<ControlClient>,
    timeout: Duration,
    seq: u64,
    // Last: fields drop in order, so the ports above are gone before the node closes.
    ipc: ClientNode,
}

/// The client's node. Dropping it closes the node and, when no other process of the instance is
/// left (a client run with no daemon), removes the file iceoryx2 would leave behind
/// ([`Ipc::close`]).
struct ClientNode(Option<Ipc>);

impl std::ops::Deref for ClientNode {
    type Target = Ipc;

    fn deref(&self) -> &Ipc {
        // Only `drop` takes the node out.
        self.0.as_ref().expect("the client's node lives until drop")
    }
}

impl Drop for ClientNode {
    fn drop(&mut self) {
        if let Some(ipc) = self.0.take() {
            ipc.close();
        }
    }
}

fn no_daemon(settings: &IpcSettings, why: &str) -> CliError {
    CliError {
        message: format!(
            "no exoteachd answers on instance {:?} (root {}): {why}",
            settings.instance(),
            settings.root_path().display()
        ),
    }
}

impl Client {
    fn connect(connection: &Connection) -> Result<Client, CliError> {
        let settings = settings(connection)?;
        let ipc = Ipc::new(&settings, &format!("exoteach-{}", std::process::id()))?;
        Ok(Client {
            control: None,
            timeout: Duration::from_millis(connection.timeout_ms.max(1)),
            seq: 0,
            ipc: ClientNode(Some(ipc)),
        })
    }

    fn open_error(&self, error: IpcError) -> CliError {
        match error {
            IpcError::DoesNotExist { .. } => no_daemon(
                self.ipc.settings(),
                "its services do not exist (is it running?)",
            ),
            other => other.into(),
        }
    }

    /// Sends `request` and returns the answer, or an error with the daemon's reason when the
    /// answer is anything but `Ok`.
    fn request(&mut self, request: &Request<'_>) -> Result<ControlResponse, CliError> {
        let response = self.ask(request)?;
        match response.response_code()? {
            ResponseCode::Ok => Ok(response),
            code => Err(CliError {
                message: format!(
                    "{} {}: {}",
                    request.kind(),
                    code,
                    response.reason_text().unwrap_or("")
                ),
            }),
        }
    }

    /// Sends `request` and returns the answer whatever its code.
    fn ask(&mut self, request: &Request<'_>) -> Result<ControlResponse, CliError> {
        if self.control.is_none() {
            let client = self
                .ipc
                .open_control()
                .and_then(|service| service.client())
                .map_err(|e| self.open_error(e))?;
            self.control = Some(client);
        }
        let Some(client) = &self.control else {
            return Err(no_daemon(self.ipc.settings(), "no control client"));
        };
        self.seq += 1;
        let message = ControlRequest::encode(self.seq, monotonic_ns(), request)?;
        let pending = client.send(&message)?;
        let deadline = Instant::now() + self.timeout;
        loop {
            if let Some(answer) = pending.receive()? {
                return Ok(answer?);
            }
            if Instant::now() > deadline {
                return Err(no_daemon(
                    self.ipc.settings(),
                    &format!("no answer within {} ms", self.timeout.as_millis()),
                ));
            }
            std::thread::sleep(Duration::from_micros(200));
        }
    }

    fn status_subscriber(&self) -> Result<StatusSubscriber, CliError> {
        self.ipc
            .open_status()
            .and_then(|service| service.subscriber())
            .map_err(|e| self.open_error(e))
    }

    /// The newest status published after `after_ns` (monotonic).
    fn status_after(
        &self,
        subscriber: &StatusSubscriber,
        after_ns: u64,
    ) -> Result<DaemonStatus, CliError> {
        let deadline = Instant::now() + self.timeout;
        let mut newest: Option<DaemonStatus> = None;
        loop {
            while let Some(status) = subscriber.receive()? {
                let status = status?;
                if status.stamp_ns >= after_ns {
                    newest = Some(status);
                }
            }
            if let Some(status) = newest {
                return Ok(status);
            }
            if Instant::now() > deadline {
                return Err(no_daemon(
                    self.ipc.settings(),
                    &format!("no status within {} ms", self.timeout.as_millis()),
                ));
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    fn skills(&mut self) -> Result<Vec<SkillInfo>, CliError> {
        let mut skills = Vec::new();
        for index in 0.. {
            let response = self.ask(&Request::SkillInfo { index })?;
            match response.response_code()? {
                ResponseCode::Ok => skills.push(SkillInfo {
                    name: response.skill_name()?.to_owned(),
                    demos: response.skill_demos,
                    trained: response.skill_trained == 1,
                    duration_s: response.value,
                }),
                ResponseCode::NotFound => break,
                code => {
                    return Err(CliError {
                        message: format!("skill_info {code}: {}", response.reason_text()?),
                    });
                }
            }
        }
        Ok(skills)
    }
}

struct SkillInfo {
    name: String,
    demos: u32,
    trained: bool,
    duration_s: f64,
}

fn settings(connection: &Connection) -> Result<IpcSettings, CliError> {
    let overrides = Overrides {
        instance: connection.instance.clone(),
        ..Overrides::default()
    };
    match &connection.config {
        Some(path) => {
            let config = DaemonConfig::load(path, &overrides)?;
            Ok(IpcSettings::new(
                &config.instance,
                config.file.ipc.root_path.clone(),
            )?)
        }
        None => {
            let default = IpcSettings::default_instance();
            let instance = connection.instance.as_deref().unwrap_or(default.instance());
            Ok(IpcSettings::new(instance, default.root_path())?)
        }
    }
}

fn name<T: TryFrom<u32> + std::fmt::Display>(value: u32, unknown: &str) -> String {
    T::try_from(value).map_or_else(|_| unknown.to_owned(), |code| code.to_string())
}

fn status_json(status: &DaemonStatus, skills: &[SkillInfo]) -> serde_json::Value {
    let mode = name::<Mode>(status.mode, "unknown");
    let faulted = status.mode == Mode::Fault.as_u32();
    let fault = faulted.then(|| status.fault_reason_text().unwrap_or("").to_owned());
    json!({
        "mode": mode,
        "fault": fault,
        "fault_rule": faulted.then(|| name::<FaultRule>(status.fault_rule, "unknown")),
        "fault_joint": (faulted && status.fault_joint >= 0).then_some(status.fault_joint),
        "skills": skills.iter().map(|s| json!({
            "name": s.name,
            "demos": s.demos,
            "trained": s.trained,
            "duration_s": s.duration_s,
        })).collect::<Vec<_>>(),
        "cycles": status.cycles,
        "overruns": status.overruns,
        "rt": status.sched == SchedMode::Fifo.as_u32(),
        "sched": name::<SchedMode>(status.sched, "unknown"),
        "clock": name::<Clock>(status.clock, "unknown"),
        "ready": status.ready == 1,
        "lateness_ns": {
            "median": status.lateness_median_ns,
            "p99": status.lateness_p99_ns,
            "max": status.lateness_max_ns,
        },
        "state_age_ns": status.state_age_ns,
        "sim_time_s": status.sim_time_ns as f64 * 1e-9,
        "active_skill": status.active_skill_name().unwrap_or(""),
        "training": {
            "state": name::<TrainingState>(status.training, "unknown"),
            "skill": status.training_skill_name().unwrap_or(""),
            "progress": status.training_progress,
        },
    })
}

fn status_text(status: &DaemonStatus, skills: &[SkillInfo]) -> String {
    let mut out = format!(
        "mode {}{}\ncycles {}  overruns {}  sched {}  clock {}  lateness median/p99/max {:.1}/{:.1}/{:.1} us\n",
        name::<Mode>(status.mode, "unknown"),
        if status.mode == Mode::Fault.as_u32() {
            format!(" ({})", status.fault_reason_text().unwrap_or(""))
        } else {
            String::new()
        },
        status.cycles,
        status.overruns,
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
    let mut client = Client::connect(&args.connection)?;
    let subscriber = client.status_subscriber()?;
    loop {
        let status = client.status_after(&subscriber, 0)?;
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
        demos.push(Demo::read_csv(path)?);
    }
    let client = Client::connect(&args.connection)?;
    let uploader = client
        .ipc
        .open_demos()
        .and_then(|service| service.client())
        .map_err(|e| client.open_error(e))?;
    for (index, (path, demo)) in args.demos.iter().zip(&demos).enumerate() {
        let message =
            upload_one(&client, &uploader, &args.skill, demo, index as u64).map_err(|e| {
                CliError {
                    message: format!("{}: {}", path.display(), e.message),
                }
            })?;
        outln!("{}: {message}", path.display());
    }
    Ok(())
}

fn upload_one(
    client: &Client,
    uploader: &DemosClient,
    skill: &str,
    demo: &Demo,
    index: u64,
) -> Result<String, CliError> {
    let joints: Vec<&str> = demo.joints().iter().map(String::as_str).collect();
    let rows: Vec<Vec<f64>> = (0..demo.len())
        .map(|l| (0..joints.len()).map(|i| demo.q(i)[l]).collect())
        .collect();
    let rows: Vec<&[f64]> = rows.iter().map(Vec::as_slice).collect();
    let upload_id = (u64::from(std::process::id()) << 32) ^ (monotonic_ns() & 0xffff_ffff) ^ index;
    let mut chunks = DemoChunk::split(upload_id, skill, &joints, demo.t(), &rows)?;
    let mut last_reason = String::new();
    for (seq, chunk) in chunks.iter_mut().enumerate() {
        chunk.seq = seq as u64;
        chunk.stamp_ns = monotonic_ns();
        let pending = uploader.send(chunk)?;
        let deadline = Instant::now() + client.timeout;
        let ack = loop {
            if let Some(ack) = pending.receive()? {
                break ack?;
            }
            if Instant::now() > deadline {
                return Err(no_daemon(
                    client.ipc.settings(),
                    &format!("no answer within {} ms", client.timeout.as_millis()),
                ));
            }
            std::thread::sleep(Duration::from_micros(200));
        };
        let code = ack.response_code()?;
        last_reason = ack.reason_text()?.to_owned();
        if code != ResponseCode::Ok {
            return Err(CliError {
                message: format!("upload refused ({code}): {last_reason}"),
            });
        }
    }
    Ok(last_reason)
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

/// `exoteach teach`.
pub fn teach(args: TeachArgs) -> CliResult {
    let mut client = Client::connect(&args.connection)?;
    let response = match &args.skill {
        Some(skill) if !args.stop => client.request(&Request::Teach { skill })?,
        _ => client.request(&Request::TeachStop)?,
    };
    print_mode(&response)
}

/// `exoteach play`.
pub fn play(args: PlayArgs) -> CliResult {
    let mut client = Client::connect(&args.connection)?;
    let response = client.request(&Request::Play {
        skill: &args.skill,
        speed: args.speed,
    })?;
    print_mode(&response)
}

/// `exoteach hold`.
pub fn hold(args: PlainArgs) -> CliResult {
    let response = Client::connect(&args.connection)?.request(&Request::Hold)?;
    print_mode(&response)
}

/// `exoteach stop`.
pub fn stop(args: PlainArgs) -> CliResult {
    let response = Client::connect(&args.connection)?.request(&Request::Stop)?;
    print_mode(&response)
}

/// `exoteach reset`.
pub fn reset(args: PlainArgs) -> CliResult {
    let response = Client::connect(&args.connection)?.request(&Request::Reset)?;
    print_mode(&response)
}

/// `exoteach skills`.
pub fn skills(args: PlainArgs) -> CliResult {
    let mut client = Client::connect(&args.connection)?;
    for skill in client.skills()? {
        outln!("{}", skill_line(&skill));
    }
    Ok(())
}

/// `exoteach train-skill`.
pub fn train_skill(args: TrainSkillArgs) -> CliResult {
    let mut client = Client::connect(&args.connection)?;
    let subscriber = client.status_subscriber()?;
    client.request(&Request::Train { skill: &args.skill })?;
    let started = monotonic_ns();
    if args.no_wait {
        outln!("training {} started", args.skill);
        return Ok(());
    }
    let mut shown = -1.0;
    loop {
        let status = client.status_after(&subscriber, started)?;
        let training = TrainingState::try_from(status.training).unwrap_or(TrainingState::Failed);
        let progress = (status.training_progress * 100.0).floor();
        if training == TrainingState::Running && progress != shown {
            eprintln!("training {}: {progress:.0}%", args.skill);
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

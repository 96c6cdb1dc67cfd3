//! The teacher's side of the shared memory: the daemon through its client, the plant's state
//! and interaction ports, and the two loops of a session: [`run_realtime`] (a 1 kHz teacher on
//! the wall clock) and [`run_lockstep`] (bit-identical runs on any machine load).

use std::time::{Duration, Instant};

use exoteach_client::{Client, ClientError, Requester, SkillInfo, StatusStream, Tracking};
use shared_types::ipc::{InteractionPublisher, Ipc, IpcError, IpcSettings, StateSubscriber};
use shared_types::time::{Backoff, monotonic_ns};
use shared_types::{
    ControlResponse, DaemonStatus, InteractionTorque, JointState, MAX_JOINTS, Mode, Request,
    ResponseCode, TrackingSample, TrainingState,
};

use super::children::{Supervisor, stop_requested};
use super::script::{Answer, Ask, Refusal, Script, ScriptError};

/// How long the teacher waits for any one answer of the daemon or the plant.
pub const ANSWER_TIMEOUT: Duration = Duration::from_secs(10);
/// How long the daemon may train.
const TRAINING_TIMEOUT: Duration = Duration::from_secs(300);
/// How often children are checked while waiting.
const CHECK_EVERY: Duration = Duration::from_millis(20);

/// Why the session stopped before its end.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SessionError {
    /// A shared-memory operation failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The daemon's client failed.
    #[error(transparent)]
    Client(#[from] ClientError),
    /// A child process ended.
    #[error(transparent)]
    Child(#[from] super::children::ChildDied),
    /// The teacher's script could not go on.
    #[error(transparent)]
    Script(#[from] ScriptError),
    /// The daemon went into fault.
    #[error("the daemon went into fault during {phase}: {reason}")]
    Fault {
        /// What the session was doing.
        phase: String,
        /// The daemon's reason.
        reason: String,
    },
    /// Ctrl-C or another stop signal.
    #[error(
        "interrupted by {}: the daemon and the plant were stopped and their shared memory removed",
        super::children::signal_name(*.0)
    )]
    Interrupted(i32),
    /// Something did not answer in time.
    #[error("{0} did not answer within {1:?}")]
    Timeout(&'static str, Duration),
    /// A message read broke a rule.
    #[error("{what}: {error}")]
    Invalid {
        /// Which message.
        what: &'static str,
        /// The rule broken.
        error: shared_types::ValidationError,
    },
}

/// The tracking samples of the playback and what the session measured.
#[derive(Debug, Default)]
pub struct Outcome {
    /// Every tracking sample of the playback, in cycle order.
    pub tracking: Vec<TrackingSample>,
    /// Simulated time at the end, seconds.
    pub sim_seconds: f64,
    /// Wall time of the session, seconds.
    pub wall_seconds: f64,
    /// Cycles run.
    pub cycles: u64,
    /// The daemon's overruns (from its last status).
    pub daemon_overruns: u64,
    /// The plant's overruns (from its last state).
    pub plant_overruns: u64,
    /// The teacher's own missed ticks (realtime).
    pub teacher_overruns: u64,
    /// Wall time training took, seconds.
    pub training_seconds: f64,
    /// Lockstep: mean wall time per cycle waiting for the next state (the daemon's command for
    /// the previous one, then the plant's step), us.
    pub wait_state_us: f64,
    /// Lockstep: mean wall time per cycle waiting for the daemon's tracking sample, us.
    pub wait_tracking_us: f64,
    /// Mean wall time per cycle of the teacher's own work (script, hand torque), us.
    pub teacher_us: f64,
    /// The cycles at which each demonstration began and ended (daemon's recording).
    pub demo_cycles: Vec<(u64, u64)>,
}

/// The daemon as the teacher uses it: its client, one port for requests, status and tracking.
pub struct Daemon {
    requests: Requester,
    status: StatusStream,
    tracking: Tracking,
    skill: String,
    // Last: the ports above go before the client's node.
    client: Client,
}

impl Daemon {
    /// Opens the daemon's services with `client`, waiting (up to ANSWER_TIMEOUT) for the daemon
    /// to create them and to be ready.
    pub fn connect(
        mut client: Client,
        skill: &str,
        children: &mut Supervisor,
    ) -> Result<Daemon, SessionError> {
        let started = Instant::now();
        let (mut status, tracking) = loop {
            match (client.status_stream(), client.tracking()) {
                (Ok(status), Ok(tracking)) => break (status, tracking),
                (Err(e), _) | (_, Err(e)) if !e.is_no_daemon() => return Err(e.into()),
                _ => {}
            }
            watch(children, started, "exoteachd (creating its services)")?;
            std::thread::sleep(Duration::from_millis(5));
        };
        // The first status says the request thread (which also serves `control`) is up.
        while status.newest()?.is_none() {
            watch(children, started, "exoteachd (its first status)")?;
            std::thread::sleep(Duration::from_millis(2));
        }
        Ok(Daemon {
            requests: client.requester()?,
            status,
            tracking,
            skill: skill.into(),
            client,
        })
    }

    /// The client's node (the hand opens the plant's services on it).
    pub fn node(&self) -> &Ipc {
        self.client.node()
    }

    /// Sends `ask` and waits for the answer.
    pub fn ask(&mut self, ask: Ask, children: &mut Supervisor) -> Result<Answer, SessionError> {
        let skill = self.skill.as_str();
        let request = match ask {
            Ask::Stop => Request::Stop,
            Ask::Hold => Request::Hold,
            Ask::Teach => Request::Teach { skill },
            Ask::TeachStop => Request::TeachStop,
            Ask::Train => Request::Train { skill },
            Ask::Play(options) => Request::Play { skill, options },
        };
        let answer = exchange(&mut self.requests, &request, children)?;
        Ok(match answer.response_code() {
            Ok(ResponseCode::Ok) => Ok(()),
            _ => Err(Refusal(
                answer
                    .reason_text()
                    .unwrap_or("no reason given")
                    .to_string(),
            )),
        })
    }

    /// The number of demonstrations the daemon has stored for the skill (0 if it has none).
    fn stored_demos(&mut self, children: &mut Supervisor) -> Result<u32, SessionError> {
        let count = self.status()?.map_or(1, |s| s.skill_count.max(1));
        for index in 0..u64::from(count) {
            let request = Request::SkillInfo { index };
            let answer = exchange(&mut self.requests, &request, children)?;
            if let Ok(Some(skill)) = SkillInfo::from_response(&request, &answer)
                && skill.name == self.skill
            {
                return Ok(skill.demos);
            }
        }
        Ok(0)
    }

    /// Waits until the daemon has stored `expected` demonstrations of the skill (it writes a
    /// finished demonstration after answering teach-stop).
    pub fn await_demos(
        &mut self,
        expected: u32,
        children: &mut Supervisor,
    ) -> Result<(), SessionError> {
        let started = Instant::now();
        while self.stored_demos(children)? < expected {
            watch(children, started, "exoteachd (storing the demonstrations)")?;
            std::thread::sleep(Duration::from_millis(1));
        }
        Ok(())
    }

    /// The newest status, if one arrived since the last call (else the one before).
    pub fn status(&mut self) -> Result<Option<DaemonStatus>, SessionError> {
        Ok(self.status.newest()?)
    }

    /// Waits until the training of the skill ends: `Ok(Err(reason))` when it failed.
    pub fn await_training(&mut self, children: &mut Supervisor) -> Result<Answer, SessionError> {
        let started = Instant::now();
        loop {
            if let Some(result) = self.training_result()? {
                return Ok(result);
            }
            if started.elapsed() > TRAINING_TIMEOUT {
                return Err(SessionError::Timeout("the training", TRAINING_TIMEOUT));
            }
            watch_children(children)?;
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// The training's result once it ended, checked without waiting.
    pub fn training_result(&mut self) -> Result<Option<Answer>, SessionError> {
        let Some(status) = self.status()? else {
            return Ok(None);
        };
        if status.training_skill_name().unwrap_or("") != self.skill {
            return Ok(None);
        }
        Ok(match TrainingState::try_from(status.training) {
            Ok(TrainingState::Done) => Some(Ok(())),
            Ok(TrainingState::Failed) => Some(Err(Refusal(
                "the daemon's training failed (see logs/daemon.log)".to_string(),
            ))),
            _ => None,
        })
    }
}

/// Sends `request` and waits for its answer, watching the children while it waits.
fn exchange(
    requests: &mut Requester,
    request: &Request<'_>,
    children: &mut Supervisor,
) -> Result<ControlResponse, SessionError> {
    let started = Instant::now();
    let mut pending = requests.send(request)?;
    loop {
        if let Some(answer) = pending.poll()? {
            return Ok(answer);
        }
        watch(children, started, "exoteachd (answering a request)")?;
        std::thread::sleep(Duration::from_micros(20));
    }
}

/// The script's error, with the daemon's own explanation when it went into fault.
fn explained(error: ScriptError, daemon: &mut Daemon) -> SessionError {
    if let ScriptError::Fault { phase } = &error
        && let Ok(Some(status)) = daemon.status()
        && let Ok(reason) = status.fault_reason_text()
        && !reason.is_empty()
    {
        return SessionError::Fault {
            phase: phase.clone(),
            reason: reason.to_string(),
        };
    }
    error.into()
}

/// Fails when a child ended or a stop signal arrived.
fn watch_children(children: &mut Supervisor) -> Result<(), SessionError> {
    if let Some(signal) = stop_requested() {
        return Err(SessionError::Interrupted(signal));
    }
    children.check()?;
    Ok(())
}

/// Like [`watch_children`], and fails when `what` took longer than ANSWER_TIMEOUT.
fn watch(
    children: &mut Supervisor,
    started: Instant,
    what: &'static str,
) -> Result<(), SessionError> {
    watch_children(children)?;
    if started.elapsed() > ANSWER_TIMEOUT {
        return Err(SessionError::Timeout(what, ANSWER_TIMEOUT));
    }
    Ok(())
}

/// Polls `receive` until it gives a message, waiting between polls with the lockstep
/// [`Backoff`] (yield, then sleep); children and signals are checked every CHECK_EVERY.
fn wait_for<T>(
    children: &mut Supervisor,
    what: &'static str,
    mut receive: impl FnMut() -> Result<Option<T>, SessionError>,
) -> Result<T, SessionError> {
    let started = Instant::now();
    let mut last_check = started;
    let mut backoff = Backoff::new();
    loop {
        if let Some(message) = receive()? {
            return Ok(message);
        }
        backoff.wait();
        let now = Instant::now();
        if now - last_check > CHECK_EVERY {
            last_check = now;
            watch(children, started, what)?;
        }
    }
}

/// The plant's services as the teacher uses them: it reads every state and pushes the hand.
pub struct Hand {
    states: StateSubscriber,
    interaction: InteractionPublisher,
}

impl Hand {
    /// Opens plant/state (to read) and plant/interaction (to publish) on the daemon's instance,
    /// before the plant starts, so that no state is missed.
    pub fn open(ipc: &Ipc) -> Result<Hand, SessionError> {
        Ok(Hand {
            states: ipc.open_plant_state()?.subscriber()?,
            interaction: ipc.open_plant_interaction()?.publisher()?,
        })
    }

    /// The next state, validated.
    fn receive(&self) -> Result<Option<JointState>, SessionError> {
        self.states
            .receive()?
            .map(|s| {
                s.map_err(|error| SessionError::Invalid {
                    what: "joint state",
                    error,
                })
            })
            .transpose()
    }
}

fn interaction_message(
    seq: u64,
    state_seq: u64,
    count: usize,
    tau: &[f64; MAX_JOINTS],
) -> InteractionTorque {
    InteractionTorque {
        seq,
        stamp_ns: monotonic_ns(),
        state_seq,
        count: count as u32,
        pad0: 0,
        tau: *tau,
    }
}

/// Waits for the daemon's tracking sample of `cycle` (older ones are skipped).
fn tracking_sample(
    daemon: &mut Daemon,
    cycle: u64,
    children: &mut Supervisor,
) -> Result<TrackingSample, SessionError> {
    wait_for(children, "exoteachd (tracking sample)", || {
        loop {
            match daemon.tracking.receive()? {
                Some(Ok(s)) if s.state_seq == cycle => return Ok(Some(s)),
                Some(Ok(_)) => continue,
                Some(Err(error)) => {
                    return Err(SessionError::Invalid {
                        what: "tracking sample",
                        error,
                    });
                }
                None => return Ok(None),
            }
        }
    })
}

/// Runs the session in lockstep until the playback ends: the plant integrates step k once the
/// daemon's command and the teacher's torque for state k arrived, and a request made at tick k
/// takes effect at cycle k+1 exactly (docs/decisions.md, "Simulation and clients").
pub fn run_lockstep(
    script: &mut Script,
    daemon: &mut Daemon,
    hand: &Hand,
    children: &mut Supervisor,
    progress: &mut dyn FnMut(&str),
) -> Result<Outcome, SessionError> {
    let n = script.task().n_joints();
    let mut outcome = Outcome::default();
    let started = Instant::now();
    let (mut wait_state, mut wait_tracking, mut teacher) =
        (Duration::ZERO, Duration::ZERO, Duration::ZERO);
    let mut mode = None;
    let mut shown = String::new();
    let mut demo_start = None;
    // The daemon's sample of the previous cycle when already read (before a request), and
    // whether the previous tick recorded.
    let mut early_sample: Option<TrackingSample> = None;
    let mut previous: Option<(u64, bool)> = None;
    let last_state = loop {
        // 1. State k (the daemon's command k-1 and the plant's step made it).
        let t0 = Instant::now();
        let mut polls: u32 = 0;
        let state = wait_for(children, "exoteach-plant (next state)", || {
            polls = polls.wrapping_add(1);
            if polls.is_multiple_of(64) {
                hand.interaction.update_connections()?;
            }
            hand.receive()
        })?;
        let k = state.seq;
        let t1 = Instant::now();
        wait_state += t1 - t0;
        // 2. The daemon's sample k-1: its mode, and the playback's record.
        if let Some((cycle, recording)) = previous {
            let sample = match early_sample.take() {
                Some(sample) => sample,
                None => tracking_sample(daemon, cycle, children)?,
            };
            mode = Mode::try_from(sample.mode).ok();
            if recording {
                outcome.tracking.push(sample);
            }
        }
        let t2 = Instant::now();
        wait_tracking += t2 - t1;
        // 3. The hand for k, and the requests made at k (effective at k+1).
        let tick = script
            .tick(k, &state.q[..n], &state.dq[..n], mode)
            .map_err(|e| explained(e, daemon))?;
        teacher += t2.elapsed();
        if tick.ask.is_some() || tick.awaiting_training {
            early_sample = Some(tracking_sample(daemon, k, children)?);
        }
        if let Some(ask) = tick.ask {
            if ask == Ask::Train {
                daemon.await_demos(outcome.demo_cycles.len() as u32, children)?;
            }
            let answer = daemon.ask(ask, children)?;
            match ask {
                Ask::Teach if answer.is_ok() => demo_start = Some(k + 1),
                Ask::TeachStop if answer.is_ok() => {
                    if let Some(from) = demo_start.take() {
                        outcome.demo_cycles.push((from, k + 1));
                    }
                }
                _ => {}
            }
            script.answered(k + 1, &state.q[..n], answer)?;
        }
        if tick.awaiting_training {
            let training = Instant::now();
            let result = daemon.await_training(children)?;
            outcome.training_seconds += training.elapsed().as_secs_f64();
            let ask = script.trained(result)?;
            let answer = daemon.ask(ask, children)?;
            script.answered(k + 1, &state.q[..n], answer)?;
        }
        if tick.done {
            break state;
        }
        let p = script.progress();
        if p != shown {
            progress(&p);
            shown = p;
        }
        // 4. The torque k: with the daemon's command k the plant integrates step k.
        let t3 = Instant::now();
        hand.interaction
            .send(&interaction_message(k, k, n, &tick.tau))?;
        teacher += t3.elapsed();
        previous = Some((k, tick.recording));
        outcome.cycles += 1;
        if outcome.cycles.is_multiple_of(256) {
            watch_children(children)?;
        }
    };
    let cycles = outcome.cycles.max(1) as f64;
    outcome.wall_seconds = started.elapsed().as_secs_f64();
    outcome.sim_seconds = last_state.sim_time_ns as f64 * 1e-9;
    outcome.plant_overruns = u64::from(last_state.overruns);
    outcome.daemon_overruns = daemon.status()?.map_or(0, |s| s.overruns);
    outcome.wait_state_us = wait_state.as_secs_f64() * 1e6 / cycles;
    outcome.wait_tracking_us = wait_tracking.as_secs_f64() * 1e6 / cycles;
    outcome.teacher_us = teacher.as_secs_f64() * 1e6 / cycles;
    Ok(outcome)
}

/// Runs the session on the wall clock until the playback ends: a 1 kHz teacher on absolute
/// deadlines, reading the newest state.
pub fn run_realtime(
    script: &mut Script,
    daemon: &mut Daemon,
    hand: &Hand,
    period: Duration,
    children: &mut Supervisor,
    progress: &mut dyn FnMut(&str),
) -> Result<Outcome, SessionError> {
    let n = script.task().n_joints();
    let mut outcome = Outcome::default();
    // The first state: the plant is up.
    let mut state = wait_for(children, "exoteach-plant (first state)", || hand.receive())?;
    let started = Instant::now();
    let mut teacher = Duration::ZERO;
    let mut mode = None;
    let mut shown = String::new();
    let mut awaiting_since: Option<Instant> = None;
    let mut demo_start = None;
    let mut tick_index: u64 = 0;
    let mut deadline = Instant::now();
    loop {
        deadline += period;
        let now = Instant::now();
        if deadline > now {
            std::thread::sleep(deadline - now);
        } else {
            // Late: count the ticks missed and catch up from now.
            let missed = ((now - deadline).as_nanos() / period.as_nanos().max(1)) as u64;
            if missed > 0 {
                outcome.teacher_overruns += missed;
                deadline += period * missed as u32;
            }
        }
        let t0 = Instant::now();
        while let Some(received) = hand.states.receive()? {
            if let Ok(s) = received {
                state = s;
            }
        }
        while let Some(received) = daemon.tracking.receive()? {
            if let Ok(sample) = received {
                mode = Mode::try_from(sample.mode).ok();
                if script.recording() {
                    outcome.tracking.push(sample);
                }
            }
        }
        // The script's clock is the plant's: its step count (a late tick sees the same step).
        let cycle = state.seq;
        let tick = script
            .tick(cycle, &state.q[..n], &state.dq[..n], mode)
            .map_err(|e| explained(e, daemon))?;
        hand.interaction
            .send(&interaction_message(tick_index, state.seq, n, &tick.tau))?;
        if let Some(ask) = tick.ask {
            if ask == Ask::Train {
                daemon.await_demos(outcome.demo_cycles.len() as u32, children)?;
            }
            let answer = daemon.ask(ask, children)?;
            match ask {
                Ask::Teach if answer.is_ok() => demo_start = Some(state.seq),
                Ask::TeachStop if answer.is_ok() => {
                    if let Some(from) = demo_start.take() {
                        outcome.demo_cycles.push((from, state.seq));
                    }
                }
                _ => {}
            }
            script.answered(cycle + 1, &state.q[..n], answer)?;
        }
        if tick.awaiting_training {
            let since = *awaiting_since.get_or_insert_with(Instant::now);
            if let Some(result) = daemon.training_result()? {
                outcome.training_seconds = since.elapsed().as_secs_f64();
                let ask = script.trained(result)?;
                let answer = daemon.ask(ask, children)?;
                script.answered(cycle + 1, &state.q[..n], answer)?;
            } else if since.elapsed() > TRAINING_TIMEOUT {
                return Err(SessionError::Timeout("the training", TRAINING_TIMEOUT));
            }
        }
        if tick.done {
            break;
        }
        let p = script.progress();
        if p != shown {
            progress(&p);
            shown = p;
        }
        teacher += t0.elapsed();
        tick_index += 1;
        if tick_index.is_multiple_of(64) {
            watch_children(children)?;
        }
    }
    let ticks = tick_index.max(1) as f64;
    outcome.cycles = tick_index;
    outcome.wall_seconds = started.elapsed().as_secs_f64();
    outcome.sim_seconds = state.sim_time_ns as f64 * 1e-9;
    outcome.plant_overruns = u64::from(state.overruns);
    outcome.daemon_overruns = daemon.status()?.map_or(0, |s| s.overruns);
    outcome.teacher_us = teacher.as_secs_f64() * 1e6 / ticks;
    Ok(outcome)
}

/// Settings of the private instance of one `sim` run, with a unique name (process id and clock)
/// and its own root path.
pub fn private_instance() -> Result<IpcSettings, IpcError> {
    let name = format!(
        "sim{}n{}",
        std::process::id(),
        monotonic_ns() % 1_000_000_000
    );
    let root = std::env::temp_dir().join(format!("exoteach-{name}"));
    IpcSettings::new(&name, &root)
}

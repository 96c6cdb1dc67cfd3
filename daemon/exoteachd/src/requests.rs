//! The request thread: serves `control` and `demos`, publishes `status` at about 50 Hz, stores
//! what the loop recorded, runs the training worker's results into storage, and feeds the loop
//! through its queues. It may allocate, block on disk and take its time: the loop never waits for
//! it.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use shared_types::ipc::{ControlActiveRequest, DemosActiveRequest, Ipc, IpcError, IpcSettings};
use shared_types::text::write_text_truncated;
use shared_types::{
    Clock, ControlResponse, DaemonStatus, DemoAck, FaultRule, FollowStatus, Mode, Request,
    ResponseCode, SchedMode, TrainingState,
};

use super::handoff::{Inbox, Outbox, queue};
use super::loop_thread::{COMMAND_QUEUE, Envelope, LoopQueues, LoopShared, Reply};
use super::skills::{BookError, SkillBook};
use super::storage::{ReadError, StorageError};
use super::training::{Job, Trainer, TrainerError, TrainingFailure};
use super::upload::{ChunkOutcome, Uploads};
use exoteach_control::control_loop::{Command, SharedReference};
use exoteach_control::follow::FollowConfig;
use exoteach_control::recording::Recording;
use exoteach_learn::config::LearnConfig;
use exoteach_learn::demo::{Demo, DemoError};
use exoteach_learn::limits::JointRange;
use shared_types::time::monotonic_ns;

/// Status publications per second.
pub const STATUS_HZ: u64 = 50;
/// Requests of each service handled per pass at most, so that a flood cannot starve the status.
const REQUESTS_PER_PASS: usize = 32;
/// How long the request thread waits for the loop to act on a request.
const LOOP_ANSWER: Duration = Duration::from_millis(500);

/// The request thread's ends of the loop's queues.
pub struct RequestQueues {
    /// Requests to the loop.
    pub commands: Outbox<Envelope>,
    /// The loop's answers.
    pub replies: Inbox<Reply>,
    /// Faults raised by the loop.
    pub faults: Inbox<exoteach_control::control_loop::Fault>,
    /// Finished demonstrations.
    pub finished: Inbox<Box<Recording>>,
    /// Empty buffers back to the loop.
    pub buffers: Outbox<Box<Recording>>,
    /// Trajectories the loop stopped playing.
    pub retired: Inbox<SharedReference>,
}

/// The queues between the control thread and the request thread, both ends.
pub fn connect() -> (LoopQueues, RequestQueues) {
    let (commands_out, commands_in) = queue(COMMAND_QUEUE);
    let (replies_out, replies_in) = queue(COMMAND_QUEUE);
    let (faults_out, faults_in) = queue(16);
    let (finished_out, finished_in) = queue(2);
    let (buffers_out, buffers_in) = queue(2);
    let (retired_out, retired_in) = queue(16);
    (
        LoopQueues {
            commands: commands_in,
            replies: replies_out,
            faults: faults_out,
            finished: finished_out,
            buffers: buffers_in,
            retired: retired_out,
        },
        RequestQueues {
            commands: commands_out,
            replies: replies_in,
            faults: faults_in,
            finished: finished_in,
            buffers: buffers_out,
            retired: retired_in,
        },
    )
}

/// What the request thread is set up with.
pub struct RequestSetup {
    /// Shared-memory instance.
    pub ipc: IpcSettings,
    /// The robot's joints.
    pub joints: Vec<String>,
    /// Their position ranges (for training).
    pub ranges: Vec<JointRange>,
    /// The learner's settings.
    pub learn: LearnConfig,
    /// The loop's clock.
    pub clock: Clock,
    /// Whether the loop obtained SCHED_FIFO.
    pub fifo: bool,
    /// Samples of the recording buffer lent to the loop when teaching starts.
    pub teach_capacity: usize,
    /// How playback follows the wearer (its pace bounds are checked against the skill).
    pub play: FollowConfig,
}

/// Why a recorded demonstration was not stored.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StoreError {
    /// A recording arrived while no skill was being taught.
    #[error("no skill was being taught")]
    NoSkill,
    /// The recording is not a valid demonstration.
    #[error("the demonstration was not stored: {0}")]
    Demo(#[from] DemoError),
    /// The skill book refused it or could not write it.
    #[error(transparent)]
    Book(#[from] BookError),
}

/// The code of a demonstration the book did not store: a limit of the data folder, a
/// demonstration that does not fit the robot, or a failed write.
fn store_code(error: &BookError) -> ResponseCode {
    match error {
        BookError::Storage(StorageError::Limit(_)) => ResponseCode::LimitReached,
        BookError::DemoJoints { .. } => ResponseCode::Refused,
        _ => ResponseCode::InternalError,
    }
}

/// The request thread's state.
pub struct Requests {
    setup: RequestSetup,
    queues: RequestQueues,
    shared: Arc<LoopShared>,
    book: SkillBook,
    uploads: Uploads,
    trainer: Trainer,
    next_id: u64,
    sent: Vec<SharedReference>,
    fault_reason: String,
    teach_skill: Option<String>,
    /// The loop holds the one recording buffer (lent at a teach, back with its recording).
    buffer_lent: bool,
    active_skill: String,
    response_seq: u64,
    status_seq: u64,
}

impl Requests {
    /// Ready to serve.
    pub fn new(
        setup: RequestSetup,
        queues: RequestQueues,
        shared: Arc<LoopShared>,
        book: SkillBook,
    ) -> Result<Requests, TrainerError> {
        Ok(Requests {
            uploads: Uploads::new(&setup.joints),
            trainer: Trainer::spawn()?,
            setup,
            queues,
            shared,
            book,
            next_id: 0,
            sent: Vec::new(),
            fault_reason: String::new(),
            teach_skill: None,
            buffer_lent: false,
            active_skill: String::new(),
            response_seq: 0,
            status_seq: 0,
        })
    }

    /// Serves until `stop` is set or the control thread ends.
    pub fn run<T>(
        &mut self,
        stop: &AtomicBool,
        loop_thread: &std::thread::JoinHandle<T>,
    ) -> Result<(), IpcError> {
        let ipc = Ipc::new(&self.setup.ipc, "exoteachd-requests")?;
        let control = ipc.open_control().and_then(|s| s.server())?;
        let demos = ipc.open_demos().and_then(|s| s.server())?;
        let status = ipc.open_status().and_then(|s| s.publisher())?;
        let status_period = Duration::from_nanos(1_000_000_000 / STATUS_HZ);
        let mut next_status = Instant::now();
        while !stop.load(Ordering::Relaxed) && !loop_thread.is_finished() {
            for _ in 0..REQUESTS_PER_PASS {
                match control.receive() {
                    Ok(Some(active)) => self.serve_control(&active),
                    Ok(None) | Err(_) => break,
                }
            }
            for _ in 0..REQUESTS_PER_PASS {
                match demos.receive() {
                    Ok(Some(active)) => self.serve_demo(&active),
                    Ok(None) | Err(_) => break,
                }
            }
            self.collect();
            let now = Instant::now();
            if now >= next_status {
                let _ = status.send(&self.status());
                next_status += status_period;
                if next_status < now {
                    next_status = now + status_period;
                }
                self.uploads.expire(now);
            }
            std::thread::sleep(Duration::from_micros(500));
        }
        Ok(())
    }

    /// Takes what the loop and the trainer handed over.
    fn collect(&mut self) {
        while let Some(old) = self.queues.retired.take() {
            self.sent.retain(|sent| !Arc::ptr_eq(sent, &old));
        }
        while let Some(fault) = self.queues.faults.take() {
            let joint = usize::try_from(fault.joint_code())
                .ok()
                .and_then(|j| self.setup.joints.get(j));
            self.fault_reason = match joint {
                Some(name) => format!("{name}: {fault}"),
                None => fault.to_string(),
            };
            tracing::warn!("fault: {}", self.fault_reason);
        }
        // A recording can arrive without teach --stop: when the buffer filled up.
        if let Some(recording) = self.queues.finished.take() {
            let _ = self.store_recording(recording);
        }
        if let Some(finished) = self.trainer.poll() {
            // A demonstration found corrupt (not one that could not be opened) leaves the skill's
            // demonstrations, so that the next training can go on without it.
            if let Err(TrainingFailure::Demo { number, source }) = &finished.result
                && !matches!(source, ReadError::Io { .. })
            {
                match self.book.set_aside_demo(&finished.skill, *number) {
                    Ok(dest) => tracing::warn!("{source}; moved to {}", dest.display()),
                    Err(error) => tracing::warn!("{source}; could not move it aside: {error}"),
                }
            }
            let outcome = finished
                .result
                .and_then(|skill| Ok(self.book.put_skill(&finished.skill, skill)?));
            match &outcome {
                Ok(()) => tracing::info!("skill {:?} trained and stored", finished.skill),
                Err(failure) => {
                    tracing::warn!("training skill {:?} failed: {failure}", finished.skill)
                }
            }
            self.trainer.conclude(&outcome);
        }
    }

    fn mode(&self) -> Mode {
        Mode::try_from(self.shared.mode.load(Ordering::Relaxed)).unwrap_or(Mode::Fault)
    }

    fn response(&mut self, request_seq: u64, code: ResponseCode, reason: &str) -> ControlResponse {
        self.response_seq += 1;
        ControlResponse::new(
            self.response_seq,
            monotonic_ns(),
            request_seq,
            code,
            self.mode(),
            reason,
        )
    }

    fn serve_control(&mut self, active: &ControlActiveRequest) {
        let raw = active.raw();
        let response = match active.request() {
            Err(error) => self.response(raw.seq, ResponseCode::InvalidRequest, &error.to_string()),
            Ok(checked) => match checked.decode() {
                Err(error) => {
                    self.response(raw.seq, ResponseCode::InvalidRequest, &error.to_string())
                }
                Ok(request) => self.handle(raw.seq, request),
            },
        };
        let _ = active.respond(&response);
    }

    fn handle(&mut self, seq: u64, request: Request<'_>) -> ControlResponse {
        match request {
            Request::Status => {
                let reason = match (self.mode(), self.trainer.last_error()) {
                    (Mode::Fault, _) => self.fault_reason.clone(),
                    (_, Some(error)) if self.trainer.state() == TrainingState::Failed => {
                        format!("last training failed: {error}")
                    }
                    _ => String::new(),
                };
                self.response(seq, ResponseCode::Ok, &reason)
            }
            Request::Hold => self.through_loop(seq, Command::Hold, None),
            Request::Stop => self.through_loop(seq, Command::Stop, None),
            Request::Reset => self.through_loop(seq, Command::Reset, None),
            Request::Teach { skill } => {
                self.lend_buffer();
                // The skill name passed the wire's rule (the storage's) when it was decoded.
                let response = self.through_loop(seq, Command::Teach, Some(skill));
                if response.code == ResponseCode::Ok.as_u32() {
                    self.teach_skill = Some(skill.to_owned());
                }
                response
            }
            Request::TeachStop => {
                let response = self.through_loop(seq, Command::TeachStop, None);
                if response.code != ResponseCode::Ok.as_u32() {
                    return response;
                }
                let deadline = Instant::now() + LOOP_ANSWER;
                let recording = loop {
                    if let Some(recording) = self.queues.finished.take() {
                        break Some(recording);
                    }
                    if Instant::now() > deadline {
                        break None;
                    }
                    std::thread::sleep(Duration::from_micros(100));
                };
                let Some(recording) = recording else {
                    return self.response(
                        seq,
                        ResponseCode::InternalError,
                        "the loop did not hand over the recording",
                    );
                };
                match self.store_recording(recording) {
                    Ok(message) => self.response(seq, ResponseCode::Ok, &message),
                    Err(StoreError::Book(error)) => {
                        self.response(seq, store_code(&error), &error.to_string())
                    }
                    Err(error) => self.response(seq, ResponseCode::Refused, &error.to_string()),
                }
            }
            Request::Play { skill, options } => {
                let Some((reference, _)) = self.book.trajectory(skill) else {
                    let reason = if self.book.demo_count(skill) > 0 {
                        format!("skill {skill:?} is not trained; run train-skill {skill}")
                    } else {
                        format!("no skill {skill:?}")
                    };
                    return self.response(seq, ResponseCode::NotFound, &reason);
                };
                // Following settles at most at the fastest pace (or the starting one, if faster);
                // its catch-up beyond is bounded by the velocity limits cell by cell.
                let checked = if options.follow {
                    let fastest = self.setup.play.pace_max.max(options.speed);
                    self.book.check_follow(skill, fastest)
                } else {
                    self.book.check_speed(skill, options.speed)
                };
                if let Err(refused) = checked {
                    return self.response(seq, ResponseCode::Refused, &refused.to_string());
                }
                self.sent.push(Arc::clone(&reference));
                self.through_loop(seq, Command::Play { reference, options }, Some(skill))
            }
            Request::Train { skill } => {
                let demo_files = self.book.demo_files(skill);
                if demo_files.is_empty() {
                    return self.response(
                        seq,
                        ResponseCode::NotFound,
                        &format!("skill {skill:?} has no demonstrations"),
                    );
                }
                let job = Job {
                    skill: skill.to_owned(),
                    demo_files,
                    max_file_bytes: self.book.limits().max_file_bytes,
                    config: self.setup.learn.clone(),
                    ranges: self.setup.ranges.clone(),
                };
                match self.trainer.start(job) {
                    Ok(()) => {
                        let mut response = self.response(seq, ResponseCode::Ok, "training started");
                        response.skill = write_text_truncated(skill);
                        response
                    }
                    Err(error) => self.response(seq, ResponseCode::Busy, &error.to_string()),
                }
            }
            Request::SkillInfo { index } => {
                let names = self.book.names();
                let count = names.len() as u32;
                let Some(name) = usize::try_from(index).ok().and_then(|i| names.get(i)) else {
                    let mut response = self.response(
                        seq,
                        ResponseCode::NotFound,
                        &format!("no skill number {index}; there are {count}"),
                    );
                    response.skill_count = count;
                    return response;
                };
                let name = name.clone();
                let mut response = self.response(seq, ResponseCode::Ok, "");
                response.skill_index = index as u32;
                response.skill_count = count;
                response.skill_demos = self.book.demo_count(&name) as u32;
                if let Some((_, duration)) = self.book.trajectory(&name) {
                    response.skill_trained = 1;
                    response.value = duration;
                    response.skill_training_s = self.book.training_seconds(&name).unwrap_or(0.0);
                }
                response.skill = write_text_truncated(&name);
                response
            }
            Request::CancelUpload { upload_id: id } => {
                if self.uploads.cancel(id) {
                    self.response(
                        seq,
                        ResponseCode::Ok,
                        "upload abandoned; nothing was stored",
                    )
                } else {
                    self.response(seq, ResponseCode::NotFound, &format!("no upload {id}"))
                }
            }
        }
    }

    /// Sends a command to the loop and waits for its answer.
    fn through_loop(&mut self, seq: u64, command: Command, skill: Option<&str>) -> ControlResponse {
        self.next_id += 1;
        let id = self.next_id;
        if self
            .queues
            .commands
            .offer(Envelope { id, command })
            .is_err()
        {
            return self.response(seq, ResponseCode::Busy, "the control loop's queue is full");
        }
        let deadline = Instant::now() + LOOP_ANSWER;
        loop {
            while let Some(reply) = self.queues.replies.take() {
                if reply.id != id {
                    continue;
                }
                return match reply.result {
                    Ok(mode) => {
                        self.shared.mode.store(mode.as_u32(), Ordering::Relaxed);
                        if matches!(mode, Mode::Play | Mode::Teach) {
                            self.active_skill = skill.unwrap_or_default().to_owned();
                        }
                        let mut response = self.response(seq, ResponseCode::Ok, "");
                        response.mode = mode.as_u32();
                        response
                    }
                    Err(refusal) => {
                        let reason = refusal.to_string();
                        self.response(seq, ResponseCode::Refused, &reason)
                    }
                };
            }
            if Instant::now() > deadline {
                return self.response(
                    seq,
                    ResponseCode::InternalError,
                    "the control loop did not answer in time",
                );
            }
            std::thread::sleep(Duration::from_micros(100));
        }
    }

    /// Lends the loop the recording buffer before a teach, unless it holds it. Queued before the
    /// teach command, which the loop applies only after taking the buffers queued before it. The
    /// buffer is allocated (and, under mlockall, locked) only for teaching: holding and playing
    /// do not keep it resident.
    fn lend_buffer(&mut self) {
        if self.buffer_lent {
            return;
        }
        let buffer = Box::new(Recording::with_capacity(self.setup.teach_capacity));
        self.buffer_lent = self.queues.buffers.offer(buffer).is_ok();
    }

    /// Stores a finished recording as the next demonstration of the skill taught, then frees
    /// its buffer (the next teach lends a new one).
    fn store_recording(&mut self, recording: Box<Recording>) -> Result<String, StoreError> {
        self.buffer_lent = false;
        let result = match self.teach_skill.take() {
            None => Err(StoreError::NoSkill),
            Some(skill) => self.store_demo(&skill, &recording),
        };
        drop(recording);
        match &result {
            Ok(message) => tracing::info!("{message}"),
            Err(error) => tracing::warn!("{error}"),
        }
        result
    }

    /// Stores `recording` as the next demonstration of `skill`; says which.
    fn store_demo(&mut self, skill: &str, recording: &Recording) -> Result<String, StoreError> {
        let n = recording.joints();
        let mut q = vec![Vec::with_capacity(recording.len()); n];
        for row in recording.joint_angles() {
            for (column, &value) in q.iter_mut().zip(row) {
                column.push(value);
            }
        }
        let t = recording.times().to_vec();
        let demo = Demo::new(format!("teach {skill}"), self.setup.joints.clone(), t, q)?;
        let samples = demo.len();
        let n = self.book.add_demo(skill, &demo)?;
        Ok(format!(
            "stored demonstration {n} of {skill:?} ({samples} samples)"
        ))
    }

    fn serve_demo(&mut self, active: &DemosActiveRequest) {
        let raw = active.raw();
        let outcome = self.uploads.accept(active.request(), &raw);
        let (code, received, reason) = match outcome {
            ChunkOutcome::Accepted { received } => (ResponseCode::Ok, received, String::new()),
            ChunkOutcome::Complete {
                skill,
                demo,
                received,
            } => match self.book.add_demo(&skill, &demo) {
                Ok(n) => (
                    ResponseCode::Ok,
                    received,
                    format!("stored as demonstration {n} of {skill:?}"),
                ),
                Err(error) => (store_code(&error), received, error.to_string()),
            },
            ChunkOutcome::Refused { code, reason } => (code, 0, reason),
        };
        self.response_seq += 1;
        let mut ack = DemoAck::new(&raw, code, received, &reason);
        ack.seq = self.response_seq;
        ack.stamp_ns = monotonic_ns();
        let _ = active.respond(&ack);
    }

    fn status(&mut self) -> DaemonStatus {
        self.status_seq += 1;
        let shared = &self.shared;
        let lateness = shared.lateness.summary();
        let mode = self.mode();
        let fault_rule = FaultRule::try_from(shared.fault_rule.load(Ordering::Relaxed))
            .unwrap_or(FaultRule::None);
        if !matches!(mode, Mode::Play | Mode::Teach) {
            self.active_skill.clear();
        }
        DaemonStatus {
            seq: self.status_seq,
            stamp_ns: monotonic_ns(),
            sim_time_ns: shared.sim_time_ns.load(Ordering::Relaxed),
            cycles: shared.cycles.load(Ordering::Relaxed),
            overruns: shared.overruns.load(Ordering::Relaxed),
            command_failures: shared.command_failures.load(Ordering::Relaxed),
            lateness_median_ns: lateness.median_ns,
            lateness_p99_ns: lateness.p99_ns,
            lateness_max_ns: lateness.max_ns,
            state_age_ns: shared.state_age_ns.load(Ordering::Relaxed),
            mode: mode.as_u32(),
            fault_joint: if mode == Mode::Fault {
                shared.fault_joint.load(Ordering::Relaxed)
            } else {
                -1
            },
            fault_rule: if mode == Mode::Fault {
                fault_rule.as_u32()
            } else {
                FaultRule::None.as_u32()
            },
            clock: self.setup.clock.as_u32(),
            sched: if self.setup.fifo {
                SchedMode::Fifo
            } else {
                SchedMode::Other
            }
            .as_u32(),
            ready: shared.ready.load(Ordering::Relaxed),
            training: self.trainer.state().as_u32(),
            skill_count: self.book.names().len() as u32,
            count: self.setup.joints.len() as u32,
            follow: match mode {
                Mode::Play => FollowStatus::try_from(shared.follow.load(Ordering::Relaxed))
                    .unwrap_or(FollowStatus::Off),
                _ => FollowStatus::Off,
            }
            .as_u32(),
            training_progress: self.trainer.progress().clamp(0.0, 1.0),
            active_skill: write_text_truncated(&self.active_skill),
            training_skill: write_text_truncated(self.trainer.skill()),
            fault_reason: if mode == Mode::Fault {
                write_text_truncated(&self.fault_reason)
            } else {
                write_text_truncated("")
            },
        }
    }
}

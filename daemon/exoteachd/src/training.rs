//! The training worker: trains skills on its own thread, so that training never blocks the control
//! loop or the request thread. Jobs and results travel over channels (neither end is real-time).

use std::path::PathBuf;
use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel};
use std::time::{SystemTime, UNIX_EPOCH};

use shared_types::TrainingState;

use exoteach_learn::config::LearnConfig;
use exoteach_learn::demo::Demo;
use exoteach_learn::limits::JointRange;
use exoteach_learn::skill::{Skill, TrainingRecord};
use exoteach_learn::train::{Progress, TrainError, train};

use super::skills::{BookError, read_demo};
use super::storage::ReadError;

/// What to train.
pub struct Job {
    /// The skill's name.
    pub skill: String,
    /// Its demonstrations' numbers and files, read by the worker (demonstrations live on disk).
    pub demo_files: Vec<(u32, PathBuf)>,
    /// The largest file the worker reads (`storage.max_file_bytes`).
    pub max_file_bytes: u64,
    /// The learner's settings.
    pub config: LearnConfig,
    /// The robot's joint ranges (demonstrations outside them are refused, the trajectory clamped).
    pub ranges: Vec<JointRange>,
}

enum Event {
    Progress(f64),
    Done(String, Result<Skill, TrainingFailure>),
}

/// The worker cannot start or take a job.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrainerError {
    /// The thread could not be started.
    #[error("cannot start the training thread: {0}")]
    Spawn(std::io::Error),
    /// A training runs.
    #[error("skill {skill:?} is being trained; retry later")]
    Busy {
        /// The skill it trains.
        skill: String,
    },
    /// The worker thread has ended.
    #[error("the training thread has stopped")]
    Stopped,
}

/// Why a training produced no stored skill.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrainingFailure {
    /// A demonstration file could not be read or is not valid.
    #[error("demonstration {number}: {source}")]
    Demo {
        /// Its number.
        number: u32,
        /// Why.
        source: ReadError,
    },
    /// The learner refused the demonstrations or the settings.
    #[error(transparent)]
    Learn(#[from] TrainError),
    /// The trained skill could not be stored or played.
    #[error(transparent)]
    Store(#[from] BookError),
}

/// The worker and what it last reported.
pub struct Trainer {
    jobs: Option<Sender<Job>>,
    events: Receiver<Event>,
    state: TrainingState,
    skill: String,
    progress: f64,
    last_error: Option<String>,
}

/// A finished training.
pub struct Finished {
    /// The skill's name.
    pub skill: String,
    /// The trained skill or why training failed.
    pub result: Result<Skill, TrainingFailure>,
}

/// Gives the calling thread (and the threads it starts: training runs the joints in parallel)
/// the lowest normal priority, nice 19, so that training never competes on equal terms with the
/// control thread when that runs without SCHED_FIFO. Best effort: a refusal changes nothing.
fn yield_to_the_loop() {
    // SAFETY: setpriority takes plain integers; with PRIO_PROCESS and who = 0 Linux changes the
    // calling thread's nice value only (nice is per thread), which threads it starts inherit.
    unsafe {
        libc::setpriority(libc::PRIO_PROCESS, 0, 19);
    }
}

impl Trainer {
    /// Starts the worker thread.
    pub fn spawn() -> Result<Trainer, TrainerError> {
        let (jobs, job_inbox) = channel::<Job>();
        let (event_outbox, events) = channel();
        // The worker is detached: at shutdown a training in progress is abandoned (nothing of it
        // was stored), so the daemon's exit never waits for it.
        std::thread::Builder::new()
            .name("exoteachd-train".into())
            .stack_size(shared_types::rt::WORKER_STACK_BYTES)
            .spawn(move || {
                yield_to_the_loop();
                // At nice 19 the joints may train on every core: the control loop comes first.
                let threads = std::thread::available_parallelism().map_or(1, |t| t.get());
                while let Ok(job) = job_inbox.recv() {
                    let started = std::time::Instant::now();
                    // 1 only once the skill is stored (`conclude`).
                    let mut report = |p: &Progress| {
                        let _ = event_outbox.send(Event::Progress(p.fraction().min(0.99)));
                    };
                    let result = job
                        .demo_files
                        .iter()
                        .map(|(number, path)| {
                            read_demo(path, job.max_file_bytes).map_err(|source| {
                                TrainingFailure::Demo {
                                    number: *number,
                                    source,
                                }
                            })
                        })
                        .collect::<Result<Vec<Demo>, TrainingFailure>>()
                        .and_then(|demos| {
                            let mut skill = train(
                                &demos,
                                &job.config,
                                Some(&job.ranges),
                                threads,
                                &mut report,
                            )?;
                            skill.training = Some(TrainingRecord::new(
                                utc_datetime(SystemTime::now()),
                                started.elapsed(),
                            ));
                            Ok(skill)
                        });
                    if event_outbox.send(Event::Done(job.skill, result)).is_err() {
                        break;
                    }
                }
            })
            .map_err(TrainerError::Spawn)?;
        Ok(Trainer {
            jobs: Some(jobs),
            events,
            state: TrainingState::Idle,
            skill: String::new(),
            progress: 0.0,
            last_error: None,
        })
    }

    /// Starts a job, unless one runs.
    pub fn start(&mut self, job: Job) -> Result<(), TrainerError> {
        if self.state == TrainingState::Running {
            return Err(TrainerError::Busy {
                skill: self.skill.clone(),
            });
        }
        let skill = job.skill.clone();
        let sent = self.jobs.as_ref().map(|jobs| jobs.send(job).is_ok());
        if sent != Some(true) {
            return Err(TrainerError::Stopped);
        }
        self.state = TrainingState::Running;
        self.skill = skill;
        self.progress = 0.0;
        self.last_error = None;
        Ok(())
    }

    /// Collects the worker's reports; returns a training that just finished.
    pub fn poll(&mut self) -> Option<Finished> {
        loop {
            match self.events.try_recv() {
                Ok(Event::Progress(p)) => self.progress = p,
                Ok(Event::Done(skill, result)) => return Some(Finished { skill, result }),
                Err(TryRecvError::Empty) => return None,
                Err(TryRecvError::Disconnected) => {
                    if self.state == TrainingState::Running {
                        self.state = TrainingState::Failed;
                        self.last_error = Some("the training thread stopped".into());
                    }
                    return None;
                }
            }
        }
    }

    /// Records how a finished training ended (after the skill was stored, or not).
    pub fn conclude(&mut self, outcome: &Result<(), TrainingFailure>) {
        match outcome {
            Ok(()) => {
                self.state = TrainingState::Done;
                self.progress = 1.0;
            }
            Err(failure) => {
                self.state = TrainingState::Failed;
                self.last_error = Some(failure.to_string());
            }
        }
    }

    /// The worker's state.
    pub fn state(&self) -> TrainingState {
        self.state
    }

    /// The skill trained last (or now).
    pub fn skill(&self) -> &str {
        &self.skill
    }

    /// Progress of the running training, 0..=1.
    pub fn progress(&self) -> f64 {
        self.progress
    }

    /// Why the last training failed.
    pub fn last_error(&self) -> Option<&str> {
        self.last_error.as_deref()
    }
}

/// `time` as a TOML date-time in UTC to the second (a clock before 1970 gives the epoch).
fn utc_datetime(time: SystemTime) -> toml::value::Datetime {
    let unix_s = time.duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let t = shared_types::time::UtcTime::from_unix_seconds(unix_s);
    toml::value::Datetime {
        date: Some(toml::value::Date {
            year: t.year.clamp(0, 9999) as u16,
            month: t.month as u8,
            day: t.day as u8,
        }),
        time: Some(toml::value::Time {
            hour: t.hour as u8,
            minute: t.minute as u8,
            second: t.second as u8,
            nanosecond: 0,
        }),
        offset: Some(toml::value::Offset::Z),
    }
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use super::{UNIX_EPOCH, utc_datetime, yield_to_the_loop};

    /// Dates from GNU `date -u -d @SECONDS`: a leap day of a year divisible by 400, this one.
    #[test]
    fn training_end_times_are_utc_calendar_dates() {
        for (unix_s, expected) in [
            (0, "1970-01-01T00:00:00Z"),
            (951_782_400, "2000-02-29T00:00:00Z"),
            (1_798_115_255, "2026-12-24T12:27:35Z"),
        ] {
            let time = UNIX_EPOCH + Duration::from_secs(unix_s);
            assert_eq!(utc_datetime(time).to_string(), expected);
        }
    }

    /// The calling thread's nice value (getpriority of the thread: nice is per thread on Linux).
    fn nice() -> i32 {
        // SAFETY: getpriority takes plain integers; errno is cleared first so that a return of
        // -1 can be told from an error (none is possible for the calling thread).
        unsafe {
            *libc::__errno_location() = 0;
            libc::getpriority(libc::PRIO_PROCESS, 0)
        }
    }

    #[test]
    fn the_worker_and_the_threads_it_starts_run_at_nice_19() {
        let before = nice();
        let (worker, child) = std::thread::spawn(|| {
            yield_to_the_loop();
            let child = std::thread::spawn(nice).join().expect("child");
            (nice(), child)
        })
        .join()
        .expect("worker");
        assert_eq!((worker, child), (19, 19));
        assert_eq!(nice(), before, "only the worker's own threads");
    }
}

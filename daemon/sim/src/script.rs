//! The teacher's script, a pure state machine (no clock, no I/O): per demonstration, guide the
//! arm to the start, teach, perform, stop teaching, go idle; then hold, train, play and watch the
//! playback to its end. The driver feeds it the arm's state and asks what to do.

use exoteach_control::minjerk::{ApproachConfig, MinJerk};
use exoteach_learn::trajectory::Trajectory;
use shared_types::{MAX_JOINTS, Mode, PlayOptions};

use super::human::{Performance, Variation};
use super::patient::{Patient, PatientCycle, PatientPlan, PatientPlayback};
use super::prng::Rng;
use super::task::Task;
use super::teacher::{Guide, Impedance, Reposition};

/// Joint speed of the hand between demonstrations (peak of a minimum-jerk move), rad/s.
const REPOSITION_SPEED: f64 = 1.0;
/// Time the hand keeps still before asking to teach, s.
const SETTLE_SECONDS: f64 = 0.3;
/// How long after the patient's end a playback may go on before the patient stops it, s.
const PATIENT_GRACE_SECONDS: f64 = 3.0;

/// A request the teacher makes to the daemon (the driver adds the skill's name).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Ask {
    /// Go idle.
    Stop,
    /// Hold the current posture.
    Hold,
    /// Start recording a demonstration.
    Teach,
    /// Finish the recording.
    TeachStop,
    /// Train the skill.
    Train,
    /// Play the skill, at the taught pace or following the wearer.
    Play(PlayOptions),
}

/// What the teacher does in one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick {
    /// The hand's torque on the joints.
    pub tau: [f64; MAX_JOINTS],
    /// A request to make now (the daemon applies it from the next cycle on).
    pub ask: Option<Ask>,
    /// Waiting for the training to finish (the driver reports it with [`Script::trained`]).
    pub awaiting_training: bool,
    /// The playback is on: the driver records the tracking samples.
    pub recording: bool,
    /// The session is over.
    pub done: bool,
}

/// Where the session is; also what progress the user sees.
#[derive(Debug, Clone, PartialEq)]
pub enum Phase {
    /// Going idle before anything.
    Start,
    /// Guiding the arm to the start of demonstration `demo` (0-based).
    Reposition {
        /// Which demonstration comes next.
        demo: usize,
        /// The cycle the move began.
        from: u64,
        /// The move.
        segment: Reposition,
    },
    /// Performing demonstration `demo`, which began at cycle `from`.
    Demo {
        /// Which demonstration.
        demo: usize,
        /// Its first cycle (the daemon's first recorded sample).
        from: u64,
    },
    /// Demonstration `demo` is stored; going idle (or holding after the last one).
    AfterDemo {
        /// Which demonstration.
        demo: usize,
    },
    /// Waiting for the daemon to train.
    Training,
    /// Watching the playback, which began at cycle `from`.
    Playing {
        /// Its first cycle.
        from: u64,
        /// Whether the daemon has been seen in play mode yet.
        seen_play: bool,
    },
    /// The patient guides the arm to the start of patient playback `playback` (0: fixed pace,
    /// 1: follow).
    PatientMove {
        /// Which playback comes next.
        playback: usize,
        /// The cycle the move began.
        from: u64,
        /// The move.
        segment: Reposition,
    },
    /// The patient wears the arm during a playback that began at cycle `from`; the patient
    /// starts at cycle `start`, when the daemon's approach to the skill's first posture ends.
    PatientPlay {
        /// Which playback.
        playback: usize,
        /// Its first cycle.
        from: u64,
        /// The patient's first cycle.
        start: u64,
        /// Whether the daemon has been seen in play mode yet.
        seen_play: bool,
    },
    /// Finished.
    Done,
}

/// The simulated teacher of one session.
#[derive(Debug)]
pub struct Script {
    task: Task,
    impedance: Impedance,
    performances: Vec<Performance>,
    dt: f64,
    phase: Phase,
    /// A request made and not yet answered.
    pending: Option<Ask>,
    /// Where the hand holds the arm when not guiding a demonstration.
    hold: [f64; MAX_JOINTS],
    /// The patient, if the session has one.
    patient: Option<PatientState>,
}

/// Loads the trained skill's trajectory once the training is done (the script does no I/O).
pub struct SkillSource(pub Box<dyn FnMut() -> Result<Trajectory, String>>);

impl std::fmt::Debug for SkillSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SkillSource")
    }
}

/// What the script needs to play the skill to a patient after the teacher's playback.
#[derive(Debug)]
pub struct PatientSetup {
    /// The patient's pace and stop.
    pub plan: PatientPlan,
    /// The seed of its hesitation and tremor.
    pub seed: u64,
    /// The daemon's approach rule (its `[approach]` table).
    pub approach: ApproachConfig,
    /// The joints' velocity limits, rad/s (the approach's timing).
    pub velocity: Vec<f64>,
    /// The trained skill.
    pub skill: SkillSource,
}

/// The patient's part of a session.
#[derive(Debug)]
struct PatientState {
    setup: PatientSetup,
    /// The patient and the skill's first posture, once the skill is loaded.
    ready: Option<(Patient, Trajectory)>,
    playbacks: Vec<PatientPlayback>,
}

/// The daemon's reason when it refused a request or its training failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct Refusal(pub String);

/// The daemon's answer to a request (or the end of its training).
pub type Answer = Result<(), Refusal>;

/// Why the session cannot go on.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ScriptError {
    /// The daemon refused a request.
    #[error("the daemon refused {ask:?}: {reason}")]
    Refused {
        /// The request.
        ask: Ask,
        /// The daemon's reason.
        reason: String,
    },
    /// Training failed.
    #[error("training failed: {0}")]
    Training(String),
    /// The daemon went into fault.
    #[error("the daemon went into fault during {phase}")]
    Fault {
        /// What the session was doing.
        phase: String,
    },
    /// The trained skill cannot be played to the patient.
    #[error("the patient cannot use the trained skill: {0}")]
    Patient(String),
}

impl Script {
    /// A session teaching `task` `demos` times, with variations drawn from `seed`, at a control
    /// period of `dt` seconds. Demonstration i draws from its own stream, so that asking for more
    /// demonstrations does not change the first ones.
    pub fn new(task: Task, demos: usize, seed: u64, dt: f64) -> Self {
        let variation = Variation::default();
        let performances = (0..demos)
            .map(|i| {
                let mut rng = Rng::fork(seed, i as u64);
                Performance::draw(&mut rng, &variation, task.nominal, task.n_joints())
            })
            .collect();
        let impedance = task.hand.clone();
        let mut hold = [0.0; MAX_JOINTS];
        let start = task.start();
        hold[..start.len()].copy_from_slice(&start);
        Script {
            task,
            impedance,
            performances,
            dt,
            phase: Phase::Start,
            pending: None,
            hold,
            patient: None,
        }
    }

    /// After the teacher's playback, the skill is played to the patient of `setup` twice: at
    /// the taught pace, then following it.
    pub fn with_patient(mut self, setup: PatientSetup) -> Self {
        self.patient = Some(PatientState {
            setup,
            ready: None,
            playbacks: Vec::new(),
        });
        self
    }

    /// The patient playbacks so far, and the patient (once the skill was loaded).
    pub fn patient(&self) -> Option<(&[PatientPlayback], Option<&Patient>)> {
        self.patient
            .as_ref()
            .map(|p| (p.playbacks.as_slice(), p.ready.as_ref().map(|r| &r.0)))
    }

    /// Whether the daemon's tracking samples of this phase are the session's record.
    pub fn recording(&self) -> bool {
        matches!(
            self.phase,
            Phase::Playing { .. } | Phase::PatientPlay { .. }
        )
    }

    /// The task.
    pub fn task(&self) -> &Task {
        &self.task
    }

    /// The performances, one per demonstration.
    pub fn performances(&self) -> &[Performance] {
        &self.performances
    }

    /// Where the session is.
    pub fn phase(&self) -> &Phase {
        &self.phase
    }

    /// What to do at `cycle`, with the arm at `q`, `dq` and the daemon in `mode` (the newest the
    /// driver knows). Call once per cycle; after an [`Ask`], call [`Script::answered`] before the
    /// next cycle.
    pub fn tick(
        &mut self,
        cycle: u64,
        q: &[f64],
        dq: &[f64],
        mode: Option<Mode>,
    ) -> Result<Tick, ScriptError> {
        let n = self.task.n_joints();
        let mut tick = Tick {
            tau: [0.0; MAX_JOINTS],
            ask: None,
            awaiting_training: false,
            recording: false,
            done: false,
        };
        if mode == Some(Mode::Fault) {
            return Err(ScriptError::Fault {
                phase: self.progress(),
            });
        }
        let (mut q_h, mut dq_h) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
        q_h[..n].copy_from_slice(&self.hold[..n]);
        let mut hands_on = true;
        match &mut self.phase {
            Phase::Start => {
                tick.ask = Some(Ask::Stop);
            }
            Phase::Reposition { from, segment, .. } => {
                let t = cycle.saturating_sub(*from) as f64 * self.dt;
                segment.reference(t, &mut q_h[..n], &mut dq_h[..n]);
                if t >= segment.duration + SETTLE_SECONDS {
                    tick.ask = Some(Ask::Teach);
                }
            }
            Phase::Demo { demo, from } => {
                let performance = &self.performances[*demo];
                let guide = Guide::new(&self.task, performance);
                let t = cycle.saturating_sub(*from) as f64 * self.dt;
                guide.reference(t, &mut q_h[..n], &mut dq_h[..n]);
                if t >= guide.duration() {
                    self.hold[..n].copy_from_slice(&q_h[..n]);
                    tick.ask = Some(Ask::TeachStop);
                }
            }
            Phase::AfterDemo { demo } => {
                tick.ask = Some(if *demo + 1 < self.performances.len() {
                    Ask::Stop
                } else {
                    Ask::Train
                });
                hands_on = *demo + 1 < self.performances.len();
            }
            Phase::Training => {
                hands_on = false;
                tick.awaiting_training = true;
            }
            Phase::Playing { seen_play, .. } => {
                hands_on = false;
                tick.recording = true;
                match mode {
                    Some(Mode::Play) => *seen_play = true,
                    Some(_) if *seen_play => {
                        tick.recording = false;
                        if self.patient.is_some() {
                            tick.ask = Some(Ask::Stop);
                        } else {
                            self.phase = Phase::Done;
                            tick.done = true;
                        }
                    }
                    _ => {}
                }
            }
            Phase::PatientMove {
                playback,
                from,
                segment,
            } => {
                let t = cycle.saturating_sub(*from) as f64 * self.dt;
                segment.reference(t, &mut q_h[..n], &mut dq_h[..n]);
                if t >= segment.duration + SETTLE_SECONDS {
                    tick.ask = Some(Ask::Play(match &self.patient {
                        Some(p) if *playback == 1 => {
                            PlayOptions::following(1.0, p.setup.plan.assist)
                        }
                        _ => PlayOptions::fixed(1.0),
                    }));
                }
            }
            Phase::PatientPlay {
                start, seen_play, ..
            } => {
                tick.recording = true;
                let Some(state) = self.patient.as_mut() else {
                    return Err(ScriptError::Patient("no patient".into()));
                };
                let (Some((patient, _)), Some(playback)) =
                    (state.ready.as_ref(), state.playbacks.last_mut())
                else {
                    return Err(ScriptError::Patient("the skill is not loaded".into()));
                };
                let t = (cycle as f64 - *start as f64) * self.dt;
                let phase = patient.reference(t, &mut q_h[..n], &mut dq_h[..n]);
                let playing = mode == Some(Mode::Play);
                *seen_play |= playing;
                let over = t >= patient.timing().duration();
                let cut =
                    over && playing && t >= patient.timing().duration() + PATIENT_GRACE_SECONDS;
                if (over && *seen_play && !playing) || cut {
                    playback.cut = cut;
                    tick.recording = false;
                    tick.ask = Some(Ask::Stop);
                } else if cycle >= *start {
                    self.impedance.torque(
                        &q_h[..n],
                        &dq_h[..n],
                        &q[..n],
                        &dq[..n],
                        &mut tick.tau[..n],
                    );
                    playback.cycles.push(PatientCycle {
                        cycle,
                        phase,
                        standing_still: patient.timing().stop().contains(&t),
                        tau: tick.tau,
                    });
                    hands_on = false;
                }
            }
            Phase::Done => {
                hands_on = false;
                tick.done = true;
            }
        }
        if hands_on {
            self.impedance
                .torque(&q_h[..n], &dq_h[..n], &q[..n], &dq[..n], &mut tick.tau[..n]);
        }
        if let Some(ask) = tick.ask {
            self.pending = Some(ask);
        }
        Ok(tick)
    }

    /// The daemon's answer to the pending request, given at `cycle` (the cycle whose state the
    /// daemon sees next) with the arm at `q`.
    pub fn answered(&mut self, cycle: u64, q: &[f64], answer: Answer) -> Result<(), ScriptError> {
        let Some(ask) = self.pending.take() else {
            return Ok(());
        };
        if let Err(Refusal(reason)) = answer {
            return Err(ScriptError::Refused { ask, reason });
        }
        let n = self.task.n_joints();
        if ask == Ask::Stop && matches!(self.phase, Phase::Playing { .. }) {
            self.load_patient()?;
        }
        let approach = match (ask, &self.phase) {
            (Ask::Play(_), Phase::PatientMove { .. }) => self.approach_cycles(q)?,
            _ => 0,
        };
        self.phase = match (ask, &self.phase) {
            (Ask::Stop, Phase::Start) => self.reposition(0, cycle, q),
            (Ask::Stop, Phase::AfterDemo { demo }) => self.reposition(demo + 1, cycle, q),
            (Ask::Teach, Phase::Reposition { demo, .. }) => Phase::Demo {
                demo: *demo,
                from: cycle,
            },
            (Ask::TeachStop, Phase::Demo { demo, .. }) => Phase::AfterDemo { demo: *demo },
            (Ask::Train, _) => Phase::Training,
            (Ask::Stop, Phase::Playing { .. }) => self.patient_move(0, cycle, q),
            (Ask::Stop, Phase::PatientPlay { playback, .. }) if *playback == 0 => {
                self.patient_move(1, cycle, q)
            }
            (Ask::Stop, Phase::PatientPlay { .. }) => Phase::Done,
            (Ask::Play(options), Phase::PatientMove { playback, .. }) => {
                let playback = *playback;
                let start = cycle + approach;
                if let Some(state) = self.patient.as_mut() {
                    state.playbacks.push(PatientPlayback {
                        follow: options.follow,
                        from: cycle,
                        start,
                        ..PatientPlayback::default()
                    });
                }
                Phase::PatientPlay {
                    playback,
                    from: cycle,
                    start,
                    seen_play: false,
                }
            }
            (Ask::Play(_), _) => Phase::Playing {
                from: cycle,
                seen_play: false,
            },
            (Ask::Hold, _) => {
                self.hold[..n].copy_from_slice(&q[..n]);
                self.phase.clone()
            }
            _ => self.phase.clone(),
        };
        Ok(())
    }

    /// The daemon finished training (`Err`: it failed, with the reason).
    pub fn trained(&mut self, result: Answer) -> Result<Ask, ScriptError> {
        result.map_err(|Refusal(reason)| ScriptError::Training(reason))?;
        let ask = Ask::Play(PlayOptions::fixed(1.0));
        self.pending = Some(ask);
        Ok(ask)
    }

    /// Loads the trained skill and makes the patient of it.
    fn load_patient(&mut self) -> Result<(), ScriptError> {
        let Some(state) = self.patient.as_mut() else {
            return Ok(());
        };
        let trajectory = (state.setup.skill.0)().map_err(ScriptError::Patient)?;
        let n = self.task.n_joints();
        let duration = trajectory.duration();
        let (mut dq, mut ddq) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
        let patient = Patient::new(
            &state.setup.plan,
            state.setup.seed,
            &self.task,
            duration,
            &mut |s, q| trajectory.evaluate(s * duration, q, &mut dq[..n], &mut ddq[..n]),
        );
        state.ready = Some((patient, trajectory));
        Ok(())
    }

    /// The cycles the daemon's approach from `q` to the skill's first posture lasts (its own
    /// rule: [`MinJerk::approach`] with its `[approach]` table and the velocity limits).
    fn approach_cycles(&self, q: &[f64]) -> Result<u64, ScriptError> {
        let n = self.task.n_joints();
        let Some(PatientState {
            setup,
            ready: Some((_, trajectory)),
            ..
        }) = &self.patient
        else {
            return Err(ScriptError::Patient("the skill is not loaded".into()));
        };
        let (mut first, mut dq, mut ddq) =
            ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
        trajectory.evaluate(0.0, &mut first[..n], &mut dq[..n], &mut ddq[..n]);
        let segment =
            MinJerk::approach(&q[..n], &first[..n], &setup.velocity[..n], &setup.approach)
                .map_err(|e| ScriptError::Patient(e.to_string()))?;
        Ok((segment.duration() / self.dt).ceil() as u64)
    }

    fn patient_move(&self, playback: usize, cycle: u64, q: &[f64]) -> Phase {
        let n = self.task.n_joints();
        Phase::PatientMove {
            playback,
            from: cycle,
            segment: Reposition::new(&q[..n], &self.task.start(), REPOSITION_SPEED),
        }
    }

    fn reposition(&self, demo: usize, cycle: u64, q: &[f64]) -> Phase {
        let n = self.task.n_joints();
        let start = self.task.start();
        Phase::Reposition {
            demo,
            from: cycle,
            segment: Reposition::new(&q[..n], &start, REPOSITION_SPEED),
        }
    }

    /// A short description of the phase for the user: `teaching 3/5`, `training`, `playing`.
    pub fn progress(&self) -> String {
        let total = self.performances.len();
        match &self.phase {
            Phase::Start => "starting".into(),
            Phase::Reposition { demo, .. } => {
                format!("teaching {}/{total} (moving to the start)", demo + 1)
            }
            Phase::Demo { demo, .. } | Phase::AfterDemo { demo } => {
                format!("teaching {}/{total}", demo + 1)
            }
            Phase::Training => "training".into(),
            Phase::Playing { .. } => "playing".into(),
            Phase::PatientMove { playback, .. } | Phase::PatientPlay { playback, .. } => {
                let how = if *playback == 0 {
                    "fixed pace"
                } else {
                    "follow"
                };
                format!("playing to the patient ({how})")
            }
            Phase::Done => "done".into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::TaskKind;

    /// The mode a daemon that accepts `ask` in `mode` enters (the fake daemon of these tests).
    fn daemon_mode(ask: Ask, mode: Mode) -> Mode {
        match ask {
            Ask::Stop => Mode::Idle,
            Ask::Teach => Mode::Teach,
            Ask::TeachStop | Ask::Hold => Mode::Hold,
            Ask::Train => mode,
            Ask::Play(_) => Mode::Play,
        }
    }

    /// Runs the script against an ideal daemon and arm (the arm is where the hand wants it,
    /// every request is granted at once, training takes 10 cycles, playback 50).
    #[test]
    fn a_session_teaches_n_times_then_trains_and_plays() {
        let task = Task::new(TaskKind::Reach);
        let mut script = Script::new(task, 3, 7, 1e-3);
        let q = script.task().start();
        let dq = vec![0.0; 4];
        let mut asks = Vec::new();
        let mut mode = Mode::Idle;
        let mut demo_cycles = Vec::new();
        let mut training_left = 10;
        let mut play_left = 50;
        let mut recorded = 0;
        for cycle in 0..100_000u64 {
            let tick = script.tick(cycle, &q, &dq, Some(mode)).unwrap();
            if tick.done {
                break;
            }
            if matches!(script.phase(), Phase::Demo { .. }) {
                demo_cycles.push(cycle);
            }
            if tick.recording {
                recorded += 1;
                if mode == Mode::Play {
                    play_left -= 1;
                    if play_left == 0 {
                        mode = Mode::Hold;
                    }
                }
            }
            if tick.awaiting_training {
                training_left -= 1;
                if training_left == 0 {
                    let ask = script.trained(Ok(())).unwrap();
                    asks.push(ask);
                    mode = Mode::Play;
                    script.answered(cycle + 1, &q, Ok(())).unwrap();
                }
            }
            if let Some(ask) = tick.ask {
                asks.push(ask);
                mode = daemon_mode(ask, mode);
                script.answered(cycle + 1, &q, Ok(())).unwrap();
            }
        }
        use Ask::*;
        assert_eq!(
            asks,
            vec![
                Stop,
                Teach,
                TeachStop,
                Stop,
                Teach,
                TeachStop,
                Stop,
                Teach,
                TeachStop,
                Train,
                Play(PlayOptions::fixed(1.0))
            ]
        );
        assert_eq!(*script.phase(), Phase::Done);
        // Each demonstration lasts as long as its performance: from its first cycle to the first
        // at or past its duration, so between 1 and 2 cycles more than the duration.
        let expected: f64 = script.performances().iter().map(|p| p.duration()).sum();
        let extra = demo_cycles.len() as f64 * 1e-3 - expected;
        assert!((3.0e-3 - 1e-9..6.0e-3).contains(&extra), "{extra}");
        assert_eq!(recorded, 50); // every play cycle; the one that sees hold ends the session
    }

    /// The reach's path as a trained skill of `seconds` (41 knots per joint).
    fn path_skill(task: &Task, seconds: f64) -> Trajectory {
        let knots: Vec<Vec<[f64; 2]>> = (0..task.n_joints())
            .map(|j| {
                (0..=40)
                    .map(|i| {
                        let s = i as f64 / 40.0;
                        [s, task.posture(s)[j]]
                    })
                    .collect()
            })
            .collect();
        let limits = vec![None; task.n_joints()];
        Trajectory::from_knots(
            &knots,
            exoteach_learn::interp::Interpolation::Pchip,
            seconds,
            &limits,
        )
        .unwrap()
    }

    /// After the teacher's playback (as in the test above), the ideal daemon plays each patient
    /// playback for `play` cycles (approach included), or forever when `None`.
    fn patient_session(pace: f64, play: Option<u64>) -> (Script, Vec<Ask>) {
        let task = Task::new(TaskKind::Reach);
        let skill = path_skill(&task, 4.0);
        let plan = PatientPlan::new(pace, 0.0, 0.5, 0.5).unwrap();
        let mut script = Script::new(task, 1, 7, 1e-3).with_patient(PatientSetup {
            plan,
            seed: 7,
            approach: ApproachConfig::default(),
            velocity: vec![2.0; 4],
            skill: SkillSource(Box::new(move || Ok(skill.clone()))),
        });
        let q = script.task().start();
        let dq = vec![0.0; 4];
        let (mut asks, mut mode, mut play_left) = (Vec::new(), Mode::Idle, 0u64);
        for cycle in 0..200_000u64 {
            if mode == Mode::Play && play_left > 0 {
                play_left -= 1;
                if play_left == 0 {
                    mode = Mode::Hold;
                }
            }
            let tick = script.tick(cycle, &q, &dq, Some(mode)).unwrap();
            if tick.done {
                break;
            }
            if tick.awaiting_training {
                asks.push(script.trained(Ok(())).unwrap());
                (mode, play_left) = (Mode::Play, 50);
                script.answered(cycle + 1, &q, Ok(())).unwrap();
            }
            if let Some(ask) = tick.ask {
                asks.push(ask);
                if let Ask::Play(_) = ask {
                    play_left = play.unwrap_or(0);
                }
                mode = daemon_mode(ask, mode);
                script.answered(cycle + 1, &q, Ok(())).unwrap();
            }
        }
        (script, asks)
    }

    #[test]
    fn the_patient_gets_a_fixed_then_a_follow_playback_from_the_end_of_the_approach() {
        // Pace 2: the patient's 2 s end before the daemon's 0.5 s approach and 4 s playback.
        let (script, asks) = patient_session(2.0, Some(4500));
        use Ask::*;
        let fixed = Play(PlayOptions::fixed(1.0));
        let tail = [
            fixed,
            Stop,
            fixed,
            Stop,
            Play(PlayOptions::following(1.0, 0.5)),
            Stop,
        ];
        assert_eq!(asks[asks.len() - tail.len()..], tail);
        assert_eq!(*script.phase(), Phase::Done);
        let (playbacks, patient) = script.patient().unwrap();
        let patient = patient.unwrap();
        assert_eq!(playbacks.len(), 2);
        for (playback, follow) in playbacks.iter().zip([false, true]) {
            assert_eq!(playback.follow, follow);
            // The arm is at q*(0): the approach takes its shortest 0.5 s.
            assert_eq!(playback.start, playback.from + 500);
            // Measured from the patient's start to the end of the playback (the ideal daemon
            // plays cycles from..from + 4499), every cycle.
            let cycles: Vec<u64> = playback.cycles.iter().map(|c| c.cycle).collect();
            let expected: Vec<u64> = (playback.start..playback.from + 4499).collect();
            assert!(
                cycles == expected,
                "{:?} {:?}",
                cycles.first(),
                cycles.last()
            );
            assert!(!playback.cut);
            // The true phase runs from 0 to 1 in the patient's duration, then stays at 1.
            let c = &playback.cycles;
            assert_eq!(c[0].phase, 0.0);
            let end = (patient.timing().duration() / 1e-3).ceil() as usize;
            assert!(c[end - 2].phase < 1.0 && c[end + 1].phase == 1.0);
            assert!(c.windows(2).all(|w| w[1].phase >= w[0].phase));
            // The arm stays at the start: the patient pulls it along its path.
            assert!(c[end / 2].tau[..4].iter().any(|t| t.abs() > 1.0));
        }
    }

    #[test]
    fn a_playback_that_outlasts_the_patient_by_the_grace_is_stopped() {
        let (script, _) = patient_session(1.0, None);
        let (playbacks, patient) = script.patient().unwrap();
        let duration = patient.unwrap().timing().duration();
        for playback in playbacks {
            assert!(playback.cut);
            let measured = playback.cycles.len() as f64 * 1e-3;
            assert!(
                (measured - duration - PATIENT_GRACE_SECONDS).abs() < 2e-3,
                "{measured}"
            );
        }
    }

    #[test]
    fn a_refusal_or_a_fault_ends_the_session_with_the_reason() {
        let mut script = Script::new(Task::new(TaskKind::Reach), 2, 1, 1e-3);
        let q = script.task().start();
        let tick = script.tick(0, &q, &[0.0; 4], None).unwrap();
        assert_eq!(tick.ask, Some(Ask::Stop));
        let error = script
            .answered(1, &q, Err(Refusal("no".into())))
            .unwrap_err();
        assert_eq!(error.to_string(), "the daemon refused Stop: no");
        let error = script
            .tick(1, &q, &[0.0; 4], Some(Mode::Fault))
            .unwrap_err();
        assert!(error.to_string().contains("fault"));
    }

    #[test]
    fn the_hand_pulls_towards_the_intended_posture_during_a_demonstration() {
        let mut script = Script::new(Task::new(TaskKind::Reach), 1, 1, 1e-3);
        let start = script.task().start();
        script.tick(0, &start, &[0.0; 4], None).unwrap();
        script.answered(1, &start, Ok(())).unwrap();
        // Far from the start: the hand pushes back towards it (sign of the spring).
        let mut away = start.clone();
        away[0] += 0.2;
        let tick = script.tick(1, &away, &[0.0; 4], Some(Mode::Idle)).unwrap();
        assert!(tick.tau[0] < -1.0);
        assert!(tick.tau[1..4].iter().all(|t| t.abs() < 1e-9));
    }
}

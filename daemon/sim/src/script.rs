//! The teacher's script, a pure state machine (no clock, no I/O): per demonstration, guide the
//! arm to the start, teach, perform, stop teaching, go idle; then hold, train, play and watch the
//! playback to its end. The driver feeds it the arm's state and asks what to do.

use shared_types::{MAX_JOINTS, Mode};

use super::human::{Performance, Variation};
use super::prng::Rng;
use super::task::Task;
use super::teacher::{Guide, Impedance, Reposition};

/// Joint speed of the hand between demonstrations (peak of a minimum-jerk move), rad/s.
const REPOSITION_SPEED: f64 = 1.0;
/// Time the hand keeps still before asking to teach, s.
const SETTLE_SECONDS: f64 = 0.3;

/// A request the teacher makes to the daemon (the driver adds the skill's name).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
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
    /// Play the skill.
    Play,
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
        }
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
                        self.phase = Phase::Done;
                        tick.recording = false;
                        tick.done = true;
                    }
                    _ => {}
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
        self.phase = match (ask, &self.phase) {
            (Ask::Stop, Phase::Start) => self.reposition(0, cycle, q),
            (Ask::Stop, Phase::AfterDemo { demo }) => self.reposition(demo + 1, cycle, q),
            (Ask::Teach, Phase::Reposition { demo, .. }) => Phase::Demo {
                demo: *demo,
                from: cycle,
            },
            (Ask::TeachStop, Phase::Demo { demo, .. }) => Phase::AfterDemo { demo: *demo },
            (Ask::Train, _) => Phase::Training,
            (Ask::Play, _) => Phase::Playing {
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
        self.pending = Some(Ask::Play);
        Ok(Ask::Play)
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
            Phase::Done => "done".into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::TaskKind;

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
                mode = match ask {
                    Ask::Stop => Mode::Idle,
                    Ask::Teach => Mode::Teach,
                    Ask::TeachStop | Ask::Hold => Mode::Hold,
                    Ask::Train => mode,
                    Ask::Play => Mode::Play,
                };
                script.answered(cycle + 1, &q, Ok(())).unwrap();
            }
        }
        use Ask::*;
        assert_eq!(
            asks,
            vec![
                Stop, Teach, TeachStop, Stop, Teach, TeachStop, Stop, Teach, TeachStop, Train, Play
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

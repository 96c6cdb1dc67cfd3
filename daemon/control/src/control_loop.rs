//! The control loop's step: the thin, allocation-free `update(time, period)` that reads the measured
//! state, checks safety, runs the mode, evaluates the reference, runs the controller and writes
//! the torque command (ros2_control style: configuration in [`ControlLoop::new`], activation in
//! [`ControlLoop::apply`], and the real-time call only reads and writes).
//!
//! Nothing here allocates, locks, does I/O or panics. The thread around it (the daemon's loop
//! thread) moves messages between the robot and this step.

mod state;

use std::sync::Arc;

use shared_types::{FaultRule, MAX_JOINTS, Mode, PlayOptions, ValidationError};
use sim_plant::data::Data;
use sim_plant::model::Model;

use crate::follow::{FollowConfig, FollowState, Follower, PhaseModel};
use crate::minjerk::{ApproachConfig, MinJerk};
use crate::modes::{Event, Refusal, transition};
use crate::pid::{ModelTorque, Pid};
use crate::recording::Recording;
use crate::safety::{
    FaultTorque, Plausibility, PositionBounds, Rule, SafetyLimits, StateStamp, Violation,
};
use crate::{JointVec, Motion};
use state::{Desired, FollowStep, Phase, Playback, Start, State, Teaching};

/// Why motion and reset are refused before the plant has sent a fresh state.
const NO_FRESH_STATE: &str = "no fresh joint state from the plant; wait until it runs";

/// Something the loop can play: a joint trajectory with analytic derivatives, evaluated in O(log K)
/// without allocating (the learner's `Trajectory`).
pub trait Reference: Send + Sync {
    /// Length in seconds at speed 1.
    fn duration(&self) -> f64;
    /// Number of joints.
    fn n_joints(&self) -> usize;
    /// q*(t), dq*(t), ddq*(t) of the first `n_joints()` entries; `t` clamped to the duration.
    fn evaluate(&self, t: f64, q: &mut [f64], dq: &mut [f64], ddq: &mut [f64]);
    /// The model following the wearer needs; `None` for a reference that can only be played at
    /// a fixed pace (a skill trained before the phase table existed).
    fn phase_model(&self) -> Option<&PhaseModel> {
        None
    }
}

/// A shared trajectory handed to the loop; the loop hands it back instead of dropping it.
pub type SharedReference = Arc<dyn Reference>;

/// A request the loop acts on (from the request thread, through a preallocated queue).
pub enum Command {
    /// Hold the current posture.
    Hold,
    /// Go idle.
    Stop,
    /// Leave fault.
    Reset,
    /// Start recording a demonstration.
    Teach,
    /// Finish the recording (the loop then offers it to the request thread).
    TeachStop,
    /// Approach the start of `reference`, then track it at `options.speed` times its speed, or
    /// follow the wearer.
    Play {
        /// The trajectory.
        reference: SharedReference,
        /// Pace, following and assistance.
        options: PlayOptions,
    },
}

impl Command {
    /// The event of the mode table this request is.
    pub fn event(&self) -> Event {
        match self {
            Command::Hold => Event::Hold,
            Command::Stop => Event::Stop,
            Command::Reset => Event::Reset,
            Command::Teach => Event::Teach,
            Command::TeachStop => Event::TeachStop,
            Command::Play { .. } => Event::Play,
        }
    }
}

/// The measured state the loop reads each cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensed {
    /// Positions and velocities.
    pub motion: Motion,
    /// Age of this state (realtime: wall clock; lockstep: 0, or how long the plant kept silent).
    pub age_ns: u64,
    /// The state's number and time when it arrived this cycle; `None` when the cycle runs on a
    /// state it had already (then it is not compared with the previous one again).
    pub stamp: Option<StateStamp>,
}

/// Why the loop is in fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    /// A safety rule, with the joint.
    Safety(Violation),
    /// A joint state that breaks a field rule (for example NaN, or the wrong joint count).
    Message(ValidationError),
    /// The emergency stop was pressed.
    EmergencyStop,
}

impl Fault {
    /// The joint as the status carries it, -1 for none.
    pub fn joint_code(&self) -> i32 {
        match self {
            Fault::Safety(violation) => violation.joint_code(),
            Fault::Message(_) | Fault::EmergencyStop => -1,
        }
    }

    /// The rule as the status carries it.
    pub fn rule(&self) -> FaultRule {
        match self {
            Fault::Safety(violation) => match violation.rule {
                Rule::Watchdog { .. } => FaultRule::StateTimeout,
                Rule::NonFinitePosition(_) | Rule::NonFiniteVelocity(_) => FaultRule::NonFinite,
                Rule::BelowLowerLimit { .. } | Rule::AboveUpperLimit { .. } => {
                    FaultRule::PositionLimit
                }
                Rule::Velocity { .. } => FaultRule::VelocityLimit,
                Rule::PositionJump { .. } => FaultRule::PositionJump,
                Rule::SequenceRepeat { .. } => FaultRule::SequenceRepeat,
                Rule::VelocityMismatch { .. } => FaultRule::VelocityMismatch,
            },
            Fault::Message(ValidationError::NonFinite { .. }) => FaultRule::NonFinite,
            Fault::Message(_) => FaultRule::InvalidMessage,
            Fault::EmergencyStop => FaultRule::EmergencyStop,
        }
    }
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fault::Safety(violation) => write!(f, "{} ({violation})", self.rule()),
            Fault::Message(error) => write!(f, "{}: plant state {error}", self.rule()),
            Fault::EmergencyStop => write!(f, "{}: the emergency stop was pressed", self.rule()),
        }
    }
}

/// What the idle mode commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum IdleTorque {
    /// No torque at all: the arm hangs.
    Zero,
    /// The model's gravity torque: the arm floats where it is put.
    Gravity,
}

/// The static set-up of the loop: the robot model, limits, gains and options.
pub struct LoopSetup {
    /// The controller's model of the robot.
    pub model: Model,
    /// The safety limits.
    pub limits: SafetyLimits,
    /// The controller (gains and filter), not yet active.
    pub pid: Pid,
    /// What the controller adds as model torque.
    pub model_torque: ModelTorque,
    /// How playback approaches the first posture.
    pub approach: ApproachConfig,
    /// What idle commands.
    pub idle: IdleTorque,
    /// How playback follows the wearer.
    pub follow: FollowConfig,
}

/// What no mode changes: the model, the limits, the controller and the options.
struct Controller {
    n: usize,
    model: Model,
    data: Data,
    limits: SafetyLimits,
    pid: Pid,
    model_torque: ModelTorque,
    approach: ApproachConfig,
    idle: IdleTorque,
    follow: FollowConfig,
}

impl Controller {
    /// The model's gravity torque at `q`, into `tau`.
    fn gravity(&mut self, q: &JointVec, tau: &mut JointVec) {
        let n = self.n;
        let g = sim_plant::rnea::gravity(&self.model, &mut self.data, &q[..n]);
        *tau = [0.0; MAX_JOINTS];
        tau[..n].copy_from_slice(g);
    }

    /// Clamps each torque to the joint's effort limit (a non-finite one to zero).
    fn saturate(&self, tau: &mut JointVec) {
        let effort = self.limits.effort();
        for (tau, &limit) in tau.iter_mut().zip(effort).take(self.n) {
            *tau = if tau.is_finite() {
                tau.clamp(-limit, limit)
            } else {
                0.0
            };
        }
    }

    /// Each joint's inertia about its axis at `q` (the diagonal of the mass matrix, CRBA), kg m^2.
    fn inertia(&mut self, q: &JointVec) -> JointVec {
        let n = self.n;
        sim_plant::crba::crba(&self.model, &mut self.data, &q[..n]);
        let m = self.data.mass_matrix();
        let mut out = [0.0; MAX_JOINTS];
        for (i, out) in out.iter_mut().enumerate().take(n) {
            *out = m[(i, i)];
        }
        out
    }

    /// The model's inverse dynamics along the desired motion, into the first n entries of `tau`.
    fn inverse_dynamics(&mut self, desired: &Desired, tau: &mut JointVec) {
        let n = self.n;
        let id = sim_plant::rnea::rnea(
            &self.model,
            &mut self.data,
            &desired.motion.q[..n],
            &desired.motion.dq[..n],
            &desired.ddq[..n],
        );
        tau[..n].copy_from_slice(id);
    }

    /// The model's gravity torque at `q`.
    fn gravity_of(&mut self, q: &JointVec) -> JointVec {
        let mut g = [0.0; MAX_JOINTS];
        self.gravity(q, &mut g);
        g
    }

    /// The posture hold keeps from `measured`: at rest, pulled inside the soft limits.
    fn hold_posture(&self, measured: &Motion) -> Motion {
        let mut posture = Motion {
            q: measured.q,
            dq: [0.0; MAX_JOINTS],
        };
        let (lower, upper) = (self.limits.lower(), self.limits.upper());
        for i in 0..self.n {
            posture.q[i] = posture.q[i].clamp(lower[i], upper[i]);
        }
        posture
    }
}

/// What the loop hands to the request thread and takes back from it, one slot each.
struct Handoff {
    /// The empty recording buffer, outside teach (None while it is being stored).
    buffer: Option<Box<Recording>>,
    /// A finished demonstration.
    finished: Option<Box<Recording>>,
    /// Trajectories no longer played.
    retired: [Option<SharedReference>; 2],
    /// The last update entered fault.
    new_fault: bool,
}

/// The control loop's state.
pub struct ControlLoop {
    controller: Controller,
    state: State,
    /// The position bounds checked: the soft limits, or a recovery bound after a reset.
    bounds: PositionBounds,
    /// The last state read that could be used.
    sensed: Option<Motion>,
    /// The last update ran on a fresh, finite, plausible state (motion and reset need one).
    fresh: bool,
    /// The checks between consecutive states.
    plausibility: Plausibility,
    handoff: Handoff,
    /// Following's state, preallocated (it holds the filter's grid).
    follower: Box<Follower>,
    // The outputs of the last update.
    desired: Desired,
    model_tau: JointVec,
    tau: JointVec,
}

impl ControlLoop {
    /// A loop in idle, with an empty teach recording of `teach_capacity` samples (allocated now);
    /// 0: none until [`ControlLoop::give_buffer`] lends one (teach is refused until then).
    pub fn new(setup: LoopSetup, teach_capacity: usize) -> ControlLoop {
        let n = setup.model.nv().min(MAX_JOINTS);
        let data = Data::new(&setup.model);
        ControlLoop {
            bounds: setup.limits.soft_bounds(),
            controller: Controller {
                n,
                data,
                model: setup.model,
                limits: setup.limits,
                pid: setup.pid,
                model_torque: setup.model_torque,
                approach: setup.approach,
                idle: setup.idle,
                follow: setup.follow,
            },
            follower: Box::default(),
            state: State::Idle,
            sensed: None,
            fresh: false,
            plausibility: Plausibility::default(),
            handoff: Handoff {
                buffer: (teach_capacity > 0)
                    .then(|| Box::new(Recording::with_capacity(teach_capacity))),
                finished: None,
                retired: [None, None],
                new_fault: false,
            },
            desired: Desired {
                motion: Motion::ZERO,
                ddq: [0.0; MAX_JOINTS],
            },
            model_tau: [0.0; MAX_JOINTS],
            tau: [0.0; MAX_JOINTS],
        }
    }

    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.controller.n
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.state.mode()
    }

    /// The latched fault, if in fault.
    pub fn fault(&self) -> Option<Fault> {
        match &self.state {
            State::Fault(fault) => Some(*fault),
            _ => None,
        }
    }

    /// Whether a state has been read (hold and play start at the first one).
    pub fn ready(&self) -> bool {
        self.sensed.is_some()
    }

    /// Whether the last update ran on a fresh, finite, plausible state: hold, teach, play and
    /// reset are refused without one, and fault commands zero.
    pub fn fresh(&self) -> bool {
        self.fresh
    }

    /// The emergency stop: faults now, from any mode (the fault torque of the next update).
    pub fn emergency_stop(&mut self) {
        self.enter_fault(Fault::EmergencyStop);
    }

    /// The torque of the last update.
    pub fn tau(&self) -> &JointVec {
        &self.tau
    }

    /// The reference of the last update (in idle, teach and fault: the measured state).
    pub fn desired(&self) -> &Motion {
        &self.desired.motion
    }

    /// The reference's phase in 0..=1 of the skill during play after the approach; else 0.
    pub fn phase(&self) -> f64 {
        match &self.state {
            State::Play(playback) => playback.progress,
            _ => 0.0,
        }
    }

    /// The estimated phase of the wearer in 0..=1 while following; -1 when not following.
    pub fn phase_estimate(&self) -> f64 {
        match self.follow_state() {
            Some(_) => self.follower.filter.estimate(),
            None => -1.0,
        }
    }

    /// What following does, while a following playback is past its approach.
    pub fn follow_state(&self) -> Option<FollowState> {
        match &self.state {
            State::Play(playback) if playback.following() => Some(self.follower.state),
            _ => None,
        }
    }

    /// Samples recorded by the teaching in progress.
    pub fn recorded(&self) -> usize {
        match &self.state {
            State::Teach(teaching) => teaching.recording.len(),
            _ => 0,
        }
    }

    /// The fault raised by the last update, once (for the status and log).
    pub fn take_new_fault(&mut self) -> Option<Fault> {
        if std::mem::take(&mut self.handoff.new_fault) {
            self.fault()
        } else {
            None
        }
    }

    /// A finished demonstration, once, to be stored off the loop.
    pub fn take_finished(&mut self) -> Option<Box<Recording>> {
        self.handoff.finished.take()
    }

    /// Gives the loop back an (emptied) recording buffer; returns it if the loop has one already.
    pub fn give_buffer(&mut self, buffer: Box<Recording>) -> Option<Box<Recording>> {
        if self.handoff.buffer.is_some() || matches!(self.state, State::Teach(_)) {
            Some(buffer)
        } else {
            self.handoff.buffer = Some(buffer);
            None
        }
    }

    /// A trajectory the loop no longer plays (or refused), once, to be dropped off the loop.
    pub fn take_retired(&mut self) -> Option<SharedReference> {
        self.handoff.retired.iter_mut().find_map(Option::take)
    }

    /// Acts on a request between two updates: the mode table decides, then the new mode starts
    /// (hold and play from the next state measured). Refusals change nothing. Allocation-free.
    pub fn apply(&mut self, command: Command) -> Result<Mode, Refusal> {
        let mode = self.mode();
        let event = command.event();
        if let Err(refused) = transition(mode, event) {
            if let Command::Play { reference, .. } = command {
                self.retire(reference);
            }
            return Err(refused);
        }
        let refusal = |reason| Refusal {
            mode,
            event,
            reason,
        };
        let needs_state = matches!(
            event,
            Event::Hold | Event::Teach | Event::Play | Event::Reset
        );
        if needs_state && !self.fresh {
            if let Command::Play { reference, .. } = command {
                self.retire(reference);
            }
            return Err(refusal(NO_FRESH_STATE));
        }
        let next = match command {
            Command::Hold | Command::TeachStop => State::Starting(Start::Hold),
            Command::Stop => State::Idle,
            Command::Reset => {
                // A joint that sank outside its soft limits (onto a stop, while the daemon was
                // down or in fault) may come back from where it is; never go further out.
                self.bounds = match &self.sensed {
                    Some(sensed) => self.controller.limits.recovery_bounds(&sensed.q),
                    None => self.controller.limits.soft_bounds(),
                };
                State::Idle
            }
            Command::Teach => {
                let Some(mut recording) = self.handoff.buffer.take() else {
                    return Err(refusal("the previous demonstration is still being stored"));
                };
                recording.clear(self.controller.n);
                State::Teach(Teaching {
                    recording,
                    start: None,
                })
            }
            Command::Play { reference, options } => {
                let problem = if reference.n_joints() != self.controller.n {
                    Some("the skill's joints are not the robot's")
                } else if let Err(error) = options.check() {
                    // The rule the options broke, as PlayOptions::check states it.
                    Some(match error {
                        ValidationError::BadValue { rule, .. }
                        | ValidationError::Inconsistent { rule, .. } => rule,
                        ValidationError::NonFinite { field: "value", .. } => {
                            "play speed must be finite"
                        }
                        _ => "assist must be finite",
                    })
                } else if options.follow && reference.phase_model().is_none() {
                    Some("the skill has no phase model to follow with; retrain it")
                } else {
                    None
                };
                if let Some(reason) = problem {
                    self.retire(reference);
                    return Err(refusal(reason));
                }
                State::Starting(Start::Play { reference, options })
            }
        };
        match std::mem::replace(&mut self.state, next) {
            State::Teach(teaching) if event == Event::TeachStop => {
                self.handoff.finished = Some(teaching.recording);
            }
            previous => self.leave(previous),
        }
        Ok(self.mode())
    }

    /// Takes back what a mode that ended held: a recording it abandons (the buffer stays for
    /// the next one), a trajectory (handed back).
    fn leave(&mut self, previous: State) {
        match previous {
            State::Teach(teaching) => self.handoff.buffer = Some(teaching.recording),
            State::Play(Playback { reference, .. })
            | State::Starting(Start::Play { reference, .. }) => self.retire(reference),
            State::Idle | State::Starting(Start::Hold) | State::Hold { .. } | State::Fault(_) => {}
        }
    }

    /// Keeps a trajectory the loop is done with for the request thread to drop. The loop thread
    /// hands these over after every apply and update, so a slot is always free; were none, the
    /// drop here would only decrement a count (the request thread keeps its own reference).
    fn retire(&mut self, old: SharedReference) {
        if let Some(slot) = self.handoff.retired.iter_mut().find(|slot| slot.is_none()) {
            *slot = Some(old);
        }
    }

    /// One control cycle at loop time `time` (s) over `period` (s): returns the torque to command.
    pub fn update(&mut self, time: f64, period: f64, sensed: &Sensed) -> &JointVec {
        let n = self.controller.n;
        let measured = sensed.motion;
        let limits = &self.controller.limits;
        let stale = sensed.age_ns > limits.watchdog_ns();
        if stale {
            // A plant that comes back starts a new sequence.
            self.plausibility.forget();
        }
        // Between consecutive states, also in fault: the next check compares with this one.
        let plausible = match sensed.stamp {
            Some(stamp) if !stale => self.plausibility.check(limits, stamp, &measured),
            _ => Ok(()),
        };
        let finite = measured.q[..n]
            .iter()
            .chain(&measured.dq[..n])
            .all(|v| v.is_finite());
        self.fresh = !stale && finite && plausible.is_ok();
        let in_fault = matches!(self.state, State::Fault(_));
        if !in_fault
            && let Err(violation) = limits
                .check_within(&measured, sensed.age_ns, &mut self.bounds)
                .and(plausible)
        {
            self.enter_fault(Fault::Safety(violation));
        }
        if !matches!(self.state, State::Fault(_)) || measured.q[..n].iter().all(|q| q.is_finite()) {
            self.sensed = Some(measured);
        }
        self.desired = Desired {
            motion: measured,
            ddq: [0.0; MAX_JOINTS],
        };
        if matches!(self.state, State::Starting(_)) {
            self.start(time, &measured);
        }
        let finished = match &mut self.state {
            State::Fault(_) => {
                // Torque only from a fresh, valid state; zero on a stale or implausible one.
                let controller = &mut self.controller;
                if !self.fresh {
                    self.tau = [0.0; MAX_JOINTS];
                    return &self.tau;
                }
                match controller.limits.fault_kind() {
                    FaultTorque::GravityDamping => {
                        controller.gravity(&measured.q, &mut self.model_tau)
                    }
                    FaultTorque::Damping | FaultTorque::Zero => self.model_tau = [0.0; MAX_JOINTS],
                }
                controller
                    .limits
                    .fault_torque(&self.model_tau, &measured.dq, &mut self.tau);
                return &self.tau;
            }
            State::Idle => {
                match self.controller.idle {
                    IdleTorque::Zero => self.tau = [0.0; MAX_JOINTS],
                    IdleTorque::Gravity => self.controller.gravity(&measured.q, &mut self.tau),
                }
                self.controller.saturate(&mut self.tau);
                return &self.tau;
            }
            State::Teach(teaching) => {
                self.controller.gravity(&measured.q, &mut self.tau);
                self.controller.saturate(&mut self.tau);
                let start = *teaching.start.get_or_insert(time);
                if !teaching.recording.push(time - start, &measured.q) {
                    // Full: the demonstration ends here, as if teach --stop had come.
                    let _ = self.apply(Command::TeachStop);
                }
                return &self.tau;
            }
            State::Hold { posture } => {
                self.desired.motion = *posture;
                false
            }
            State::Play(playback) => playback.reference_at(
                time,
                n,
                &mut self.desired,
                FollowStep {
                    follower: &mut self.follower,
                    config: &self.controller.follow,
                    measured: &measured,
                    period,
                    gains: (
                        self.controller.pid.gains().kp(),
                        self.controller.pid.gains().kd(),
                    ),
                },
            ),
            // `start` above left it for hold or play.
            State::Starting(_) => false,
        };
        if finished {
            self.finish_play();
        }
        if matches!(&self.state, State::Play(playback) if playback.following()) {
            self.follow_torque(&measured, period);
            return &self.tau;
        }
        let controller = &mut self.controller;
        match controller.model_torque {
            ModelTorque::Gravity => controller.gravity(&measured.q, &mut self.model_tau),
            ModelTorque::InverseDynamics => {
                controller.inverse_dynamics(&self.desired, &mut self.model_tau)
            }
            ModelTorque::None => self.model_tau = [0.0; MAX_JOINTS],
        }
        controller.pid.update(
            &self.desired.motion,
            &measured,
            &self.model_tau,
            period,
            &mut self.tau,
        );
        &self.tau
    }

    /// The torque while following: the configured model torque blended with gravity compensation
    /// by the assist (gravity only while yielded), plus PD with the scheduled gains; then the
    /// tracking torque and error are watched for the yield.
    fn follow_torque(&mut self, measured: &Motion, period: f64) {
        let State::Play(playback) = &self.state else {
            return;
        };
        let Some(model) = playback.reference.phase_model() else {
            return;
        };
        let controller = &mut self.controller;
        let follower = &mut self.follower;
        let n = controller.n;
        let base_kp = *controller.pid.gains().kp();
        follower.schedule(model, &controller.follow, &base_kp, period);
        let yielded = matches!(follower.state, FollowState::Yielded(_));
        let assist = if yielded { 0.0 } else { follower.assist };
        // Full assistance blends nothing towards gravity: no gravity pass then.
        match controller.model_torque {
            ModelTorque::Gravity => self.model_tau = controller.gravity_of(&measured.q),
            ModelTorque::InverseDynamics if assist == 1.0 => {
                controller.inverse_dynamics(&self.desired, &mut self.model_tau);
            }
            ModelTorque::InverseDynamics => {
                let gravity = controller.gravity_of(&measured.q);
                let mut tau = [0.0; MAX_JOINTS];
                controller.inverse_dynamics(&self.desired, &mut tau);
                for i in 0..n {
                    self.model_tau[i] = gravity[i] + assist * (tau[i] - gravity[i]);
                }
            }
            ModelTorque::None if assist == 1.0 => self.model_tau[..n].fill(0.0),
            ModelTorque::None => {
                let gravity = controller.gravity_of(&measured.q);
                for (out, g) in self.model_tau.iter_mut().zip(&gravity).take(n) {
                    *out = (1.0 - assist) * g;
                }
            }
        }
        controller.pid.update_scheduled(
            &self.desired.motion,
            measured,
            &self.model_tau,
            period,
            (&follower.kp, &follower.kd),
            &mut self.tau,
        );
        let (mut torque, mut error) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
        for i in 0..n {
            torque[i] = self.tau[i] - self.model_tau[i];
            error[i] = self.desired.motion.q[i] - measured.q[i];
        }
        follower.watch(&controller.follow, &torque, &error, n, period);
    }

    /// Starts hold or play from the first state measured after the request: hold keeps this
    /// posture; play approaches the trajectory's first posture from it on a minimum-jerk segment.
    fn start(&mut self, time: f64, measured: &Motion) {
        let State::Starting(start) = std::mem::replace(&mut self.state, State::Idle) else {
            return;
        };
        let controller = &mut self.controller;
        let n = controller.n;
        controller.pid.activate(measured);
        // Hold pulls a joint that is outside its soft limits (in recovery) back inside.
        let posture = controller.hold_posture(measured);
        self.state = match start {
            Start::Hold => State::Hold { posture },
            Start::Play { reference, options } => {
                let mut first = [0.0; MAX_JOINTS];
                let (mut dq, mut ddq) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
                reference.evaluate(0.0, &mut first[..n], &mut dq[..n], &mut ddq[..n]);
                if options.follow {
                    self.follower.inertia = controller.inertia(&first);
                }
                match MinJerk::approach(
                    &measured.q[..n],
                    &first[..n],
                    &controller.limits.velocity()[..n],
                    &controller.approach,
                ) {
                    Ok(segment) => State::Play(Playback {
                        reference,
                        speed: options.speed,
                        follow: options.follow.then_some(options.assist),
                        phase: Phase::Approach {
                            segment,
                            start: time,
                        },
                        progress: 0.0,
                    }),
                    // Only a posture that is not finite fails here (safety has faulted
                    // already): hold.
                    Err(_) => {
                        self.retire(reference);
                        State::Hold { posture }
                    }
                }
            }
        };
    }

    /// The trajectory's end is reached: hold it (the mode table's play-finished).
    fn finish_play(&mut self) {
        if let Ok(Mode::Hold) = transition(self.mode(), Event::PlayFinished) {
            let posture = Motion {
                q: self.desired.motion.q,
                dq: [0.0; MAX_JOINTS],
            };
            let previous = std::mem::replace(&mut self.state, State::Hold { posture });
            self.leave(previous);
            self.desired = Desired {
                motion: posture,
                ddq: [0.0; MAX_JOINTS],
            };
        }
    }

    /// Faults on a joint state that cannot be used (the next update then commands the fault
    /// torque on the last good state).
    pub fn reject(&mut self, error: ValidationError) {
        if !matches!(self.state, State::Fault(_)) {
            self.enter_fault(Fault::Message(error));
        }
    }

    /// The last state read that could be used, if any.
    pub fn last_sensed(&self) -> Option<Motion> {
        self.sensed
    }

    /// Enters fault (the table's safety-violation); a demonstration it cuts is discarded, its
    /// buffer kept for the next one.
    fn enter_fault(&mut self, fault: Fault) {
        if let Ok(Mode::Fault) = transition(self.mode(), Event::SafetyViolation) {
            let previous = std::mem::replace(&mut self.state, State::Fault(fault));
            self.leave(previous);
            self.handoff.new_fault = true;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pid::{Gains, PidConfig};
    use crate::safety::SafetyConfig;

    const KP: f64 = 100.0;
    const DT: f64 = 0.001;

    fn model() -> Model {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/robots/exo4.urdf");
        sim_plant::urdf::from_file(std::path::Path::new(path)).expect("exo4")
    }

    fn exo4(model_torque: ModelTorque) -> ControlLoop {
        let model = model();
        let limits = crate::safety::joint_limits(&model).expect("exo4 gives every limit");
        let effort: Vec<f64> = limits.iter().map(|l| l.effort).collect();
        let mut pid = PidConfig::pd(&[KP; 4], &[2.0; 4]);
        pid.derivative_cutoff_hz = f64::INFINITY;
        let gains = Gains::new(&pid, &effort).expect("gains");
        let safety = SafetyLimits::new(&limits, &SafetyConfig::default()).expect("limits");
        ControlLoop::new(
            LoopSetup {
                model,
                limits: safety,
                pid: Pid::new(gains),
                model_torque,
                approach: ApproachConfig::default(),
                idle: IdleTorque::Gravity,
                follow: FollowConfig::default(),
            },
            1000,
        )
    }

    fn at(q: [f64; 4]) -> Sensed {
        Sensed {
            motion: Motion::at_rest(&q),
            age_ns: 0,
            stamp: None,
        }
    }

    fn gravity(q: [f64; 4]) -> [f64; 4] {
        let model = model();
        let mut data = Data::new(&model);
        let g = sim_plant::rnea::gravity(&model, &mut data, &q);
        [g[0], g[1], g[2], g[3]]
    }

    const Q0: [f64; 4] = [0.0, 0.2, 0.0, 0.5];
    const Q1: [f64; 4] = [0.8, 0.4, 0.2, 1.2];

    /// A loop in `mode`, reached through requests and states as the daemon would.
    fn in_mode(mode: Mode) -> ControlLoop {
        let mut core = exo4(ModelTorque::Gravity);
        core.update(0.0, DT, &at(Q0));
        let command = match mode {
            Mode::Idle => None,
            Mode::Hold => Some(Command::Hold),
            Mode::Teach => Some(Command::Teach),
            Mode::Play => Some(play(Q1)),
            Mode::Fault => {
                let mut beyond = Q0;
                beyond[3] = 2.5;
                core.update(DT, DT, &at(beyond));
                None
            }
        };
        if let Some(command) = command {
            assert!(core.apply(command).is_ok(), "{mode}");
            core.update(DT, DT, &at(Q0));
        }
        assert_eq!(core.mode(), mode);
        core
    }

    /// A request to play a 1 s move from Q0 to `goal`.
    fn play(goal: [f64; 4]) -> Command {
        Command::Play {
            reference: Arc::new(MinJerk::new(&Q0, &goal, 1.0).expect("segment")),
            options: PlayOptions::fixed(1.0),
        }
    }

    #[test]
    fn every_request_in_every_mode_does_what_the_mode_table_says() {
        let commands: [fn() -> Command; 6] = [
            || Command::Hold,
            || Command::Stop,
            || Command::Reset,
            || Command::Teach,
            || Command::TeachStop,
            || play(Q1),
        ];
        for &mode in Mode::ALL {
            for command in commands {
                let mut core = in_mode(mode);
                let command = command();
                let event = command.event();
                let expected = transition(mode, event);
                assert_eq!(core.apply(command), expected, "{event} in {mode}");
                match expected {
                    Ok(next) => assert_eq!(core.mode(), next, "{event} in {mode}"),
                    Err(_) => assert_eq!(core.mode(), mode, "refused {event} in {mode}"),
                }
                // A refused or replaced playback hands its trajectory back.
                let played = mode == Mode::Play && expected.is_ok();
                let refused_play = event == Event::Play && expected.is_err();
                assert_eq!(
                    core.take_retired().is_some(),
                    played || refused_play,
                    "{event} in {mode}"
                );
                // Only teach-stop hands over a demonstration.
                assert_eq!(
                    core.take_finished().is_some(),
                    mode == Mode::Teach && event == Event::TeachStop,
                    "{event} in {mode}"
                );
            }
        }
    }

    #[test]
    fn idle_commands_the_models_gravity_and_hold_is_pd_around_the_posture() {
        let mut core = exo4(ModelTorque::Gravity);
        let tau = *core.update(0.0, DT, &at(Q0));
        let g = gravity(Q0);
        assert_eq!(&tau[..4], &g[..]);
        assert_eq!(core.apply(Command::Hold), Ok(Mode::Hold));
        core.update(DT, DT, &at(Q0));
        // 0.01 rad below the held posture on joint 3: Kp * 0.01 more torque there.
        let mut moved = Q0;
        moved[3] -= 0.01;
        let tau = *core.update(2.0 * DT, DT, &at(moved));
        let g = gravity(moved);
        assert!((tau[3] - (g[3] + KP * 0.01)).abs() < 1e-9, "{tau:?} {g:?}");
        assert!((tau[0] - g[0]).abs() < 1e-9);
    }

    #[test]
    fn play_approaches_from_the_posture_tracks_then_holds_the_end() {
        let mut core = exo4(ModelTorque::InverseDynamics);
        let segment = MinJerk::new(&Q0, &Q1, 1.0).expect("segment");
        let start = [0.1, 0.1, 0.1, 0.4];
        core.update(0.0, DT, &at(start));
        let reference: SharedReference = Arc::new(segment);
        assert_eq!(
            core.apply(Command::Play {
                reference,
                options: PlayOptions::fixed(2.0)
            }),
            Ok(Mode::Play)
        );
        core.update(DT, DT, &at(start));
        // The first play cycle's reference is the measured posture, at rest.
        assert_eq!(&core.desired().q[..4], &start[..]);
        assert_eq!(core.phase(), 0.0, "the approach has phase 0");
        assert_eq!(
            core.phase_estimate(),
            -1.0,
            "a fixed playback does not estimate"
        );
        let mut t = DT;
        let mut reached_start = false;
        let mut phases = Vec::new();
        while core.mode() == Mode::Play && t < 10.0 {
            t += DT;
            core.update(t, DT, &at(start));
            if (0..4).all(|i| (core.desired().q[i] - Q0[i]).abs() < 1e-12) {
                reached_start = true;
            }
            if core.mode() == Mode::Play {
                phases.push(core.phase());
            }
        }
        assert!(reached_start, "the approach ends at q*(0)");
        assert_eq!(core.mode(), Mode::Hold, "play-finished holds");
        assert_eq!(core.phase(), 0.0, "hold has phase 0");
        // After the approach the phase advances by speed * dt / duration = 0.002 a cycle, to 1.
        let tracked: Vec<f64> = phases.into_iter().skip_while(|&p| p == 0.0).collect();
        assert!(tracked.len() > 100, "{}", tracked.len());
        for pair in tracked.windows(2) {
            assert!((pair[1] - pair[0] - 2.0 * DT).abs() < 1e-9, "{pair:?}");
        }
        assert!(tracked[tracked.len() - 1] >= 1.0 - 2.0 * DT);
        for (q, goal) in core.desired().q.iter().zip(Q1) {
            assert!((q - goal).abs() < 1e-12);
        }
        // At speed 2 the 1 s move takes 0.5 s after the approach (at least 0.5 s).
        assert!(t > 1.0 && t < 3.0, "{t}");
        assert!(
            core.take_retired().is_some(),
            "the trajectory is handed back"
        );
    }

    /// A move with a phase model (constant spread), as a trained skill's playable.
    struct Followable {
        path: MinJerk,
        model: PhaseModel,
    }

    impl Reference for Followable {
        fn duration(&self) -> f64 {
            self.path.duration()
        }
        fn n_joints(&self) -> usize {
            self.path.n_joints()
        }
        fn evaluate(&self, t: f64, q: &mut [f64], dq: &mut [f64], ddq: &mut [f64]) {
            Reference::evaluate(&self.path, t, q, dq, ddq)
        }
        fn phase_model(&self) -> Option<&PhaseModel> {
            Some(&self.model)
        }
    }

    fn followable(seconds: f64) -> Arc<Followable> {
        let path = MinJerk::new(&Q0, &Q1, seconds).expect("segment");
        let spread = vec![vec![0.02; 201]; 4];
        let model = PhaseModel::new(&path, &spread, 0.02).expect("model");
        Arc::new(Followable { path, model })
    }

    #[test]
    fn following_needs_a_phase_model_and_valid_options() {
        let mut core = in_mode(Mode::Hold);
        let no_model: SharedReference = Arc::new(MinJerk::new(&Q0, &Q1, 1.0).expect("move"));
        let refused = core
            .apply(Command::Play {
                reference: no_model,
                options: PlayOptions::following(1.0, 1.0),
            })
            .expect_err("no phase model");
        assert!(refused.reason.contains("retrain"), "{}", refused.reason);
        assert_eq!(core.mode(), Mode::Hold, "nothing changed");
        assert!(
            core.take_retired().is_some(),
            "the trajectory is handed back"
        );
        for options in [
            PlayOptions::following(1.0, 1.5),
            PlayOptions {
                assist: 0.5,
                ..PlayOptions::fixed(1.0)
            },
        ] {
            let reference: SharedReference = followable(1.0);
            let refused = core
                .apply(Command::Play { reference, options })
                .expect_err("bad assist");
            assert!(refused.reason.contains("assist"), "{}", refused.reason);
            assert_eq!(core.mode(), Mode::Hold);
            assert!(core.take_retired().is_some());
        }
    }

    #[test]
    fn following_a_slower_wearer_plays_at_their_pace_with_a_continuous_reference() {
        let mut core = exo4(ModelTorque::InverseDynamics);
        core.update(0.0, DT, &at(Q0));
        let reference = followable(2.0);
        let play = Command::Play {
            reference: Arc::clone(&reference) as SharedReference,
            options: PlayOptions::following(1.0, 0.6),
        };
        assert_eq!(core.apply(play), Ok(Mode::Play));
        // The approach (from where the arm is, q*(0)): no following yet.
        let mut t = 0.0;
        while core.phase() == 0.0 && t < 5.0 {
            t += DT;
            core.update(t, DT, &at(Q0));
            if core.phase() == 0.0 {
                assert_eq!(core.follow_state(), None);
                assert_eq!(core.phase_estimate(), -1.0);
            }
        }
        // The wearer moves along the skill at 0.6 times its pace from there.
        let (t0, rate) = (t, 0.6 / 2.0);
        let mut previous = *core.desired();
        let mut worst: f64 = 0.0;
        while core.mode() == Mode::Play && t < t0 + 10.0 {
            t += DT;
            let s = (rate * (t - t0)).min(1.0);
            let (mut q, mut dq, mut ddq) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS], [0.0; 4]);
            reference.evaluate(s * 2.0, &mut q[..4], &mut dq[..4], &mut ddq);
            for v in &mut dq[..4] {
                *v *= 0.6;
            }
            let tau = *core.update(
                t,
                DT,
                &Sensed {
                    motion: Motion { q, dq },
                    age_ns: 0,
                    stamp: None,
                },
            );
            assert!(tau.iter().all(|v| v.is_finite()));
            if core.mode() != Mode::Play {
                break;
            }
            assert!(core.follow_state().is_some());
            let desired = *core.desired();
            // Continuous: no step in q* or dq* from one cycle to the next.
            for i in 0..4 {
                assert!(
                    (desired.q[i] - previous.q[i]).abs() < 2e-3,
                    "q*[{i}] jumps at {t}"
                );
                assert!(
                    (desired.dq[i] - previous.dq[i]).abs() < 0.05,
                    "dq*[{i}] jumps at {t}"
                );
            }
            previous = desired;
            if (0.2..0.9).contains(&s) {
                worst = worst.max((core.phase() - s).abs());
                assert!((core.phase_estimate() - s).abs() < 0.01, "estimate at {s}");
            }
        }
        assert!(
            worst < 0.03,
            "the reference follows the wearer: phase gap {worst}"
        );
        assert_eq!(core.mode(), Mode::Hold, "it ends when the wearer does");
        assert!(
            t - t0 > 0.9 / rate,
            "at the wearer's pace, not the skill's: {}",
            t - t0
        );
    }

    #[test]
    fn a_violation_latches_fault_with_damping_until_reset() {
        let mut core = exo4(ModelTorque::Gravity);
        core.update(0.0, DT, &at(Q0));
        let mut beyond = Motion::at_rest(&Q0);
        beyond.q[3] = 2.5; // elbow upper limit 2.4
        beyond.dq[3] = 1.0;
        let tau = *core.update(
            DT,
            DT,
            &Sensed {
                motion: beyond,
                age_ns: 0,
                stamp: None,
            },
        );
        assert_eq!(core.mode(), Mode::Fault);
        let fault = core.take_new_fault().expect("new fault");
        assert_eq!(fault.joint_code(), 3);
        assert_eq!(fault.rule(), FaultRule::PositionLimit);
        let g = gravity([Q0[0], Q0[1], Q0[2], 2.5]);
        assert!(
            (tau[3] - (g[3] - 2.0 * 1.0)).abs() < 1e-9,
            "gravity and damping"
        );
        assert!((tau[0] - g[0]).abs() < 1e-9);
        assert!(core.apply(Command::Hold).is_err());
        core.update(2.0 * DT, DT, &at(Q0));
        assert_eq!(
            core.mode(),
            Mode::Fault,
            "latched even when the state is good again"
        );
        assert_eq!(core.apply(Command::Reset), Ok(Mode::Idle));
        assert!(core.fault().is_none());
    }

    #[test]
    fn reset_outside_the_soft_limits_recovers_but_never_further_out() {
        let mut core = exo4(ModelTorque::Gravity);
        let mut sunk = Q0;
        sunk[3] = -0.02; // on the elbow's stop, below its lower limit 0.0
        core.update(0.0, DT, &at(sunk));
        assert_eq!(core.mode(), Mode::Fault);
        assert_eq!(core.apply(Command::Reset), Ok(Mode::Idle));
        core.update(DT, DT, &at(sunk));
        assert_eq!(core.mode(), Mode::Idle, "accepted where it is after reset");
        assert_eq!(core.apply(Command::Hold), Ok(Mode::Hold));
        let tau = *core.update(2.0 * DT, DT, &at(sunk));
        assert!(
            tau[3] - gravity(sunk)[3] > 0.05 * KP,
            "hold pulls the elbow back inside its soft limits: {}",
            tau[3]
        );
        let mut back = sunk;
        back[3] = 0.0;
        core.update(3.0 * DT, DT, &at(back));
        assert_eq!(core.mode(), Mode::Hold);
        let mut out_again = back;
        out_again[3] = -0.011; // further out than the tolerance from where it came back to
        core.update(4.0 * DT, DT, &at(out_again));
        assert_eq!(core.mode(), Mode::Fault, "the bound followed it inwards");
    }

    #[test]
    fn a_stale_state_and_an_invalid_message_fault() {
        let mut core = exo4(ModelTorque::Gravity);
        core.update(
            0.0,
            DT,
            &Sensed {
                motion: Motion::at_rest(&Q0),
                age_ns: 21_000_000,
                stamp: None,
            },
        );
        assert_eq!(
            core.fault().map(|f| f.rule()),
            Some(FaultRule::StateTimeout)
        );
        let mut core = exo4(ModelTorque::Gravity);
        core.reject(ValidationError::NonFinite {
            field: "q",
            index: 2,
        });
        assert_eq!(core.mode(), Mode::Fault);
        assert_eq!(core.fault().map(|f| f.rule()), Some(FaultRule::NonFinite));
    }

    #[test]
    fn teach_records_at_the_loop_rate_and_hands_over_the_demonstration() {
        let mut core = exo4(ModelTorque::Gravity);
        core.update(0.0, DT, &at(Q0));
        assert_eq!(core.apply(Command::Teach), Ok(Mode::Teach));
        for k in 0..100 {
            let mut q = Q0;
            q[0] = k as f64 * 0.001;
            let tau = *core.update(1.0 + k as f64 * DT, DT, &at(q));
            assert_eq!(&tau[..4], &gravity(q)[..], "gravity compensation");
        }
        assert_eq!(core.recorded(), 100);
        assert_eq!(core.apply(Command::TeachStop), Ok(Mode::Hold));
        let recording = core.take_finished().expect("recording");
        assert_eq!(recording.len(), 100);
        assert!((recording.times()[99] - 0.099).abs() < 1e-9);
        let last: Vec<&[f64]> = recording.joint_angles().collect();
        assert_eq!(last[99][0], 0.099);
        assert!(
            core.apply(Command::Teach).is_err(),
            "no buffer until the request thread gives it back"
        );
        assert!(core.give_buffer(recording).is_none());
        core.update(2.0, DT, &at(Q0));
        assert_eq!(core.apply(Command::Teach), Ok(Mode::Teach));
    }
}

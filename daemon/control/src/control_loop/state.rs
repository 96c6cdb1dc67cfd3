//! The loop's mode as a value that owns what only that mode has: hold its posture, teach its
//! recording, play its reference, speed and phase, fault its reason. A playback without a
//! reference or a recording outside teach cannot be written.

use shared_types::{MAX_JOINTS, Mode, PlayOptions};

use super::{Fault, SharedReference};
use crate::follow::{FollowConfig, Follower};
use crate::minjerk::MinJerk;
use crate::recording::Recording;
use crate::{JointVec, Motion};

/// The mode and its data.
pub(super) enum State {
    /// Zero torque or gravity compensation.
    Idle,
    /// Hold or play accepted: both start from the first state measured after the request.
    Starting(Start),
    /// PD on a posture.
    Hold {
        /// The posture held.
        posture: Motion,
    },
    /// Gravity compensation while the loop records.
    Teach(Teaching),
    /// The approach, then the trajectory.
    Play(Playback),
    /// Latched until reset: the fault torque (gravity and damping by default).
    Fault(Fault),
}

impl State {
    /// The mode's name on the wire.
    pub(super) fn mode(&self) -> Mode {
        match self {
            State::Idle => Mode::Idle,
            State::Starting(Start::Hold) | State::Hold { .. } => Mode::Hold,
            State::Starting(Start::Play { .. }) | State::Play(_) => Mode::Play,
            State::Teach(_) => Mode::Teach,
            State::Fault(_) => Mode::Fault,
        }
    }
}

/// What starts at the next update.
pub(super) enum Start {
    /// Hold the posture measured then.
    Hold,
    /// Approach the start of `reference` from the posture measured then, and play it.
    Play {
        /// The trajectory.
        reference: SharedReference,
        /// Its pace, following and assistance.
        options: PlayOptions,
    },
}

/// A demonstration being recorded.
pub(super) struct Teaching {
    /// The samples so far (the loop's one preallocated buffer).
    pub(super) recording: Box<Recording>,
    /// Loop time of the first sample, once taken.
    pub(super) start: Option<f64>,
}

/// A skill being played.
pub(super) struct Playback {
    /// The trajectory.
    pub(super) reference: SharedReference,
    /// Its time scale (1 = as taught); with following, the starting pace.
    pub(super) speed: f64,
    /// Follow the wearer with this assistance (0..=1) once on the trajectory; `None` at fixed pace.
    pub(super) follow: Option<f64>,
    /// Where playback is.
    pub(super) phase: Phase,
    /// The reference's phase in 0..=1 of the skill at the last update (0 in the approach).
    pub(super) progress: f64,
}

/// The two parts of playback.
#[derive(Debug, Clone, Copy)]
pub(super) enum Phase {
    /// On the minimum-jerk segment to q*(0), begun at loop time `start`.
    Approach {
        /// The segment.
        segment: MinJerk,
        /// When it began, s.
        start: f64,
    },
    /// On the trajectory, whose time 0 was loop time `start`.
    Track {
        /// When it began, s.
        start: f64,
    },
}

/// The reference an update tracks: positions and velocities, and the acceleration.
#[derive(Debug, Clone, Copy)]
pub(super) struct Desired {
    /// q* and dq*.
    pub(super) motion: Motion,
    /// ddq*.
    pub(super) ddq: JointVec,
}

/// What following needs from the loop in one update.
pub(super) struct FollowStep<'a> {
    /// The loop's preallocated following state.
    pub(super) follower: &'a mut Follower,
    /// The `[play]` configuration.
    pub(super) config: &'a FollowConfig,
    /// The measured state.
    pub(super) measured: &'a Motion,
    /// The update's period, s.
    pub(super) period: f64,
    /// The gains the approach used, N m/rad and N m s/rad: following starts from them.
    pub(super) gains: (&'a JointVec, &'a JointVec),
}

impl Playback {
    /// Whether this update follows the wearer (a following playback past its approach).
    pub(super) fn following(&self) -> bool {
        self.follow.is_some()
            && matches!(self.phase, Phase::Track { .. })
            && self.reference.phase_model().is_some()
    }

    /// Writes the reference at loop time `time` of the first `n` joints into `desired`; true
    /// once the trajectory's end is reached (then `desired` is that end). A following playback
    /// past its approach takes its phase from `follow` instead of the time.
    pub(super) fn reference_at(
        &mut self,
        time: f64,
        n: usize,
        desired: &mut Desired,
        follow: FollowStep<'_>,
    ) -> bool {
        let elapsed = match self.phase {
            Phase::Approach { segment, start } => {
                let elapsed = time - start;
                if elapsed < segment.duration() {
                    segment.evaluate(
                        elapsed,
                        &mut desired.motion.q,
                        &mut desired.motion.dq,
                        &mut desired.ddq,
                    );
                    return false;
                }
                self.phase = Phase::Track {
                    start: start + segment.duration(),
                };
                if let (Some(assist), Some(model)) = (self.follow, self.reference.phase_model()) {
                    follow
                        .follower
                        .start(model, self.speed, assist, follow.gains);
                }
                elapsed - segment.duration()
            }
            Phase::Track { start } => time - start,
        };
        if let (true, Some(model)) = (self.follow.is_some(), self.reference.phase_model()) {
            let follower = follow.follower;
            let m = follow.measured;
            follower.advance(model, follow.config, &m.q, &m.dq, follow.period);
            let pacer = follower.pacer;
            let duration = self.reference.duration();
            self.progress = pacer.phase;
            desired.motion = Motion::ZERO;
            desired.ddq = [0.0; MAX_JOINTS];
            self.reference.evaluate(
                pacer.phase * duration,
                &mut desired.motion.q[..n],
                &mut desired.motion.dq[..n],
                &mut desired.ddq[..n],
            );
            // t*(t) = phase * duration: dq* = q' pace, ddq* = q'' pace^2 + q' d(pace)/dt.
            let pace = pacer.pace.max(0.0);
            let pace_rate = if pacer.pace > 0.0 {
                pacer.pace_rate
            } else {
                0.0
            };
            for i in 0..n {
                let slope = desired.motion.dq[i];
                desired.motion.dq[i] = slope * pace;
                desired.ddq[i] = desired.ddq[i] * pace * pace + slope * pace_rate;
            }
            return pacer.phase >= 1.0;
        }
        let s = elapsed * self.speed;
        let duration = self.reference.duration();
        self.progress = if duration > 0.0 {
            (s / duration).clamp(0.0, 1.0)
        } else {
            1.0
        };
        desired.motion = Motion::ZERO;
        desired.ddq = [0.0; MAX_JOINTS];
        self.reference.evaluate(
            s.min(duration),
            &mut desired.motion.q[..n],
            &mut desired.motion.dq[..n],
            &mut desired.ddq[..n],
        );
        for i in 0..n {
            desired.motion.dq[i] *= self.speed;
            desired.ddq[i] *= self.speed * self.speed;
        }
        s >= duration
    }
}

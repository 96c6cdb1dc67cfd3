//! The daemon's modes (idle, hold, teach, play, fault) and the table of allowed transitions.
//!
//! [`transition`] is a pure lookup in one table, [`TABLE`]: for every (mode, event) pair it gives
//! the new mode or a refusal with its reason. A refused event leaves the mode unchanged. Fault is
//! latched: a safety violation enters it from any mode and only [`Event::Reset`] leaves it.
//!
//! Events carry no payload: the runtime keeps the skill a teach or play request names, and acts on
//! the new mode (start or discard a recording, build the approach segment, ...). What the table
//! says, row by row:
//!
//! - idle: hold, teach, play start them; stop stays idle; train is accepted.
//! - hold: like idle; stop goes idle.
//! - teach: teach-stop finishes the demonstration (it is stored) and holds the posture; hold and
//!   stop abandon the recording (nothing is stored); a second teach or a play is refused.
//! - play: hold interrupts it (hold the current posture), stop goes idle, play-finished holds the
//!   trajectory's end; teach and a second play are refused.
//! - fault: only reset (to idle) leaves it; train is still accepted (it runs off the loop and
//!   moves nothing).
//! - reset is refused outside fault; train never changes the mode; a safety violation always
//!   goes to fault.

use std::fmt;

use shared_types::Mode;

/// A request from a client, or an event raised by the control loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Event {
    /// Request: hold the current posture.
    Hold = 0,
    /// Request: go idle.
    Stop = 1,
    /// Request: leave fault.
    Reset = 2,
    /// Request: start recording a demonstration of a skill.
    Teach = 3,
    /// Request: finish the recording.
    TeachStop = 4,
    /// Request: play a skill.
    Play = 5,
    /// Request: train a skill (on the worker thread).
    Train = 6,
    /// Loop: the played trajectory reached its end.
    PlayFinished = 7,
    /// Loop: a safety rule was violated.
    SafetyViolation = 8,
}

impl Event {
    /// Every event, in table order.
    pub const ALL: [Event; 9] = [
        Event::Hold,
        Event::Stop,
        Event::Reset,
        Event::Teach,
        Event::TeachStop,
        Event::Play,
        Event::Train,
        Event::PlayFinished,
        Event::SafetyViolation,
    ];

    /// The event's name as users see it.
    pub fn name(self) -> &'static str {
        match self {
            Event::Hold => "hold",
            Event::Stop => "stop",
            Event::Reset => "reset",
            Event::Teach => "teach",
            Event::TeachStop => "teach-stop",
            Event::Play => "play",
            Event::Train => "train",
            Event::PlayFinished => "play-finished",
            Event::SafetyViolation => "safety-violation",
        }
    }
}

impl fmt::Display for Event {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An event that is not allowed in the current mode; the mode does not change.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{event} refused in {mode}: {reason}")]
pub struct Refusal {
    /// The mode, unchanged.
    pub mode: Mode,
    /// The event refused.
    pub event: Event,
    /// Why, for the user.
    pub reason: &'static str,
}

/// One cell of the table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The event is accepted and the daemon enters this mode.
    To(Mode),
    /// The event is refused for this reason.
    Refused(&'static str),
}

use Mode::{Fault, Hold, Idle, Play, Teach};
use Outcome::{Refused, To};

const IN_FAULT: &str = "the daemon is in fault; reset it first";
const NOT_IN_FAULT: &str = "there is no fault to reset";
const NOT_TEACHING: &str = "no demonstration is being recorded";
const NOT_PLAYING: &str = "no skill is playing";
const TEACHING: &str = "a demonstration is being recorded; finish it with teach-stop, or stop";
const PLAYING: &str = "a skill is playing; hold or stop it first";

/// The transitions: `TABLE[row(mode)][event as usize]`, the rows in the order of [`Mode::ALL`].
#[rustfmt::skip]
pub const TABLE: [[Outcome; 9]; 5] = [
    //          hold               stop               reset                  teach              teach-stop             play               train      play-finished         safety-violation
    /* idle  */ [To(Hold),          To(Idle),          Refused(NOT_IN_FAULT), To(Teach),         Refused(NOT_TEACHING), To(Play),          To(Idle),  Refused(NOT_PLAYING), To(Fault)],
    /* hold  */ [To(Hold),          To(Idle),          Refused(NOT_IN_FAULT), To(Teach),         Refused(NOT_TEACHING), To(Play),          To(Hold),  Refused(NOT_PLAYING), To(Fault)],
    /* teach */ [To(Hold),          To(Idle),          Refused(NOT_IN_FAULT), Refused(TEACHING), To(Hold),              Refused(TEACHING), To(Teach), Refused(NOT_PLAYING), To(Fault)],
    /* play  */ [To(Hold),          To(Idle),          Refused(NOT_IN_FAULT), Refused(PLAYING),  Refused(NOT_TEACHING), Refused(PLAYING),  To(Play),  To(Hold),             To(Fault)],
    /* fault */ [Refused(IN_FAULT), Refused(IN_FAULT), To(Idle),              Refused(IN_FAULT), Refused(IN_FAULT),     Refused(IN_FAULT), To(Fault), Refused(IN_FAULT),    To(Fault)],
];

/// The table's row of `mode`: its place in [`Mode::ALL`] (the wire codes count from 1).
pub fn row(mode: Mode) -> usize {
    mode.as_u32() as usize - 1
}

/// The mode after `event` in `mode`, or the refusal (the mode stays `mode`).
pub fn transition(mode: Mode, event: Event) -> Result<Mode, Refusal> {
    match TABLE[row(mode)][event as usize] {
        To(next) => Ok(next),
        Refused(reason) => Err(Refusal {
            mode,
            event,
            reason,
        }),
    }
}

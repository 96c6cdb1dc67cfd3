//! The codes carried in `u32` fields: explicit values, `TryFrom<u32>`, 0 never valid (a zeroed or
//! uninitialised message is rejected instead of being read as a command).

use crate::validate::ValidationError;

/// Declares a wire code enum with explicit `u32` values, `TryFrom<u32>`, `as_u32` and `name`.
macro_rules! wire_code {
    ($(#[$meta:meta])* $name:ident { $($(#[doc = $vdoc:literal])* $variant:ident = $value:literal => $text:literal,)+ }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr(u32)]
        pub enum $name {
            $($(#[doc = $vdoc])* $variant = $value,)+
        }

        impl $name {
            /// Every value, in declaration order.
            pub const ALL: &'static [$name] = &[$($name::$variant,)+];

            /// The value carried on the wire.
            pub const fn as_u32(self) -> u32 {
                self as u32
            }

            /// The variant's name, lower case (`snake_case`), for logs and the command line.
            pub fn name(self) -> &'static str {
                match self {
                    $($name::$variant => $text,)+
                }
            }

            /// Decodes the wire value of `field`, naming the field when the value is unknown.
            pub fn decode(value: u32, field: &'static str) -> Result<Self, ValidationError> {
                Self::try_from(value).map_err(|_| ValidationError::UnknownCode { field, value })
            }
        }

        impl TryFrom<u32> for $name {
            type Error = u32;

            /// The unknown value is the error.
            fn try_from(value: u32) -> Result<Self, u32> {
                match value {
                    $($value => Ok($name::$variant),)+
                    other => Err(other),
                }
            }
        }

        impl From<$name> for u32 {
            fn from(code: $name) -> u32 {
                code.as_u32()
            }
        }

        impl core::fmt::Display for $name {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str(self.name())
            }
        }

        impl core::str::FromStr for $name {
            type Err = UnknownName;

            /// The variant of that [`name`](Self::name).
            fn from_str(text: &str) -> Result<Self, UnknownName> {
                match text {
                    $($text => Ok($name::$variant),)+
                    _ => Err(UnknownName {
                        kind: stringify!($name),
                        given: text.to_string(),
                        expected: &[$($text),+],
                    }),
                }
            }
        }

        /// By name, as in configuration files.
        #[cfg(feature = "serde")]
        impl serde::Serialize for $name {
            fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
                serializer.serialize_str(self.name())
            }
        }

        /// By name; an unknown one is an error listing the known ones.
        #[cfg(feature = "serde")]
        impl<'de> serde::Deserialize<'de> for $name {
            fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
                let text = <std::borrow::Cow<'de, str>>::deserialize(deserializer)?;
                text.parse()
                    .map_err(|_| serde::de::Error::unknown_variant(&text, &[$($text),+]))
            }
        }

        /// By name on the command line, each value with its doc line as help.
        #[cfg(feature = "clap")]
        impl clap::ValueEnum for $name {
            fn value_variants<'a>() -> &'a [Self] {
                Self::ALL
            }
            fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
                let help = match self {
                    $($name::$variant => concat!($($vdoc),*).trim(),)+
                };
                Some(clap::builder::PossibleValue::new(self.name()).help(help))
            }
        }
    };
}

/// A name that is none of a code's variants (see each code's `FromStr`).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {kind} {given:?}: expected one of {}", expected.join(", "))]
pub struct UnknownName {
    /// The code's type name.
    pub kind: &'static str,
    /// The name given.
    pub given: String,
    /// Its variants' names.
    pub expected: &'static [&'static str],
}

wire_code! {
    /// What a [`ControlRequest`](crate::ControlRequest) asks for (`ControlRequest::kind`).
    RequestKind {
        /// Answer with the current mode (the status service carries the rest).
        Status = 1 => "status",
        /// Hold the current posture (PD on the posture at the moment of the request).
        Hold = 2 => "hold",
        /// Stop whatever runs and go to idle.
        Stop = 3 => "stop",
        /// Leave fault (latched) and go to idle.
        Reset = 4 => "reset",
        /// Start recording a demonstration of `skill` under gravity compensation.
        Teach = 5 => "teach",
        /// Stop recording and store the demonstration.
        TeachStop = 6 => "teach_stop",
        /// Train `skill` from its stored demonstrations (on the daemon's worker thread).
        Train = 7 => "train",
        /// Play `skill` at `value` times the taught speed.
        Play = 8 => "play",
        /// Describe the skill number `arg` (0-based, in name order): see `ControlResponse`.
        SkillInfo = 9 => "skill_info",
        /// Abandon the demonstration upload `arg` (its chunks so far are discarded).
        CancelUpload = 10 => "cancel_upload",
    }
}

wire_code! {
    /// The outcome of a request (`ControlResponse::code`, `DemoAck::code`).
    ResponseCode {
        /// Done or accepted.
        Ok = 1 => "ok",
        /// Not allowed now (for example in the current mode); nothing changed; see the reason.
        Refused = 2 => "refused",
        /// The request itself is malformed (a field breaks a rule); nothing changed.
        InvalidRequest = 3 => "invalid_request",
        /// The named skill, skill index or upload does not exist.
        NotFound = 4 => "not_found",
        /// The daemon cannot take it now (for example training already runs); retry later.
        Busy = 5 => "busy",
        /// The daemon failed (for example a disk write); nothing was committed.
        InternalError = 6 => "internal_error",
        /// A demonstration chunk's cumulative checksum does not match its samples.
        ChecksumMismatch = 7 => "checksum_mismatch",
        /// The last chunk arrived but the samples received differ from `total_samples`.
        CountMismatch = 8 => "count_mismatch",
        /// A chunk arrived whose index is not the next one of its upload.
        OutOfOrder = 9 => "out_of_order",
        /// Storing it would exceed a configured limit of the data folder (demonstrations per
        /// skill, bytes in total, bytes of one file); nothing was stored.
        LimitReached = 10 => "limit_reached",
    }
}

wire_code! {
    /// The daemon's mode: what the control loop does (`ControlResponse::mode`,
    /// `DaemonStatus::mode`, `TrackingSample::mode`). The one mode type of the whole system.
    Mode {
        /// Zero torque or gravity compensation (configurable).
        Idle = 1 => "idle",
        /// PD on a fixed posture.
        Hold = 2 => "hold",
        /// Gravity compensation while a demonstration is recorded.
        Teach = 3 => "teach",
        /// Approaching or tracking a skill's trajectory.
        Play = 4 => "play",
        /// Latched fault until a reset: the fault torque (gravity and damping by default).
        Fault = 5 => "fault",
    }
}

wire_code! {
    /// Which safety rule put the daemon in fault (`DaemonStatus::fault_rule`).
    FaultRule {
        /// No fault.
        None = 1 => "none",
        /// A joint left its position limits (with the soft margin).
        PositionLimit = 2 => "position_limit",
        /// A joint exceeded its velocity limit.
        VelocityLimit = 3 => "velocity_limit",
        /// The newest joint state is older than the watchdog allows.
        StateTimeout = 4 => "state_timeout",
        /// A value read was NaN or infinite.
        NonFinite = 5 => "non_finite",
        /// A message read broke a validation rule.
        InvalidMessage = 6 => "invalid_message",
        /// The emergency stop was pressed.
        EmergencyStop = 7 => "emergency_stop",
        /// A joint moved further between two states than its velocity limit allows.
        PositionJump = 8 => "position_jump",
        /// A state's sequence number did not increase.
        SequenceRepeat = 9 => "sequence_repeat",
        /// The measured velocities do not account for the measured motion.
        VelocityMismatch = 10 => "velocity_mismatch",
    }
}

wire_code! {
    /// Which clock drives the control loop and the plant (`DaemonStatus::clock`, the
    /// configuration files' `clock`, `--clock`). The one clock type of the whole system.
    Clock {
        /// The wall clock: absolute deadlines at the control rate, as on the real exoskeleton.
        Realtime = 1 => "realtime",
        /// Simulated time: one step per joint state, as fast as the machine allows, bit-identical
        /// every run.
        Lockstep = 2 => "lockstep",
    }
}

wire_code! {
    /// The scheduling the control thread obtained (`DaemonStatus::sched`).
    SchedMode {
        /// SCHED_FIFO (real-time priority).
        Fifo = 1 => "fifo",
        /// SCHED_OTHER (the fallback when FIFO is not permitted).
        Other = 2 => "other",
    }
}

wire_code! {
    /// The state of the training worker (`DaemonStatus::training`).
    TrainingState {
        /// Nothing trains and nothing was trained since start.
        Idle = 1 => "idle",
        /// A skill is being trained (`training_skill`, `training_progress`).
        Running = 2 => "running",
        /// The last training failed (`fault_reason` is not used; see the daemon's log).
        Failed = 3 => "failed",
        /// The last training finished and the skill was stored.
        Done = 4 => "done",
    }
}

wire_code! {
    /// What a following playback does (`DaemonStatus::follow`).
    FollowStatus {
        /// Not following: not playing, at fixed pace, or in the approach.
        Off = 1 => "off",
        /// The reference moves at the wearer's pace.
        Following = 2 => "following",
        /// The wearer stopped: the reference waits for them.
        Waiting = 3 => "waiting",
        /// Yielded: a joint's tracking torque stayed beyond `play.yield_torque_nm`; the reference
        /// is paused and the arm held softly (gravity compensation and a soft spring).
        YieldedTorque = 4 => "yielded_torque",
        /// Yielded: a joint's tracking error stayed beyond `play.yield_error_rad`.
        YieldedError = 5 => "yielded_error",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every code round-trips through its wire value, values are unique, 0 is never valid.
    fn check<T: Copy + PartialEq + core::fmt::Debug + TryFrom<u32, Error = u32>>(
        all: &[T],
        value: impl Fn(T) -> u32,
    ) {
        let mut seen = std::collections::BTreeSet::new();
        for &code in all {
            assert!(seen.insert(value(code)), "duplicate value {}", value(code));
            assert_eq!(T::try_from(value(code)), Ok(code));
        }
        assert_eq!(T::try_from(0), Err(0));
        let beyond = seen.last().copied().unwrap_or(0) + 1;
        assert_eq!(T::try_from(beyond), Err(beyond));
    }

    #[test]
    fn codes_round_trip_and_reject_zero_and_unknown_values() {
        check(RequestKind::ALL, RequestKind::as_u32);
        check(ResponseCode::ALL, ResponseCode::as_u32);
        check(Mode::ALL, Mode::as_u32);
        check(FaultRule::ALL, FaultRule::as_u32);
        check(Clock::ALL, Clock::as_u32);
        check(SchedMode::ALL, SchedMode::as_u32);
        check(TrainingState::ALL, TrainingState::as_u32);
        check(FollowStatus::ALL, FollowStatus::as_u32);
    }

    #[test]
    fn wire_values_are_pinned() {
        // Other programs (the Python mirror, recorded logs) rely on these numbers.
        assert_eq!(RequestKind::Play.as_u32(), 8);
        assert_eq!(RequestKind::SkillInfo.as_u32(), 9);
        assert_eq!(ResponseCode::Ok.as_u32(), 1);
        assert_eq!(ResponseCode::OutOfOrder.as_u32(), 9);
        assert_eq!(ResponseCode::LimitReached.as_u32(), 10);
        assert_eq!(Mode::Fault.as_u32(), 5);
        assert_eq!(FaultRule::InvalidMessage.as_u32(), 6);
        assert_eq!(FaultRule::VelocityMismatch.as_u32(), 10);
    }

    #[test]
    fn names_are_snake_case_and_decode_names_the_field() {
        assert_eq!(RequestKind::TeachStop.name(), "teach_stop");
        assert_eq!(Mode::Play.to_string(), "play");
        assert_eq!(ResponseCode::Ok.name(), "ok");
        let err = Mode::decode(77, "mode").unwrap_err();
        assert_eq!(
            err,
            ValidationError::UnknownCode {
                field: "mode",
                value: 77
            }
        );
    }
}

//! The `control` request-response service: modes, skills and training.
//!
//! # Learning the skill list with fixed-size messages
//! `DaemonStatus::skill_count` says how many skills the daemon has. A client asks
//! `SkillInfo` with `arg = 0, 1, ..` (skills in byte order of their names); each answer carries
//! that skill's name, its number of demonstrations, whether it is trained and its duration, and the
//! current `skill_count`. An index at or beyond the count is answered `NotFound`.

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;

use crate::codes::{Mode, RequestKind, ResponseCode};
use crate::text::{read_skill_name, read_text, skill_name, write_text_truncated};
use crate::validate::{Validate, ValidationError, flag};
use crate::{
    PLAY_FLAG_FOLLOW, PLAY_FLAGS, PLAY_SPEED_MAX, PLAY_SPEED_MIN, REASON_CAP, SKILL_NAME_CAP,
};

/// A request to the daemon (client -> daemon).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("exoteach::ControlRequest")
)]
#[repr(C)]
pub struct ControlRequest {
    /// The client's request counter (echoed as `ControlResponse::request_seq`).
    pub seq: u64,
    /// `CLOCK_MONOTONIC` when written, ns.
    pub stamp_ns: u64,
    /// Integer argument: the skill index of `SkillInfo`, the upload id of `CancelUpload`; else 0.
    pub arg: u64,
    /// Real argument: the speed of `Play` (in `PLAY_SPEED_MIN..=PLAY_SPEED_MAX`); else 0.
    pub value: f64,
    /// `Play`: the assistance in 0..=1 (1 = full tracking; exactly 1 without
    /// [`PLAY_FLAG_FOLLOW`]); else 0.
    pub assist: f64,
    /// A [`RequestKind`].
    pub kind: u32,
    /// `Play`: the bits of [`PLAY_FLAGS`] ([`PLAY_FLAG_FOLLOW`]); else 0.
    pub flags: u32,
    /// The skill of `Teach`, `Train`, `Play` (a skill name, see [`crate::text::check_skill_name`]);
    /// else empty (all zero).
    pub skill: [u8; SKILL_NAME_CAP],
}

/// A decoded, valid request: what [`ControlRequest::decode`] returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Request<'a> {
    /// Answer with the current mode.
    Status,
    /// Hold the current posture.
    Hold,
    /// Go to idle.
    Stop,
    /// Leave fault.
    Reset,
    /// Record a demonstration of the skill.
    Teach {
        /// The skill.
        skill: &'a str,
    },
    /// Stop recording.
    TeachStop,
    /// Train the skill.
    Train {
        /// The skill.
        skill: &'a str,
    },
    /// Play the skill.
    Play {
        /// The skill.
        skill: &'a str,
        /// How: pace, following, assistance.
        options: PlayOptions,
    },
    /// Describe skill number `index`.
    SkillInfo {
        /// 0-based index in name order.
        index: u64,
    },
    /// Abandon an upload.
    CancelUpload {
        /// The `DemoChunk::upload_id`.
        upload_id: u64,
    },
}

/// How a skill is played: at a fixed pace, or following the wearer with some assistance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlayOptions {
    /// Fraction of the taught speed: the pace of a fixed playback, the starting pace of a
    /// following one (in `PLAY_SPEED_MIN..=PLAY_SPEED_MAX`).
    pub speed: f64,
    /// Estimate the wearer's phase and adapt the pace, stiffness and yield to it.
    pub follow: bool,
    /// 0 = transparent (gravity compensation only) ..= 1 = full tracking; exactly 1 unless
    /// `follow`.
    pub assist: f64,
}

impl PlayOptions {
    /// Fixed pace `speed`, full tracking: the playback as it always was.
    pub const fn fixed(speed: f64) -> Self {
        PlayOptions {
            speed,
            follow: false,
            assist: 1.0,
        }
    }

    /// Following the wearer, starting at pace `speed`, with assistance `assist`.
    pub const fn following(speed: f64, assist: f64) -> Self {
        PlayOptions {
            speed,
            follow: true,
            assist,
        }
    }

    /// Decodes the wire's `value`, `flags` and `assist` of a `Play` request, checking each.
    pub fn from_wire(value: f64, flags: u32, assist: f64) -> Result<Self, ValidationError> {
        if flags & !PLAY_FLAGS != 0 {
            return Err(ValidationError::Inconsistent {
                field: "flags",
                rule: "unknown flag bits (only PLAY_FLAG_FOLLOW = 1 is defined)",
            });
        }
        let options = PlayOptions {
            speed: value,
            follow: flags & PLAY_FLAG_FOLLOW != 0,
            assist,
        };
        options.check()?;
        Ok(options)
    }

    /// The wire's `flags` word of these options.
    pub fn flags(&self) -> u32 {
        if self.follow { PLAY_FLAG_FOLLOW } else { 0 }
    }

    /// Checks the speed range, the assist range and that only following uses assist below 1.
    pub fn check(&self) -> Result<(), ValidationError> {
        if !self.speed.is_finite() {
            return Err(ValidationError::NonFinite {
                field: "value",
                index: 0,
            });
        }
        if !(PLAY_SPEED_MIN..=PLAY_SPEED_MAX).contains(&self.speed) {
            return Err(ValidationError::BadValue {
                field: "value",
                index: 0,
                rule: "play speed must lie in PLAY_SPEED_MIN..=PLAY_SPEED_MAX (0.05..=4)",
            });
        }
        if !self.assist.is_finite() {
            return Err(ValidationError::NonFinite {
                field: "assist",
                index: 0,
            });
        }
        if !(0.0..=1.0).contains(&self.assist) {
            return Err(ValidationError::BadValue {
                field: "assist",
                index: 0,
                rule: "assist must lie in 0..=1 (0 = transparent, 1 = full tracking)",
            });
        }
        if !self.follow && self.assist != 1.0 {
            return Err(ValidationError::Inconsistent {
                field: "assist",
                rule: "must be 1 for a fixed-pace playback (assist blends the following mode)",
            });
        }
        Ok(())
    }
}

impl Request<'_> {
    /// The kind of this request.
    pub fn kind(&self) -> RequestKind {
        match self {
            Request::Status => RequestKind::Status,
            Request::Hold => RequestKind::Hold,
            Request::Stop => RequestKind::Stop,
            Request::Reset => RequestKind::Reset,
            Request::Teach { .. } => RequestKind::Teach,
            Request::TeachStop => RequestKind::TeachStop,
            Request::Train { .. } => RequestKind::Train,
            Request::Play { .. } => RequestKind::Play,
            Request::SkillInfo { .. } => RequestKind::SkillInfo,
            Request::CancelUpload { .. } => RequestKind::CancelUpload,
        }
    }
}

impl ControlRequest {
    /// Encodes a request (checking the skill name and the speed as `decode` will).
    pub fn encode(seq: u64, stamp_ns: u64, request: &Request<'_>) -> Result<Self, ValidationError> {
        let mut out = ControlRequest {
            seq,
            stamp_ns,
            arg: 0,
            value: 0.0,
            assist: 0.0,
            kind: request.kind().as_u32(),
            flags: 0,
            skill: [0; SKILL_NAME_CAP],
        };
        match *request {
            Request::Teach { skill } | Request::Train { skill } => {
                out.skill = skill_name(skill, "skill")?;
            }
            Request::Play { skill, options } => {
                out.skill = skill_name(skill, "skill")?;
                out.value = options.speed;
                out.flags = options.flags();
                out.assist = options.assist;
            }
            Request::SkillInfo { index } => out.arg = index,
            Request::CancelUpload { upload_id } => out.arg = upload_id,
            Request::Status
            | Request::Hold
            | Request::Stop
            | Request::Reset
            | Request::TeachStop => {}
        }
        out.decode()?;
        Ok(out)
    }

    /// Checks every field and returns the request it encodes. A skill name is required exactly by
    /// `Teach`, `Train` and `Play` (others must leave it empty); a speed, flags and an assist
    /// only by `Play` (others must leave them 0).
    pub fn decode(&self) -> Result<Request<'_>, ValidationError> {
        let kind = RequestKind::decode(self.kind, "kind")?;
        let needs_skill = matches!(
            kind,
            RequestKind::Teach | RequestKind::Train | RequestKind::Play
        );
        let skill = if needs_skill {
            read_skill_name(&self.skill, "skill")?
        } else {
            if self.skill.iter().any(|&b| b != 0) {
                return Err(ValidationError::Inconsistent {
                    field: "skill",
                    rule: "must be empty for this request kind",
                });
            }
            ""
        };
        let is_play = kind == RequestKind::Play;
        if !is_play {
            for (field, zero) in [
                ("value", self.value.to_bits() == 0),
                ("assist", self.assist.to_bits() == 0),
                ("flags", self.flags == 0),
            ] {
                if !zero {
                    return Err(ValidationError::Inconsistent {
                        field,
                        rule: "must be 0 for this request kind",
                    });
                }
            }
        }
        let uses_arg = matches!(kind, RequestKind::SkillInfo | RequestKind::CancelUpload);
        if !uses_arg && self.arg != 0 {
            return Err(ValidationError::Inconsistent {
                field: "arg",
                rule: "must be 0 for this request kind",
            });
        }
        Ok(match kind {
            RequestKind::Status => Request::Status,
            RequestKind::Hold => Request::Hold,
            RequestKind::Stop => Request::Stop,
            RequestKind::Reset => Request::Reset,
            RequestKind::Teach => Request::Teach { skill },
            RequestKind::TeachStop => Request::TeachStop,
            RequestKind::Train => Request::Train { skill },
            RequestKind::Play => Request::Play {
                skill,
                options: PlayOptions::from_wire(self.value, self.flags, self.assist)?,
            },
            RequestKind::SkillInfo => Request::SkillInfo { index: self.arg },
            RequestKind::CancelUpload => Request::CancelUpload {
                upload_id: self.arg,
            },
        })
    }
}

impl Validate for ControlRequest {
    fn validate(&self) -> Result<(), ValidationError> {
        self.decode().map(|_| ())
    }
}

/// The daemon's answer to a [`ControlRequest`] (daemon -> client).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("exoteach::ControlResponse")
)]
#[repr(C)]
pub struct ControlResponse {
    /// The daemon's response counter.
    pub seq: u64,
    /// `CLOCK_MONOTONIC` when written, ns.
    pub stamp_ns: u64,
    /// The `ControlRequest::seq` answered.
    pub request_seq: u64,
    /// `SkillInfo`: the skill's trajectory duration in s (0 if not trained); else 0.
    pub value: f64,
    /// A [`ResponseCode`].
    pub code: u32,
    /// The daemon's [`Mode`] after handling the request.
    pub mode: u32,
    /// `SkillInfo`: the index answered; else 0.
    pub skill_index: u32,
    /// The number of skills the daemon has now.
    pub skill_count: u32,
    /// `SkillInfo`: the number of stored demonstrations of the skill; else 0.
    pub skill_demos: u32,
    /// `SkillInfo`: 1 if the skill is trained (playable), else 0.
    pub skill_trained: u32,
    /// `SkillInfo`: the skill's name; else the skill of the request, or empty.
    pub skill: [u8; SKILL_NAME_CAP],
    /// Why (for anything but `Ok`; may be empty for `Ok`): UTF-8, NUL-terminated.
    pub reason: [u8; REASON_CAP],
}

impl ControlResponse {
    /// A response without skill details; `reason` is truncated to fit.
    pub fn new(
        seq: u64,
        stamp_ns: u64,
        request_seq: u64,
        code: ResponseCode,
        mode: Mode,
        reason: &str,
    ) -> Self {
        ControlResponse {
            seq,
            stamp_ns,
            request_seq,
            value: 0.0,
            code: code.as_u32(),
            mode: mode.as_u32(),
            skill_index: 0,
            skill_count: 0,
            skill_demos: 0,
            skill_trained: 0,
            skill: [0; SKILL_NAME_CAP],
            reason: write_text_truncated(reason),
        }
    }

    /// The decoded code (after `validate`, never fails).
    pub fn response_code(&self) -> Result<ResponseCode, ValidationError> {
        ResponseCode::decode(self.code, "code")
    }

    /// The decoded mode (after `validate`, never fails).
    pub fn mode_code(&self) -> Result<Mode, ValidationError> {
        Mode::decode(self.mode, "mode")
    }

    /// The reason text (after `validate`, never fails).
    pub fn reason_text(&self) -> Result<&str, ValidationError> {
        read_text(&self.reason, "reason", 0)
    }

    /// The skill name, empty if none (after `validate`, never fails).
    pub fn skill_name(&self) -> Result<&str, ValidationError> {
        if self.skill.iter().all(|&b| b == 0) {
            Ok("")
        } else {
            read_skill_name(&self.skill, "skill")
        }
    }
}

impl Validate for ControlResponse {
    fn validate(&self) -> Result<(), ValidationError> {
        self.response_code()?;
        self.mode_code()?;
        self.reason_text()?;
        self.skill_name()?;
        if !self.value.is_finite() {
            return Err(ValidationError::NonFinite {
                field: "value",
                index: 0,
            });
        }
        flag(self.skill_trained, "skill_trained")?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALL: [Request<'static>; 11] = [
        Request::Status,
        Request::Hold,
        Request::Stop,
        Request::Reset,
        Request::Teach { skill: "reach" },
        Request::TeachStop,
        Request::Train { skill: "reach" },
        Request::Play {
            skill: "wave-2",
            options: PlayOptions::fixed(0.5),
        },
        Request::Play {
            skill: "wave-2",
            options: PlayOptions::following(1.25, 0.3),
        },
        Request::SkillInfo { index: 3 },
        Request::CancelUpload { upload_id: 0xfeed },
    ];

    #[test]
    fn every_request_round_trips() {
        for (i, request) in ALL.iter().enumerate() {
            let wire = ControlRequest::encode(i as u64, 7, request).unwrap();
            assert_eq!(wire.kind, request.kind().as_u32());
            assert_eq!(wire.decode(), Ok(*request));
        }
    }

    #[test]
    fn malformed_requests_name_the_field() {
        let good = ControlRequest::encode(
            1,
            0,
            &Request::Play {
                skill: "reach",
                options: PlayOptions::fixed(1.0),
            },
        )
        .unwrap();

        let mut bad = good;
        bad.kind = 0;
        assert_eq!(
            bad.decode(),
            Err(ValidationError::UnknownCode {
                field: "kind",
                value: 0
            })
        );
        bad.kind = 99;
        assert_eq!(
            bad.decode(),
            Err(ValidationError::UnknownCode {
                field: "kind",
                value: 99
            })
        );

        for speed in [f64::NAN, f64::INFINITY] {
            let mut bad = good;
            bad.value = speed;
            assert_eq!(
                bad.decode(),
                Err(ValidationError::NonFinite {
                    field: "value",
                    index: 0
                })
            );
        }
        for speed in [0.0, -1.0, 0.049, 4.01] {
            let mut bad = good;
            bad.value = speed;
            assert!(
                matches!(
                    bad.decode(),
                    Err(ValidationError::BadValue { field: "value", .. })
                ),
                "{speed}"
            );
        }

        let mut bad = good;
        bad.skill = [b'a'; SKILL_NAME_CAP];
        assert!(matches!(
            bad.decode(),
            Err(ValidationError::NotTerminated { field: "skill", .. })
        ));
        let mut bad = good;
        bad.skill[0] = b'/';
        assert!(matches!(
            bad.decode(),
            Err(ValidationError::BadName { field: "skill", .. })
        ));

        // Fields a kind does not use must be empty, so nothing is silently ignored.
        let mut bad = ControlRequest::encode(1, 0, &Request::Hold).unwrap();
        bad.skill[0] = b'x';
        assert!(matches!(
            bad.decode(),
            Err(ValidationError::Inconsistent { field: "skill", .. })
        ));
        let mut bad = ControlRequest::encode(1, 0, &Request::Hold).unwrap();
        bad.arg = 1;
        assert!(matches!(
            bad.decode(),
            Err(ValidationError::Inconsistent { field: "arg", .. })
        ));
        let mut bad = ControlRequest::encode(1, 0, &Request::Stop).unwrap();
        bad.value = 1.0;
        assert!(matches!(
            bad.decode(),
            Err(ValidationError::Inconsistent { field: "value", .. })
        ));
        // A request that needs a skill without one.
        let mut bad = good;
        bad.skill = [0; SKILL_NAME_CAP];
        assert!(matches!(
            bad.decode(),
            Err(ValidationError::BadName { field: "skill", .. })
        ));

        assert!(ControlRequest::encode(1, 0, &Request::Teach { skill: "no spaces" }).is_err());
    }

    #[test]
    fn play_options_are_encoded_and_checked() {
        let follow = ControlRequest::encode(
            1,
            0,
            &Request::Play {
                skill: "reach",
                options: PlayOptions::following(1.0, 0.5),
            },
        )
        .unwrap();
        assert_eq!(follow.flags, PLAY_FLAG_FOLLOW);
        assert_eq!(follow.assist, 0.5);
        let fixed = ControlRequest::encode(
            1,
            0,
            &Request::Play {
                skill: "reach",
                options: PlayOptions::fixed(1.0),
            },
        )
        .unwrap();
        assert_eq!((fixed.flags, fixed.assist), (0, 1.0));

        // Assist outside 0..=1, or not finite, is refused naming `assist`.
        for assist in [-0.01, 1.01, -1.0] {
            let mut bad = follow;
            bad.assist = assist;
            assert!(
                matches!(
                    bad.decode(),
                    Err(ValidationError::BadValue {
                        field: "assist",
                        ..
                    })
                ),
                "{assist}"
            );
        }
        for assist in [f64::NAN, f64::NEG_INFINITY] {
            let mut bad = follow;
            bad.assist = assist;
            assert_eq!(
                bad.decode(),
                Err(ValidationError::NonFinite {
                    field: "assist",
                    index: 0
                })
            );
        }
        // The bounds themselves are allowed.
        for assist in [0.0, 1.0] {
            let mut ok = follow;
            ok.assist = assist;
            assert!(ok.decode().is_ok(), "{assist}");
        }
        // A fixed playback has no assist below 1.
        let mut bad = fixed;
        bad.assist = 0.5;
        assert!(matches!(
            bad.decode(),
            Err(ValidationError::Inconsistent {
                field: "assist",
                ..
            })
        ));
        // Unknown flag bits are refused, alone or with the follow bit.
        for flags in [2, 1 << 31, PLAY_FLAG_FOLLOW | 4] {
            let mut bad = follow;
            bad.flags = flags;
            assert!(
                matches!(
                    bad.decode(),
                    Err(ValidationError::Inconsistent { field: "flags", .. })
                ),
                "{flags:#x}"
            );
        }
        // Other kinds leave flags and assist 0.
        let mut bad = ControlRequest::encode(1, 0, &Request::Status).unwrap();
        bad.flags = PLAY_FLAG_FOLLOW;
        assert!(matches!(
            bad.decode(),
            Err(ValidationError::Inconsistent { field: "flags", .. })
        ));
        let mut bad = ControlRequest::encode(1, 0, &Request::Train { skill: "reach" }).unwrap();
        bad.assist = 1.0;
        assert!(matches!(
            bad.decode(),
            Err(ValidationError::Inconsistent {
                field: "assist",
                ..
            })
        ));
        // Encode refuses what decode would.
        assert!(
            ControlRequest::encode(
                1,
                0,
                &Request::Play {
                    skill: "reach",
                    options: PlayOptions::following(1.0, 2.0),
                },
            )
            .is_err()
        );
    }

    #[test]
    fn responses_validate_codes_text_and_flags() {
        let r = ControlResponse::new(
            1,
            2,
            3,
            ResponseCode::Refused,
            Mode::Fault,
            "not in fault mode",
        );
        assert!(r.validate().is_ok());
        assert_eq!(r.reason_text(), Ok("not in fault mode"));
        assert_eq!(r.skill_name(), Ok(""));

        let long = "x".repeat(500);
        let r2 = ControlResponse::new(1, 2, 3, ResponseCode::Ok, Mode::Idle, &long);
        assert_eq!(r2.reason_text().map(str::len), Ok(REASON_CAP - 1));

        let mut bad = r;
        bad.code = 0;
        assert_eq!(
            bad.validate(),
            Err(ValidationError::UnknownCode {
                field: "code",
                value: 0
            })
        );
        let mut bad = r;
        bad.mode = 6;
        assert_eq!(
            bad.validate(),
            Err(ValidationError::UnknownCode {
                field: "mode",
                value: 6
            })
        );
        let mut bad = r;
        bad.reason = [b'!'; REASON_CAP];
        assert!(matches!(
            bad.validate(),
            Err(ValidationError::NotTerminated {
                field: "reason",
                ..
            })
        ));
        let mut bad = r;
        bad.skill_trained = 2;
        assert!(matches!(
            bad.validate(),
            Err(ValidationError::OutOfRange {
                field: "skill_trained",
                ..
            })
        ));
        let mut bad = r;
        bad.value = f64::NAN;
        assert!(bad.validate().is_err());
    }
}

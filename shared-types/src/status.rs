//! The daemon's published state: its status (about 50 Hz, history 1) and a tracking sample every
//! control cycle.

#[cfg(feature = "ipc")]
use iceoryx2::prelude::ZeroCopySend;

use crate::codes::{Clock, FaultRule, FollowStatus, Mode, SchedMode, TrainingState};
use crate::text::{read_skill_name, read_text};
use crate::validate::{Validate, ValidationError, finite, flag, joint_count};
use crate::{MAX_JOINTS, REASON_CAP, SKILL_NAME_CAP};

/// The daemon's status, on `status`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("exoteach::DaemonStatus")
)]
#[repr(C)]
pub struct DaemonStatus {
    /// The status counter.
    pub seq: u64,
    /// `CLOCK_MONOTONIC` when written, ns.
    pub stamp_ns: u64,
    /// Simulated time of the newest joint state used, ns.
    pub sim_time_ns: u64,
    /// Control cycles run since start.
    pub cycles: u64,
    /// Control cycles that missed their deadline since start.
    pub overruns: u64,
    /// Torque commands the control loop failed to send since start.
    pub command_failures: u64,
    /// Median lateness of the control thread's wake-ups (recent window), ns.
    pub lateness_median_ns: u64,
    /// 99th percentile of the lateness (recent window), ns.
    pub lateness_p99_ns: u64,
    /// Largest lateness since start, ns.
    pub lateness_max_ns: u64,
    /// Age of the newest joint state when the last cycle ran, ns.
    pub state_age_ns: u64,
    /// The [`Mode`].
    pub mode: u32,
    /// The joint that caused the fault, or -1 (also -1 when the fault concerns no joint).
    pub fault_joint: i32,
    /// The [`FaultRule`] (`None` when not in fault).
    pub fault_rule: u32,
    /// The [`Clock`].
    pub clock: u32,
    /// The [`SchedMode`] the control thread obtained.
    pub sched: u32,
    /// 1 while the daemon's last cycle ran on a fresh, valid joint state (it accepts motion and
    /// reset requests only then), else 0.
    pub ready: u32,
    /// The [`TrainingState`].
    pub training: u32,
    /// The number of skills (ask `SkillInfo` for each).
    pub skill_count: u32,
    /// The number of joints of the robot.
    pub count: u32,
    /// The [`FollowStatus`] of the playback (`Off` unless following): why it waits or yielded.
    pub follow: u32,
    /// Progress of the running training, 0..=1 (0 when none runs).
    pub training_progress: f64,
    /// The skill being played or taught, or empty.
    pub active_skill: [u8; SKILL_NAME_CAP],
    /// The skill being trained (or last trained), or empty.
    pub training_skill: [u8; SKILL_NAME_CAP],
    /// The fault's explanation (empty when not in fault): UTF-8, NUL-terminated.
    pub fault_reason: [u8; REASON_CAP],
}

/// A skill name field that may be empty (all zero).
fn optional_skill<'a>(bytes: &'a [u8], field: &'static str) -> Result<&'a str, ValidationError> {
    if bytes.iter().all(|&b| b == 0) {
        Ok("")
    } else {
        read_skill_name(bytes, field)
    }
}

impl DaemonStatus {
    /// The active skill, empty if none (after `validate`, never fails).
    pub fn active_skill_name(&self) -> Result<&str, ValidationError> {
        optional_skill(&self.active_skill, "active_skill")
    }

    /// The skill in training, empty if none (after `validate`, never fails).
    pub fn training_skill_name(&self) -> Result<&str, ValidationError> {
        optional_skill(&self.training_skill, "training_skill")
    }

    /// The fault's explanation (after `validate`, never fails).
    pub fn fault_reason_text(&self) -> Result<&str, ValidationError> {
        read_text(&self.fault_reason, "fault_reason", 0)
    }
}

impl Validate for DaemonStatus {
    fn validate(&self) -> Result<(), ValidationError> {
        Mode::decode(self.mode, "mode")?;
        FaultRule::decode(self.fault_rule, "fault_rule")?;
        Clock::decode(self.clock, "clock")?;
        SchedMode::decode(self.sched, "sched")?;
        TrainingState::decode(self.training, "training")?;
        let follow = FollowStatus::decode(self.follow, "follow")?;
        if follow != FollowStatus::Off && self.mode != Mode::Play.as_u32() {
            return Err(ValidationError::Inconsistent {
                field: "follow",
                rule: "must be off outside play",
            });
        }
        flag(self.ready, "ready")?;
        let n = joint_count(self.count, "count")?;
        if self.fault_joint != -1 && !(0..n as i32).contains(&self.fault_joint) {
            return Err(ValidationError::BadValue {
                field: "fault_joint",
                index: 0,
                rule: "must be -1 (none) or a joint index below count",
            });
        }
        finite(&[self.training_progress], "training_progress")?;
        if !(0.0..=1.0).contains(&self.training_progress) {
            return Err(ValidationError::BadValue {
                field: "training_progress",
                index: 0,
                rule: "must lie in 0..=1",
            });
        }
        self.active_skill_name()?;
        self.training_skill_name()?;
        self.fault_reason_text()?;
        Ok(())
    }
}

impl Default for DaemonStatus {
    fn default() -> Self {
        DaemonStatus {
            seq: 0,
            stamp_ns: 0,
            sim_time_ns: 0,
            cycles: 0,
            overruns: 0,
            command_failures: 0,
            lateness_median_ns: 0,
            lateness_p99_ns: 0,
            lateness_max_ns: 0,
            state_age_ns: 0,
            mode: Mode::Idle.as_u32(),
            fault_joint: -1,
            fault_rule: FaultRule::None.as_u32(),
            clock: Clock::Realtime.as_u32(),
            sched: SchedMode::Other.as_u32(),
            ready: 0,
            training: TrainingState::Idle.as_u32(),
            skill_count: 0,
            count: 1,
            follow: FollowStatus::Off.as_u32(),
            training_progress: 0.0,
            active_skill: [0; SKILL_NAME_CAP],
            training_skill: [0; SKILL_NAME_CAP],
            fault_reason: [0; REASON_CAP],
        }
    }
}

/// What the control loop did in one cycle, on `tracking`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "ipc",
    derive(ZeroCopySend),
    type_name("exoteach::TrackingSample")
)]
#[repr(C)]
pub struct TrackingSample {
    /// The control cycle.
    pub seq: u64,
    /// `CLOCK_MONOTONIC` when written, ns; in lockstep the simulated time of the joint state
    /// used (= `sim_time_ns`), so that lockstep runs are bit-identical.
    pub stamp_ns: u64,
    /// Simulated time of the joint state used, ns.
    pub sim_time_ns: u64,
    /// The `JointState::seq` used.
    pub state_seq: u64,
    /// The [`Mode`] during the cycle.
    pub mode: u32,
    /// Number of joints used.
    pub count: u32,
    /// Desired positions, rad.
    pub q_des: [f64; MAX_JOINTS],
    /// Desired velocities, rad/s.
    pub dq_des: [f64; MAX_JOINTS],
    /// Measured positions, rad.
    pub q: [f64; MAX_JOINTS],
    /// Measured velocities, rad/s.
    pub dq: [f64; MAX_JOINTS],
    /// Commanded torques, N m.
    pub tau: [f64; MAX_JOINTS],
    /// The reference's phase in 0..=1 of the skill while playing it, after the approach; 0 in
    /// other modes and during the approach.
    pub phase: f64,
    /// The estimated phase of the wearer in 0..=1 while following; -1 when not following.
    pub phase_estimate: f64,
}

impl Validate for TrackingSample {
    fn validate(&self) -> Result<(), ValidationError> {
        Mode::decode(self.mode, "mode")?;
        let n = joint_count(self.count, "count")?;
        finite(&self.q_des[..n], "q_des")?;
        finite(&self.dq_des[..n], "dq_des")?;
        finite(&self.q[..n], "q")?;
        finite(&self.dq[..n], "dq")?;
        finite(&self.tau[..n], "tau")?;
        finite(&[self.phase], "phase")?;
        finite(&[self.phase_estimate], "phase_estimate")?;
        if !(0.0..=1.0).contains(&self.phase) {
            return Err(ValidationError::BadValue {
                field: "phase",
                index: 0,
                rule: "must lie in 0..=1",
            });
        }
        if self.phase_estimate != -1.0 && !(0.0..=1.0).contains(&self.phase_estimate) {
            return Err(ValidationError::BadValue {
                field: "phase_estimate",
                index: 0,
                rule: "must be -1 (not following) or lie in 0..=1",
            });
        }
        if self.mode != Mode::Play.as_u32() && (self.phase != 0.0 || self.phase_estimate != -1.0) {
            return Err(ValidationError::Inconsistent {
                field: "phase",
                rule: "outside play the phase is 0 and the phase estimate -1",
            });
        }
        Ok(())
    }
}

impl Default for TrackingSample {
    fn default() -> Self {
        TrackingSample {
            seq: 0,
            stamp_ns: 0,
            sim_time_ns: 0,
            state_seq: 0,
            mode: Mode::Idle.as_u32(),
            count: 1,
            q_des: [0.0; MAX_JOINTS],
            dq_des: [0.0; MAX_JOINTS],
            q: [0.0; MAX_JOINTS],
            dq: [0.0; MAX_JOINTS],
            tau: [0.0; MAX_JOINTS],
            phase: 0.0,
            phase_estimate: -1.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    type Mutation = &'static dyn Fn(&mut DaemonStatus);

    #[test]
    fn status_checks_every_code_and_the_fault_joint() {
        let good = DaemonStatus {
            count: 4,
            ..DaemonStatus::default()
        };
        assert!(good.validate().is_ok());
        let cases: [(Mutation, &str); 12] = [
            (&|s| s.follow = 0, "follow"),
            (&|s| s.follow = FollowStatus::Waiting.as_u32(), "follow"),
            (&|s| s.mode = 0, "mode"),
            (&|s| s.fault_rule = 0, "fault_rule"),
            (&|s| s.clock = 3, "clock"),
            (&|s| s.sched = 0, "sched"),
            (&|s| s.training = 9, "training"),
            (&|s| s.ready = 2, "ready"),
            (&|s| s.fault_joint = 4, "fault_joint"),
            (&|s| s.fault_joint = -2, "fault_joint"),
            (&|s| s.training_progress = 1.5, "training_progress"),
            (&|s| s.active_skill[0] = b' ', "active_skill"),
        ];
        for (mutate, field) in cases {
            let mut s = good;
            mutate(&mut s);
            let err = s.validate().unwrap_err();
            assert!(
                err.to_string().contains(&format!("`{field}")),
                "{field}: {err}"
            );
        }
        let mut s = good;
        s.fault_joint = 3;
        assert!(s.validate().is_ok());
        let mut s = good;
        s.mode = Mode::Play.as_u32();
        s.follow = FollowStatus::YieldedTorque.as_u32();
        assert!(s.validate().is_ok());
    }

    #[test]
    fn tracking_checks_mode_count_and_values() {
        let good = TrackingSample {
            count: 2,
            ..TrackingSample::default()
        };
        assert!(good.validate().is_ok());
        let mut s = good;
        s.tau[1] = f64::NAN;
        assert_eq!(
            s.validate(),
            Err(ValidationError::NonFinite {
                field: "tau",
                index: 1
            })
        );
        let mut s = good;
        s.mode = 0;
        assert!(s.validate().is_err());
    }

    #[test]
    fn tracking_checks_the_two_phases() {
        let playing = TrackingSample {
            count: 2,
            mode: Mode::Play.as_u32(),
            phase: 0.4,
            phase_estimate: 0.38,
            ..TrackingSample::default()
        };
        assert!(playing.validate().is_ok());
        for (phase, estimate) in [(0.0, -1.0), (1.0, 1.0), (1.0, 0.0)] {
            let s = TrackingSample {
                phase,
                phase_estimate: estimate,
                ..playing
            };
            assert!(s.validate().is_ok(), "{phase} {estimate}");
        }
        let cases: [(f64, f64, &str); 7] = [
            (f64::NAN, 0.5, "phase"),
            (0.5, f64::INFINITY, "phase_estimate"),
            (-0.01, 0.5, "phase"),
            (1.01, 0.5, "phase"),
            (0.5, -0.5, "phase_estimate"),
            (0.5, 1.5, "phase_estimate"),
            (0.5, -1.01, "phase_estimate"),
        ];
        for (phase, estimate, field) in cases {
            let s = TrackingSample {
                phase,
                phase_estimate: estimate,
                ..playing
            };
            let err = s.validate().unwrap_err();
            assert!(
                err.to_string().contains(&format!("`{field}[")),
                "{phase} {estimate}: {err}"
            );
        }
        // Outside play: phase 0 and no estimate.
        let hold = TrackingSample {
            mode: Mode::Hold.as_u32(),
            ..playing
        };
        assert!(matches!(
            hold.validate(),
            Err(ValidationError::Inconsistent { field: "phase", .. })
        ));
        let hold = TrackingSample {
            mode: Mode::Hold.as_u32(),
            phase: 0.0,
            phase_estimate: -1.0,
            ..playing
        };
        assert!(hold.validate().is_ok());
    }
}

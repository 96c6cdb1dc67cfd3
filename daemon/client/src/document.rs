//! The status as one JSON document: what `exoteach status --json` prints and the console serves.

use serde_json::json;
use shared_types::{Clock, DaemonStatus, FaultRule, FollowStatus, Mode, SchedMode, TrainingState};

use super::SkillInfo;

/// The name of the wire code `value` of type `T`, or `unknown` when it is no such code.
pub fn code_name<T: TryFrom<u32> + std::fmt::Display>(value: u32, unknown: &str) -> String {
    T::try_from(value).map_or_else(|_| unknown.to_owned(), |code| code.to_string())
}

/// What a following playback does and why, in words (`None` when it does not follow).
pub fn follow_text(status: &DaemonStatus) -> Option<&'static str> {
    Some(match FollowStatus::try_from(status.follow).ok()? {
        FollowStatus::Off => return None,
        FollowStatus::Following => "following the wearer",
        FollowStatus::Waiting => "waiting for the wearer, who stopped",
        FollowStatus::YieldedTorque => {
            "yielded: a joint's tracking torque stayed beyond play.yield_torque_nm; the reference \
             is paused and the arm held softly until the wearer moves on"
        }
        FollowStatus::YieldedError => {
            "yielded: a joint's tracking error stayed beyond play.yield_error_rad; the reference \
             is paused and the arm held softly until the wearer moves on"
        }
    })
}

/// One skill as the status document lists it.
pub fn skill_json(skill: &SkillInfo) -> serde_json::Value {
    json!({
        "name": skill.name,
        "demos": skill.demos,
        "trained": skill.trained,
        "duration_s": skill.duration_s,
    })
}

/// The status document: mode, fault, skills, cycles, timing and training.
pub fn status_json(status: &DaemonStatus, skills: &[SkillInfo]) -> serde_json::Value {
    let mode = code_name::<Mode>(status.mode, "unknown");
    let faulted = status.mode == Mode::Fault.as_u32();
    let fault = faulted.then(|| status.fault_reason_text().unwrap_or("").to_owned());
    json!({
        "mode": mode,
        "fault": fault,
        "fault_rule": faulted.then(|| code_name::<FaultRule>(status.fault_rule, "unknown")),
        "fault_joint": (faulted && status.fault_joint >= 0).then_some(status.fault_joint),
        "skills": skills.iter().map(skill_json).collect::<Vec<_>>(),
        "cycles": status.cycles,
        "overruns": status.overruns,
        "command_failures": status.command_failures,
        "rt": status.sched == SchedMode::Fifo.as_u32(),
        "sched": code_name::<SchedMode>(status.sched, "unknown"),
        "clock": code_name::<Clock>(status.clock, "unknown"),
        "ready": status.ready == 1,
        "lateness_ns": {
            "median": status.lateness_median_ns,
            "p99": status.lateness_p99_ns,
            "max": status.lateness_max_ns,
        },
        "state_age_ns": status.state_age_ns,
        "sim_time_s": status.sim_time_ns as f64 * 1e-9,
        "active_skill": status.active_skill_name().unwrap_or(""),
        "follow": {
            "state": code_name::<FollowStatus>(status.follow, "unknown"),
            "why": follow_text(status),
        },
        "training": {
            "state": code_name::<TrainingState>(status.training, "unknown"),
            "skill": status.training_skill_name().unwrap_or(""),
            "progress": status.training_progress,
        },
    })
}

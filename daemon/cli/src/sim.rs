//! `exoteach sim [--robot exo4|planar2 | --urdf FILE [--config FILE] [--q0 A,B,..]]
//! [--task reach|line|circle] [--demos N] [--clock lockstep|realtime] [--out DIR] [--seed S]
//! [--patient-pace P [--patient-stop S] [--patient-stop-at U] [--patient-assist A]]`:
//! the whole system on the simulated exoskeleton, or on a robot of the user's, in one command
//! (see [`exoteach_sim`]).

use std::path::PathBuf;

use clap::ValueEnum;

use super::{CliError, CliResult, outln};
use exoteach_sim::config::UserRobot;
use exoteach_sim::patient::PatientPlan;
use exoteach_sim::session::{self, Options};
use exoteach_sim::task::TaskKind;
use shared_types::Clock;

/// The simulated robots.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Robot {
    /// The 4-joint upper-limb exoskeleton (config/robots/exo4.urdf).
    Exo4,
    /// The two-link planar arm of the paper (config/robots/planar2.urdf).
    Planar2,
}

/// Arguments of `exoteach sim`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The robot.
    #[arg(long, value_enum, default_value_t = Robot::Exo4)]
    pub robot: Robot,
    /// A robot of your own instead: its URDF; the task is a reach from the home posture to a
    /// fraction of each joint's range and back, with gains derived from its inertia.
    #[arg(long, conflicts_with = "robot")]
    pub urdf: Option<PathBuf>,
    /// With --urdf: a daemon configuration (as config/exoteach.toml) whose gains, safety settings
    /// and [limits.<joint>] tables to use.
    #[arg(long, requires = "urdf")]
    pub config: Option<PathBuf>,
    /// With --urdf: the home posture, one value per moving joint in the model's order
    /// (default: the middle of each joint's range, 0 on a continuous joint).
    #[arg(
        long,
        requires = "urdf",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    pub q0: Option<Vec<f64>>,
    /// The task (default: reach on exo4, line on planar2).
    #[arg(long, value_enum)]
    pub task: Option<TaskKind>,
    /// Number of demonstrations.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u16).range(2..=50))]
    pub demos: u16,
    /// lockstep: simulated time, as fast as possible, the same result every run; realtime: 1 kHz
    /// on the wall clock.
    #[arg(long, value_enum, default_value_t = Clock::Lockstep)]
    pub clock: Clock,
    /// Output folder (default: a new sim-out-<UTC time> in the current folder).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Seed of the teacher's variations.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// After the teacher's playback, a simulated patient wants the motion at P times the taught
    /// pace (0.25 to 4); the skill is played to it at the taught pace, then following it.
    #[arg(long, value_name = "P", allow_negative_numbers = true)]
    pub patient_pace: Option<f64>,
    /// The patient stands still for SECONDS (0 to 60) from --patient-stop-at of its motion.
    #[arg(
        long,
        value_name = "SECONDS",
        requires = "patient_pace",
        allow_negative_numbers = true
    )]
    pub patient_stop: Option<f64>,
    /// When the stop begins, a fraction of the patient's motion time (default 0.5, the middle).
    #[arg(
        long,
        value_name = "U",
        requires = "patient_stop",
        allow_negative_numbers = true
    )]
    pub patient_stop_at: Option<f64>,
    /// The follow playback's assistance to the patient, 0 (transparent) to 1 (full tracking).
    #[arg(
        long,
        value_name = "A",
        requires = "patient_pace",
        allow_negative_numbers = true
    )]
    pub patient_assist: Option<f64>,
}

/// Runs `exoteach sim`.
pub fn run(args: Args) -> CliResult {
    let user_robot = args.urdf.map(|urdf| UserRobot {
        urdf,
        config: args.config,
        q0: args.q0,
    });
    let task = match (args.robot, args.task) {
        (_, None | Some(TaskKind::Reach)) if user_robot.is_some() => TaskKind::Reach,
        (_, Some(task)) if user_robot.is_some() => {
            return Err(CliError {
                message: format!(
                    "--task {task} is not a task of --urdf: a robot of your own has the generic reach"
                ),
            });
        }
        (Robot::Exo4, None) => TaskKind::Reach,
        (Robot::Planar2, None) => TaskKind::Line,
        (Robot::Exo4, Some(TaskKind::Reach)) => TaskKind::Reach,
        (Robot::Planar2, Some(task @ (TaskKind::Line | TaskKind::Circle))) => task,
        (robot, Some(task)) => {
            return Err(CliError {
                message: format!(
                    "--task {task} is not a task of --robot {}: exo4 has reach, planar2 has line and circle",
                    robot
                        .to_possible_value()
                        .map_or("?".into(), |v| v.get_name().to_string())
                ),
            });
        }
    };
    let patient = match args.patient_pace {
        Some(pace) => Some(
            PatientPlan::new(
                pace,
                args.patient_stop.unwrap_or(0.0),
                args.patient_stop_at.unwrap_or(0.5),
                args.patient_assist.unwrap_or(1.0),
            )
            .map_err(|e| CliError {
                message: format!("{e} (nothing was run)"),
            })?,
        ),
        None => None,
    };
    let out = args
        .out
        .unwrap_or_else(|| PathBuf::from(format!("sim-out-{}", utc_stamp(unix_seconds()))));
    let options = Options {
        task,
        user_robot,
        demos: usize::from(args.demos),
        clock: args.clock,
        out,
        seed: args.seed,
        command_line: std::env::args().collect::<Vec<_>>().join(" "),
        patient,
    };
    let summary = session::run(&options)?;
    outln!("{}", summary.line());
    Ok(())
}

fn unix_seconds() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

/// `YYYYMMDD-HHMMSS` in UTC for seconds since 1970.
pub fn utc_stamp(seconds: u64) -> String {
    let t = shared_types::time::UtcTime::from_unix_seconds(seconds);
    format!(
        "{:04}{:02}{:02}-{:02}{:02}{:02}",
        t.year, t.month, t.day, t.hour, t.minute, t.second
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_stamps_match_known_dates() {
        assert_eq!(utc_stamp(0), "19700101-000000");
        // 2000-02-29 12:34:56 UTC (a leap day) and 2026-12-12 06:07:40 UTC.
        assert_eq!(utc_stamp(951_827_696), "20000229-123456");
        assert_eq!(utc_stamp(1_797_055_660), "20261212-060740");
    }
}

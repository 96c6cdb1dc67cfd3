//! `exoteach generate MODEL.toml --out TRAJ.csv [--rate HZ] [--duration S]`.

use std::fmt::Write;
use std::path::PathBuf;

use super::CliResult;
use super::train::{read, write_atomically};
use exoteach_learn::skill::Skill;
use exoteach_learn::trajectory::Trajectory;

/// The most samples `generate` writes (about 10 GB of CSV would follow from more).
const MAX_SAMPLES: f64 = 1e8;

/// Arguments of `exoteach generate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A trained skill (TOML).
    pub model: PathBuf,
    /// Where to write the trajectory (CSV: t, angles, velocities, accelerations).
    #[arg(long)]
    pub out: PathBuf,
    /// Samples per second (default: the demonstrations' rate, the median of their kept samples
    /// per second, so that the trajectory compares sample for sample with them; the daemon
    /// evaluates q*(t) at its own rate whatever this is).
    #[arg(long, allow_negative_numbers = true)]
    pub rate: Option<f64>,
    /// Duration in seconds (default: the skill's own duration).
    #[arg(long, allow_negative_numbers = true)]
    pub duration: Option<f64>,
}

/// Runs `exoteach generate`: header `t,<joints>,<joint>.vel...,<joint>.acc...`, samples every
/// 1/rate s from 0, and a last one at the duration.
pub fn run(args: Args) -> CliResult {
    if let Some(rate) = args.rate
        && !(rate.is_finite() && rate > 0.0)
    {
        return Err(format!("--rate {rate}: must be finite and > 0").into());
    }
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        return Err(format!("--duration {d}: must be finite and > 0").into());
    }
    let source = args.model.display().to_string();
    let skill = Skill::from_toml_str(&read(&args.model)?, &source)?;
    let Some(rate) = args.rate.or_else(|| skill.sample_rate()) else {
        return Err(format!(
            "{source}: records no demonstration with a sample rate (demos): give --rate"
        )
        .into());
    };
    let traj =
        Trajectory::from_skill(&skill, args.duration).map_err(|e| format!("{source}: {e}"))?;
    let n = skill.joints.len();
    let mut out = String::from("t");
    for suffix in ["", ".vel", ".acc"] {
        for name in &skill.joints {
            let _ = write!(out, ",{name}{suffix}");
        }
    }
    out.push('\n');
    let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let duration = traj.duration();
    let steps = traj.sample_steps(rate);
    if steps > MAX_SAMPLES {
        let whose = if args.rate.is_some() {
            "--rate"
        } else {
            "the demonstrations' rate (give --rate)"
        };
        return Err(format!(
            "{whose} {rate} Hz over {duration} s: {steps:e} samples, more than the {MAX_SAMPLES} this command writes"
        )
        .into());
    }
    let times = traj.sample_times(rate);
    for t in times {
        traj.evaluate(t, &mut q, &mut dq, &mut ddq);
        let _ = write!(out, "{t}");
        for v in q.iter().chain(&dq).chain(&ddq) {
            let _ = write!(out, ",{v}");
        }
        out.push('\n');
    }
    write_atomically(&args.out, out.as_bytes())
}

//! `exoteach-plant simulate --urdf ROBOT.urdf --torques TAU.csv --out STATES.csv [..]`: integrates
//! the dynamics offline under a piecewise-constant torque profile (sim-plant/README.md).

use std::fmt::Write as _;
use std::path::PathBuf;

use crate::cli::atomic::write_atomic;
use crate::cli::torques::{CsvError, TorqueProfile};
use crate::friction::FrictionMode;
use crate::integrator::Integrator;
use crate::model::Model;
use crate::simulator::{SimError, SimOptions, Simulator, State, StepError};
use crate::urdf::{self, UrdfError};

/// The most steps one run writes (the CSV is built in memory: about 2 GB at 4 joints).
const MAX_STEPS: f64 = 1e7;

/// Why `exoteach-plant simulate` stopped; nothing was written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimulateError {
    /// The robot cannot be loaded.
    #[error(transparent)]
    Urdf(#[from] UrdfError),
    /// The torque file cannot be read.
    #[error("{file}: cannot read: {source}")]
    Read {
        /// The torque file.
        file: String,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The torque file breaks a rule.
    #[error(transparent)]
    Torques(#[from] CsvError),
    /// An option's value breaks a rule.
    #[error("--{option}: {rule}")]
    Option {
        /// The option, without its dashes.
        option: &'static str,
        /// The rule broken.
        rule: String,
    },
    /// The step is refused by the simulator.
    #[error("--dt: {0}")]
    Step(#[from] SimError),
    /// Without `--duration`, the torque file has a single row.
    #[error("{file}: a single row at t = 0 gives no duration: add rows or --duration")]
    NoDuration {
        /// The torque file.
        file: String,
    },
    /// The run would write more rows than this command does.
    #[error(
        "--duration {duration} s at --dt {dt} s is {steps} steps, more than the {MAX_STEPS} this \
         command writes (a longer step or a shorter run; the duration comes from the last row \
         of {file} unless --duration is given)"
    )]
    TooLong {
        /// The run's duration, s.
        duration: f64,
        /// The step, s.
        dt: f64,
        /// The steps it would take.
        steps: f64,
        /// The torque file.
        file: String,
    },
    /// The integration diverged.
    #[error("step {step} (t = {t} s): the simulation diverged: {source}")]
    Diverged {
        /// The step.
        step: usize,
        /// Its time, s.
        t: f64,
        /// What was not finite.
        source: StepError,
    },
    /// The states cannot be written.
    #[error("{file}: cannot write: {source}")]
    Write {
        /// The output file.
        file: String,
        /// The operating system's error.
        source: std::io::Error,
    },
}

/// Arguments of `exoteach-plant simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The robot (URDF).
    #[arg(long)]
    pub urdf: PathBuf,
    /// Torques: CSV `t,<joint names>`, each row held until the next.
    #[arg(long)]
    pub torques: PathBuf,
    /// Where to write the states: CSV `t,<joints>,<joint>.vel...`, one row per step.
    #[arg(long)]
    pub out: PathBuf,
    /// Initial joint angles (rad), comma-separated in URDF joint order; default: the middle of
    /// every joint's limits. The robot starts at rest.
    #[arg(long, allow_hyphen_values = true)]
    pub q0: Option<String>,
    /// Integration step (s).
    #[arg(long, default_value_t = 0.001, allow_hyphen_values = true)]
    pub dt: f64,
    /// Integration scheme.
    #[arg(long, value_enum, default_value_t = Integrator::Rk4)]
    pub integrator: Integrator,
    /// Joint friction.
    #[arg(long, value_enum, default_value_t = FrictionMode::Full)]
    pub friction: FrictionMode,
    /// Do not apply the joint limits (no limit contact).
    #[arg(long)]
    pub no_limits: bool,
    /// How long to simulate (s); default: until the last torque row.
    #[arg(long, allow_hyphen_values = true)]
    pub duration: Option<f64>,
}

fn parse_q0(text: &str, model: &Model) -> Result<Vec<f64>, SimulateError> {
    let names = model.joint_names();
    let values: Vec<&str> = text.split(',').map(str::trim).collect();
    let q0 = |rule: String| SimulateError::Option { option: "q0", rule };
    if values.len() != names.len() {
        return Err(q0(format!(
            "expected {} comma-separated angles ({}), got {}",
            names.len(),
            names.join(", "),
            values.len()
        )));
    }
    values
        .iter()
        .zip(names)
        .map(|(v, name)| match v.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(q0(format!(
                "`{v}` for joint `{name}` is not a finite number"
            ))),
        })
        .collect()
}

/// Runs `exoteach-plant simulate`.
pub fn run(args: Args) -> Result<(), SimulateError> {
    let read = urdf::read_file(&args.urdf)?;
    for warning in &read.warnings {
        tracing::warn!("{warning}");
    }
    let model = read.model;
    let tau_file = args.torques.display().to_string();
    let text = std::fs::read_to_string(&args.torques).map_err(|source| SimulateError::Read {
        file: tau_file.clone(),
        source,
    })?;
    let profile = TorqueProfile::parse(&text, &tau_file, model.joint_names())?;
    let positive = |option: &'static str, value: f64| SimulateError::Option {
        option,
        rule: format!("must be a positive number of seconds, got {value}"),
    };
    if !(args.dt.is_finite() && args.dt > 0.0) {
        return Err(positive("dt", args.dt));
    }
    let duration = match args.duration {
        Some(d) if !(d.is_finite() && d > 0.0) => return Err(positive("duration", d)),
        Some(d) => d,
        None => *profile.t.last().unwrap_or(&0.0),
    };
    if duration <= 0.0 {
        return Err(SimulateError::NoDuration { file: tau_file });
    }
    let q0 = match &args.q0 {
        Some(text) => parse_q0(text, &model)?,
        None => model.middle_posture(),
    };
    let options = SimOptions {
        dt: args.dt,
        integrator: args.integrator,
        friction: args.friction,
        limits: !args.no_limits,
    };
    let names = model.joint_names().to_vec();
    let mut simulator = Simulator::new(model, options)?;
    let steps = (duration / args.dt).round();
    if steps > MAX_STEPS {
        return Err(SimulateError::TooLong {
            duration,
            dt: args.dt,
            steps,
            file: tau_file,
        });
    }
    let steps = steps as usize;

    // Reserved up front up to 64 MiB; a longer run grows the buffer as it goes.
    let mut out = String::with_capacity(((steps + 2) * 24 * (2 * names.len() + 1)).min(64 << 20));
    out.push('t');
    for n in &names {
        let _ = write!(out, ",{n}");
    }
    for n in &names {
        let _ = write!(out, ",{n}.vel");
    }
    out.push('\n');
    let mut state = State::at_rest(q0);
    let mut row = 0usize;
    for k in 0..=steps {
        let t = k as f64 * args.dt;
        write_row(&mut out, t, &state);
        if k == steps {
            break;
        }
        // The row in force: the last one whose time is not after t (half a nanosecond of slack
        // for times written in decimal).
        while row + 1 < profile.t.len() && profile.t[row + 1] <= t + 5e-10 {
            row += 1;
        }
        simulator
            .step(&mut state, &profile.tau[row])
            .map_err(|source| SimulateError::Diverged { step: k, t, source })?;
    }
    write_atomic(&args.out, out.as_bytes()).map_err(|source| SimulateError::Write {
        file: args.out.display().to_string(),
        source,
    })
}

fn write_row(out: &mut String, t: f64, state: &State) {
    let _ = write!(out, "{t:?}");
    for v in state.q.iter().chain(&state.dq) {
        let _ = write!(out, ",{v:?}");
    }
    out.push('\n');
}

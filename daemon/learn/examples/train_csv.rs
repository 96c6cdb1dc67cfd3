//! Trains a skill from demonstration CSV files and prints the learned trajectory q*(t) as CSV:
//! `cargo run -p exoteach-learn --example train_csv -- DEMO.csv...` (progress on stderr, then
//! `t,<joint names>` sampled at the demonstrations' rate on stdout).

use std::io::Write;
use std::path::Path;
use std::process::ExitCode;

use exoteach_learn::{Demo, LearnConfig, Trajectory, train};

fn main() -> ExitCode {
    match run(std::env::args().skip(1).collect()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("train_csv: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(paths: Vec<String>) -> Result<(), Box<dyn std::error::Error>> {
    if paths.len() < 2 {
        return Err("usage: train_csv DEMO.csv DEMO.csv... (at least two demonstrations)".into());
    }
    // Each file is validated: an error names it, the line and the rule.
    let demos = (paths.iter())
        .map(|p| Demo::read_csv(Path::new(p)))
        .collect::<Result<Vec<_>, _>>()?;

    let threads = std::thread::available_parallelism().map_or(1, |t| t.get());
    let config = LearnConfig::default();
    let skill = train(&demos, &config, None, threads, &mut |p| {
        eprintln!("[{}/{}] {p}", p.done, p.total)
    })?;

    // The motion at its mean demonstrated duration, at the rate it was demonstrated; a reader
    // that stops early (`| head`) ends the program quietly.
    let trajectory = Trajectory::from_skill(&skill, None)?;
    let rate = skill.sample_rate().unwrap_or(100.0);
    match write_csv(&trajectory, &skill.joints, rate) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        written => Ok(written?),
    }
}

/// Writes `t,<joints>` and a line per sample of q*(t) to stdout.
fn write_csv(trajectory: &Trajectory, joints: &[String], rate: f64) -> std::io::Result<()> {
    let n = trajectory.n_joints();
    let (mut q, mut dq, mut ddq) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    writeln!(out, "t,{}", joints.join(","))?;
    for t in trajectory.sample_times(rate) {
        trajectory.evaluate(t, &mut q, &mut dq, &mut ddq);
        write!(out, "{t}")?;
        for angle in &q {
            write!(out, ",{angle}")?;
        }
        writeln!(out)?;
    }
    out.flush()
}

//! `exoteach plot TRACKING.csv`: the sim's figures ([`exoteach_sim::plots`]) for any tracking log
//! (`exoteach record`, `exoteach sim`): each joint over time (q* dashed, q solid) and, given the
//! robot, the hand's path through forward kinematics.

use std::path::{Path, PathBuf};

use sim_plant::data::Data;
use sim_plant::kinematics::tip_position;

use super::train::write_atomically;
use super::{CliError, CliResult, outln};
use exoteach_sim::plots::{PlotData, Track, hand_figure, joints_figure};
use exoteachd::config::{DaemonConfig, Overrides};

/// Arguments of `exoteach plot`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A tracking log: `cycle,t,mode,<joint>.q_des...,<joint>.q...` (`exoteach record`,
    /// `exoteach sim`).
    pub tracking: PathBuf,
    /// Folder for `<name>-joints.svg` and `<name>-hand.svg` (default: the log's folder).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The daemon's configuration: its robot draws the hand's path.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The robot (URDF) for the hand's path; overrides the configuration's.
    #[arg(long)]
    pub urdf: Option<PathBuf>,
    /// Plot only the cycles in this mode (for example `play`); default: every cycle.
    #[arg(long)]
    pub mode: Option<String>,
}

/// A tracking log's joints and, per selected row, time, desired and measured positions.
#[derive(Debug, Clone, PartialEq)]
pub struct Log {
    /// Joint names, in column order.
    pub joints: Vec<String>,
    /// Desired positions over time (from the first selected row's time).
    pub desired: Track,
    /// Measured positions over time.
    pub measured: Track,
}

fn err(path: &Path, line: usize, rule: impl std::fmt::Display) -> CliError {
    CliError {
        message: format!("{}: line {line}: {rule}", path.display()),
    }
}

/// Reads a tracking log; `mode` keeps only the rows of that mode. Columns are found by name.
pub fn read_log(path: &Path, text: &str, mode: Option<&str>) -> Result<Log, CliError> {
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
    let (_, header) = lines
        .next()
        .ok_or_else(|| err(path, 1, "the file is empty"))?;
    let columns: Vec<&str> = header.split(',').map(str::trim).collect();
    let find = |name: &str| columns.iter().position(|c| *c == name);
    let t_col = find("t").ok_or_else(|| err(path, 1, "no `t` column"))?;
    let mode_col = find("mode");
    if mode.is_some() && mode_col.is_none() {
        return Err(err(path, 1, "--mode needs a `mode` column"));
    }
    let joints: Vec<String> = columns
        .iter()
        .filter_map(|c| c.strip_suffix(".q_des"))
        .map(str::to_owned)
        .collect();
    if joints.is_empty() {
        return Err(err(path, 1, "no `<joint>.q_des` column"));
    }
    let mut desired_cols = Vec::new();
    let mut measured_cols = Vec::new();
    for joint in &joints {
        desired_cols.push(find(&format!("{joint}.q_des")).unwrap_or(0));
        measured_cols.push(find(&format!("{joint}.q")).ok_or_else(|| {
            err(
                path,
                1,
                format!("`{joint}.q_des` has no `{joint}.q` column"),
            )
        })?);
    }
    let mut desired = Track::default();
    let mut measured = Track::default();
    let mut t0 = None;
    for (number, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != columns.len() {
            return Err(err(
                path,
                number,
                format!("{} fields, the header has {}", fields.len(), columns.len()),
            ));
        }
        if let (Some(want), Some(col)) = (mode, mode_col)
            && fields[col] != want
        {
            continue;
        }
        let number_at = |col: usize| -> Result<f64, CliError> {
            let v: f64 = fields[col].parse().map_err(|_| {
                err(
                    path,
                    number,
                    format!(
                        "column `{}`: {:?} is not a number",
                        columns[col], fields[col]
                    ),
                )
            })?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(err(
                    path,
                    number,
                    format!("column `{}`: not finite", columns[col]),
                ))
            }
        };
        let t = number_at(t_col)?;
        let start = *t0.get_or_insert(t);
        // Equal times are fine (a realtime cycle may reuse the plant's last state); time going
        // back means the plant restarted.
        if let Some(&last) = desired.t.last()
            && t - start < last
        {
            return Err(err(
                path,
                number,
                format!(
                    "time goes back from {} to {t} s (the plant restarted?): split the file there",
                    last + start
                ),
            ));
        }
        desired.t.push(t - start);
        measured.t.push(t - start);
        desired.q.push(
            desired_cols
                .iter()
                .map(|&c| number_at(c))
                .collect::<Result<_, _>>()?,
        );
        measured.q.push(
            measured_cols
                .iter()
                .map(|&c| number_at(c))
                .collect::<Result<_, _>>()?,
        );
    }
    if desired.t.is_empty() {
        let what = mode.map_or(String::new(), |m| format!(" in mode {m}"));
        return Err(err(path, 2, format!("no rows{what}")));
    }
    Ok(Log {
        joints,
        desired,
        measured,
    })
}

/// The robot for the hand's path, if one is given.
fn robot(args: &Args) -> Result<Option<PathBuf>, CliError> {
    if let Some(urdf) = &args.urdf {
        return Ok(Some(urdf.clone()));
    }
    match &args.config {
        Some(path) => Ok(Some(DaemonConfig::load(path, &Overrides::default())?.robot)),
        None => Ok(None),
    }
}

/// Runs `exoteach plot`.
pub fn run(args: Args) -> CliResult {
    let text = std::fs::read_to_string(&args.tracking).map_err(|e| CliError {
        message: format!("{}: {e}", args.tracking.display()),
    })?;
    let log = read_log(&args.tracking, &text, args.mode.as_deref())?;
    let stem = args
        .tracking
        .file_stem()
        .map_or("tracking".into(), |s| s.to_string_lossy().into_owned());
    let out = match &args.out {
        Some(dir) => dir.clone(),
        None => args
            .tracking
            .parent()
            .map_or_else(|| PathBuf::from("."), Path::to_path_buf),
    };
    std::fs::create_dir_all(&out).map_err(|e| CliError {
        message: format!("{}: {e}", out.display()),
    })?;
    let title = args.tracking.display().to_string();
    let plot = PlotData {
        title: &title,
        joints: &log.joints,
        demos: &[],
        generated: &log.desired,
        tracked: &log.measured,
    };
    let joints_svg = out.join(format!("{stem}-joints.svg"));
    write_atomically(&joints_svg, joints_figure(&plot).to_svg().as_bytes())?;
    outln!("{}", joints_svg.display());

    let Some(urdf) = robot(&args)? else {
        return Ok(());
    };
    let model = sim_plant::urdf::from_file(&urdf)?;
    if model.joint_names() != log.joints.as_slice() {
        return Err(CliError {
            message: format!(
                "{}: the log's joints {:?} are not the robot's {:?} ({})",
                args.tracking.display(),
                log.joints,
                model.joint_names(),
                urdf.display()
            ),
        });
    }
    let mut data = Data::new(&model);
    let mut tip = |q: &[f64]| {
        let p = tip_position(&model, &mut data, q);
        [p.x, p.y, p.z]
    };
    // A robot whose hand never leaves the x-z plane gets that view only.
    let ys: Vec<f64> = log.measured.q.iter().map(|q| tip(q)[1]).collect();
    let planar = ys.iter().all(|y| (y - ys[0]).abs() < 1e-9);
    let views: &[(&str, usize, usize)] = if planar {
        &[("the arm's plane (x-z)", 0, 2)]
    } else {
        &[("side view (x-z)", 0, 2), ("top view (x-y)", 0, 1)]
    };
    let hand_svg = out.join(format!("{stem}-hand.svg"));
    write_atomically(
        &hand_svg,
        hand_figure(&plot, views, &mut tip).to_svg().as_bytes(),
    )?;
    outln!("{}", hand_svg.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const LOG: &str = "cycle,t,mode,a.q_des,b.q_des,a.q,b.q,a.tau,b.tau\n\
                       0,1.000,idle,0,0,0.5,0.5,0,0\n\
                       1,1.001,play,0.1,0.2,0.11,0.19,1,2\n\
                       2,1.002,play,0.2,0.4,0.21,0.39,1,2\n";

    #[test]
    fn columns_are_found_by_name_and_time_starts_at_zero() {
        let log = read_log(Path::new("x.csv"), LOG, Some("play")).unwrap();
        assert_eq!(log.joints, vec!["a", "b"]);
        assert_eq!(log.desired.q, vec![vec![0.1, 0.2], vec![0.2, 0.4]]);
        assert_eq!(log.measured.q, vec![vec![0.11, 0.19], vec![0.21, 0.39]]);
        assert_eq!(log.desired.t[0], 0.0);
        assert!((log.desired.t[1] - 0.001).abs() < 1e-12);
        let all = read_log(Path::new("x.csv"), LOG, None).unwrap();
        assert_eq!(all.desired.t.len(), 3);
        // A realtime cycle that reused the plant's state repeats its time.
        let repeated = "t,a.q_des,a.q\n0,1,1\n0.001,1,1\n0.001,1.5,1\n0.002,1,1\n";
        let log = read_log(Path::new("x.csv"), repeated, None).unwrap();
        assert_eq!(log.desired.t, vec![0.0, 0.001, 0.001, 0.002]);
    }

    #[test]
    fn bad_logs_name_the_line_and_rule() {
        let check = |text: &str, mode: Option<&str>, wanted: &str| {
            let e = read_log(Path::new("x.csv"), text, mode).unwrap_err();
            assert!(e.message.contains(wanted), "{}", e.message);
        };
        check("", None, "line 1: the file is empty");
        check("cycle,mode\n", None, "no `t` column");
        check("t,a.q\n0,1\n", None, "no `<joint>.q_des`");
        check("t,a.q_des\n0,1\n", None, "no `a.q` column");
        check("t,a.q_des,a.q\n0,1\n", None, "line 2: 2 fields");
        check("t,a.q_des,a.q\n0,x,1\n", None, "line 2: column `a.q_des`");
        check(
            "t,a.q_des,a.q\n0,1,1\n0.5,1,1\n0.25,1,1\n",
            None,
            "line 4: time goes back from 0.5 to 0.25 s",
        );
        check("t,a.q_des,a.q\n0,1,inf\n", None, "not finite");
        check(LOG, Some("hold"), "no rows in mode hold");
        check(
            "t,a.q_des,a.q\n0,1,1\n",
            Some("play"),
            "needs a `mode` column",
        );
    }
}

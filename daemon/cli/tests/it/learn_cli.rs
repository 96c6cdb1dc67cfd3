//! `exoteach train | generate | inspect` end to end, through the binary.

use std::path::{Path as FsPath, PathBuf};
use std::process::{Command, Output};

use exoteach_test_support::learn::*;

struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> TempDir {
        let dir =
            std::env::temp_dir().join(format!("exoteach-learn-cli-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }
    fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
    fn files(&self) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(&self.0)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn exoteach(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_exoteach"))
        .args(args)
        .output()
        .unwrap()
}

/// `exoteach train DEMOS... --out OUT EXTRA...`.
fn train(demos: &[impl AsRef<str>], out: &str, extra: &[&str]) -> Output {
    let mut args = vec!["train"];
    args.extend(demos.iter().map(AsRef::as_ref));
    args.extend(["--out", out]);
    args.extend(extra);
    exoteach(&args)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn write_demos(dir: &TempDir) -> Vec<String> {
    (0..3)
        .map(|r| {
            let timing = Timing {
                motion: 1.2 + 0.3 * r as f64,
                rest: (0.2, 0.1 * r as f64),
                warp: 0.3 * r as f64 - 0.3,
                pause: None,
            };
            let d = demo(Path::Circle, timing, 500.0, 1e-4, r as u64, "x");
            let p = dir.path(&format!("demo{r}.csv"));
            std::fs::write(&p, d.to_csv()).unwrap();
            p.display().to_string()
        })
        .collect()
}

fn s(p: &FsPath) -> String {
    p.display().to_string()
}

#[test]
fn train_generate_inspect() {
    let dir = TempDir::new("ok");
    let demos = write_demos(&dir);
    let model = s(&dir.path("model.toml"));
    let o = train(&demos, &model, &[]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    for joint in ["shoulder", "elbow"] {
        assert!(
            err.contains(&format!("joint {joint}: codebook of ")),
            "{err}"
        );
        assert!(
            err.contains(&format!("joint {joint}: regions per demonstration [")),
            "{err}"
        );
        assert!(
            err.contains(&format!("joint {joint}: "))
                && err.contains("Baum-Welch iterations, log-likelihood"),
            "{err}"
        );
    }

    let o = exoteach(&["inspect", &model]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success()
            && out.contains("joints: shoulder, elbow")
            && out.contains("demonstrations: 3"),
        "{out}"
    );

    let traj = s(&dir.path("traj.csv"));
    let o = exoteach(&[
        "generate",
        &model,
        "--out",
        &traj,
        "--rate",
        "2000",
        "--duration",
        "2.0",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&traj).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("t,shoulder,elbow,shoulder.vel,elbow.vel,shoulder.acc,elbow.acc")
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|f| f.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 4001);
    assert_eq!(rows[4000][0], 2.0);
    // The angles are the integrals of the velocities (trapezoids over 0.5 ms; the curve is C1,
    // its acceleration piecewise linear with jumps at the knots, checked in learn::interp).
    let h = 0.0005;
    let mut peak_acc: f64 = 0.0;
    for k in 0..4000 {
        for i in 0..2 {
            let dq = rows[k + 1][1 + i] - rows[k][1 + i];
            let trapezoid = 0.5 * h * (rows[k][3 + i] + rows[k + 1][3 + i]);
            assert!(
                (dq - trapezoid).abs() < 1e-6,
                "row {k} joint {i}: {dq} vs {trapezoid}"
            );
            peak_acc = peak_acc.max(rows[k][5 + i].abs());
        }
    }
    println!("peak acceleration {peak_acc} rad/s^2");
    // At rest at both ends.
    assert!(rows[0][3].abs() < 1e-12 && rows[4000][4].abs() < 1e-12);

    // Without --rate and --duration: the demonstrations' rate (500 Hz) over the skill's duration,
    // so that the trajectory compares sample for sample with them.
    let skill_text = std::fs::read_to_string(&model).unwrap();
    let duration: f64 = skill_text
        .lines()
        .find_map(|l| l.strip_prefix("duration = "))
        .unwrap()
        .parse()
        .unwrap();
    let o = exoteach(&["generate", &model, "--out", &traj]);
    assert!(o.status.success(), "{}", stderr(&o));
    let t: Vec<f64> = std::fs::read_to_string(&traj)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    // Every 2 ms from 0, and the duration last (at most 2 ms after the one before).
    assert_eq!(t[0], 0.0);
    assert_eq!(t[t.len() - 1], duration);
    let steps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    for (k, dt) in steps[..steps.len() - 1].iter().enumerate() {
        assert!((dt - 0.002).abs() < 1e-9, "step {k}: {dt}");
    }
    let last = steps[steps.len() - 1];
    assert!(last > 0.0 && last < 0.002 + 1e-9, "last step {last}");
    let o = exoteach(&["inspect", &model]);
    assert!(String::from_utf8_lossy(&o.stdout).contains(" s, 500 Hz)"));
    // A skill that records no demonstration has no rate of its own: --rate is needed.
    let bare = dir.path("bare.toml");
    let mut text = String::new();
    let mut in_demos = false;
    for line in skill_text.lines() {
        if line.starts_with('[') {
            in_demos = line == "[[demos]]";
        }
        if !in_demos {
            text.push_str(line);
            text.push('\n');
        }
        if line.starts_with("interpolation = ") {
            text.push_str("demos = []\n");
        }
    }
    std::fs::write(&bare, text).unwrap();
    let o = exoteach(&["generate", &s(&bare), "--out", &traj]);
    assert!(
        stderr(&o).contains(
            "bare.toml: records no demonstration with a sample rate (demos): give --rate"
        ),
        "{}",
        stderr(&o)
    );
    let o = exoteach(&["generate", &s(&bare), "--out", &traj, "--rate", "100"]);
    assert!(o.status.success(), "{}", stderr(&o));

    // A [learn] table from a daemon configuration, other tables ignored; --codebook wins.
    let config = dir.path("exoteachd.toml");
    std::fs::write(&config, "[control]\nrate_hz = 1000\n[learn]\ninterpolation = \"clamped_spline\"\ncodebook_size = 9\n").unwrap();
    let model2 = s(&dir.path("model2.toml"));
    let o = train(
        &demos,
        &model2,
        &["--config", config.to_str().unwrap(), "--codebook", "7"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&model2).unwrap();
    assert!(text.contains("interpolation = \"clamped_spline\""));
    assert!(
        stderr(&o).contains("joint shoulder: codebook of 7,"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn train_writes_nothing_on_failure() {
    let dir = TempDir::new("bad");
    let demos = write_demos(&dir);
    let model = dir.path("model.toml");
    std::fs::write(&model, "precious").unwrap();
    // Line 7 of the third demonstration gets a NaN.
    let bad = &demos[2];
    let text = std::fs::read_to_string(bad).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    lines[6] = format!("{},NaN,0.5", lines[6].split(',').next().unwrap());
    std::fs::write(bad, lines.join("\n") + "\n").unwrap();
    let before = dir.files();
    let o = train(&demos, &s(&model), &[]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains(&format!(
            "{bad}: line 7: column `shoulder`: value NaN is not finite"
        )),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&model).unwrap(), "precious");
    assert_eq!(dir.files(), before);

    // Fewer than two demonstrations; a new output is not created.
    let fresh = s(&dir.path("fresh.toml"));
    let o = train(&demos[..1], &fresh, &[]);
    assert!(
        !o.status.success() && stderr(&o).contains("at least 2"),
        "{}",
        stderr(&o)
    );
    assert!(!dir.path("fresh.toml").exists());

    // An unknown key in [learn] names the file and the key.
    let config = dir.path("c.toml");
    std::fs::write(&config, "[learn]\nhysterisis = 0.3\n").unwrap();
    let o = train(&demos[..2], &fresh, &["--config", config.to_str().unwrap()]);
    let err = stderr(&o);
    assert!(
        !o.status.success() && err.contains("c.toml") && err.contains("hysterisis"),
        "{err}"
    );
    // --codebook 0 and a missing file.
    let o = train(&demos[..2], &fresh, &["--codebook", "0"]);
    assert!(!o.status.success() && stderr(&o).contains("--codebook 0"));
    let o = train(&[demos[0].as_str(), "missing.csv"], &fresh, &[]);
    assert!(
        !o.status.success() && stderr(&o).contains("missing.csv: cannot read"),
        "{}",
        stderr(&o)
    );
    assert!(!dir.path("fresh.toml").exists());
    assert_eq!(dir.files(), {
        let mut f = before.clone();
        f.push("c.toml".into());
        f.sort();
        f
    });
}

#[test]
fn generate_refuses_bad_arguments_and_files() {
    let dir = TempDir::new("gen");
    let model = dir.path("m.toml");
    std::fs::write(&model, "format_version = 7\n").unwrap();
    let out = s(&dir.path("t.csv"));
    // An unsupported skill file, and arguments out of range.
    for (extra, rule) in [
        (&[][..], "format_version = 7: unsupported"),
        (&["--rate", "0"][..], "--rate 0: must be finite and > 0"),
        (
            &["--duration", "-2"][..],
            "--duration -2: must be finite and > 0",
        ),
    ] {
        let mut args = vec!["generate", model.to_str().unwrap(), "--out", &out];
        args.extend(extra);
        let o = exoteach(&args);
        assert!(
            !o.status.success() && stderr(&o).contains(rule),
            "{extra:?}: {}",
            stderr(&o)
        );
    }
    // A valid skill, but an absurd number of samples.
    let demos = write_demos(&dir);
    let good = s(&dir.path("good.toml"));
    let o = train(&demos[..2], &good, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = exoteach(&[
        "generate",
        &good,
        "--out",
        &out,
        "--rate",
        "1e9",
        "--duration",
        "1000",
    ]);
    assert!(
        stderr(&o).contains("more than the 100000000 this command writes"),
        "{}",
        stderr(&o)
    );
    assert!(!dir.path("t.csv").exists());
}

fn robot(name: &str) -> String {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../config/robots")
        .join(name);
    p.display().to_string()
}

#[test]
fn robot_limits_checked_and_kept() {
    let dir = TempDir::new("robot");
    let demos = write_demos(&dir);
    let model = s(&dir.path("m.toml"));
    let planar2 = robot("planar2.urdf");
    let o = train(&demos[..2], &model, &["--robot", &planar2]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&model).unwrap();
    // config/robots/planar2.urdf: shoulder [-3, 3], elbow [-2.8, 2.8].
    assert!(
        text.contains("lower = -3.0\nupper = 3.0") && text.contains("lower = -2.8\nupper = 2.8"),
        "{}",
        &text[..2000.min(text.len())]
    );

    // An elbow angle beyond 2.8 rad on line 9 of a demonstration.
    let bad = &demos[2];
    let mut lines: Vec<String> = std::fs::read_to_string(bad)
        .unwrap()
        .lines()
        .map(str::to_string)
        .collect();
    let fields: Vec<String> = lines[8].split(',').map(str::to_string).collect();
    lines[8] = format!("{},{},2.9", fields[0], fields[1]);
    std::fs::write(bad, lines.join("\n") + "\n").unwrap();
    let fresh = s(&dir.path("fresh.toml"));
    let o = train(&[&demos[0], bad], &fresh, &["--robot", &planar2]);
    let err = stderr(&o);
    assert!(!o.status.success());
    assert!(
        err.contains(&format!(
            "{bad}: line 9: joint `elbow` = 2.9 rad is outside the robot's limits [-2.8, 2.8]"
        )),
        "{err}"
    );
    assert!(!dir.path("fresh.toml").exists());

    // A robot without the demonstrations' joints, and a file that is not a robot.
    let o = train(&demos[..2], &fresh, &["--robot", &robot("exo4.urdf")]);
    assert!(
        stderr(&o).contains("joint `shoulder` of the demonstrations is not a joint of the robot"),
        "{}",
        stderr(&o)
    );
    let o = train(&demos[..2], &fresh, &["--robot", &demos[0]]);
    assert!(
        !o.status.success() && stderr(&o).contains("--robot: "),
        "{}",
        stderr(&o)
    );
    assert!(!dir.path("fresh.toml").exists());
}

/// A minimum-jerk move from 0 to 1 over [0, 1], clamped outside.
fn min_jerk(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)
}

#[test]
fn a_continuous_joint_turned_past_a_full_turn_is_learned_and_generated_on_its_unwrapped_angle() {
    let dir = TempDir::new("continuous");
    // planar2 with a continuous elbow: its <limit> keeps velocity and effort, no position range.
    let urdf = std::fs::read_to_string(robot("planar2.urdf"))
        .unwrap()
        .replace(
            r#"<joint name="elbow" type="revolute">"#,
            r#"<joint name="elbow" type="continuous">"#,
        );
    assert!(urdf.contains("continuous"));
    let robot_path = s(&dir.path("spin.urdf"));
    std::fs::write(&robot_path, urdf).unwrap();
    // Three demonstrations at 500 Hz: the elbow turns 8 rad (1.27 turns, past 2 pi), the shoulder
    // lifts and returns; each with its own pace and rests, and a small deterministic ripple.
    let turn = 8.0;
    let demos: Vec<String> = (0..3)
        .map(|r| {
            let (rest, motion) = (0.3 + 0.1 * r as f64, 2.0 + 0.3 * r as f64);
            let samples = ((2.0 * rest + motion) * 500.0) as usize;
            let mut csv = String::from("t,shoulder,elbow\n");
            for k in 0..=samples {
                let t = k as f64 / 500.0;
                let x = (t - rest) / motion;
                let ripple = 1e-4 * (977.0 * t + r as f64).sin();
                let shoulder = 0.2 + 0.3 * (std::f64::consts::PI * x.clamp(0.0, 1.0)).sin();
                let elbow = turn * min_jerk(x) + ripple;
                csv.push_str(&format!("{t},{shoulder},{elbow}\n"));
            }
            let p = dir.path(&format!("spin{r}.csv"));
            std::fs::write(&p, csv).unwrap();
            s(&p)
        })
        .collect();
    let model = s(&dir.path("spin.toml"));
    let o = train(&demos, &model, &["--robot", &robot_path]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The shoulder keeps its range in the skill; the continuous elbow has none to clamp to.
    let text = std::fs::read_to_string(&model).unwrap();
    assert!(
        text.contains("lower = -3.0\nupper = 3.0"),
        "{}",
        &text[..1500]
    );
    assert_eq!(text.matches("lower = ").count(), 1);

    let traj = s(&dir.path("spin_traj.csv"));
    let o = exoteach(&["generate", &model, "--out", &traj, "--rate", "1000"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows: Vec<Vec<f64>> = std::fs::read_to_string(&traj)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|f| f.parse().unwrap()).collect())
        .collect();
    let elbow: Vec<f64> = rows.iter().map(|r| r[2]).collect();
    let (first, last) = (elbow[0], elbow[elbow.len() - 1]);
    // From the start to the end of the turn, unwrapped: 8 rad, not 8 - 2 pi.
    assert!(first.abs() < 0.05, "starts at {first}");
    assert!((last - turn).abs() < 0.05, "ends at {last}");
    // No jump: the largest step between samples is what the fastest demonstration's peak speed
    // (1.875 x 8 rad / 2 s) allows over 1 ms, with room for the learned timing, far below 2 pi.
    let peak_step = 1.875 * turn / 2.0 * 1e-3;
    let largest = elbow
        .windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .fold(0.0, f64::max);
    assert!(largest < 2.0 * peak_step, "a step of {largest} rad");
    // And it turns one way: never back by more than the ripple.
    assert!(elbow.windows(2).all(|w| w[1] - w[0] > -1e-3));
}

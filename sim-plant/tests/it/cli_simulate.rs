//! `exoteach-plant simulate` end to end: the golden Pinocchio run through the files, and bad input.

use std::path::Path;
use std::process::{Command, Output};

use crate::common::{TempDir, data_path, golden_torque};
use serde_json::Value;

fn temp_dir(name: &str) -> TempDir {
    TempDir::new(&format!("exoteach-sim-{name}"))
}

/// Runs `exoteach-plant simulate --urdf URDF --torques TAU --out OUT EXTRA...`.
fn simulate(urdf: &Path, tau: &Path, out: &Path, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_exoteach-plant"))
        .arg("simulate")
        .arg("--urdf")
        .arg(urdf)
        .arg("--torques")
        .arg(tau)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .expect("run binary")
}

fn parse_states(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|x| x.parse::<f64>().unwrap()).collect())
        .collect();
    (header, rows)
}

#[test]
fn golden_simulation_through_the_cli() {
    for file in ["dynamics_pinocchio.json", "general5_pinocchio.json"] {
        let golden: Value =
            serde_json::from_str(&std::fs::read_to_string(data_path(file)).unwrap()).unwrap();
        for entry in golden["robots"].as_array().unwrap() {
            let urdf = entry["urdf"].as_str().unwrap();
            let joints: Vec<&str> = entry["joints"]
                .as_array()
                .unwrap()
                .iter()
                .map(|j| j.as_str().unwrap())
                .collect();
            let dir = temp_dir(urdf);
            let mut tau = format!("t,{}\n", joints.join(","));
            for step in 0..=2000 {
                let t = step as f64 * 1e-3;
                tau.push_str(&format!("{t:?}"));
                for k in 0..joints.len() {
                    tau.push_str(&format!(",{:?}", golden_torque(k, t)));
                }
                tau.push('\n');
            }
            let tau_path = dir.join("tau.csv");
            std::fs::write(&tau_path, tau).unwrap();
            let out = dir.join("states.csv");
            let urdf_path = data_path(urdf);
            let o = simulate(
                &urdf_path,
                &tau_path,
                &out,
                &["--friction", "viscous", "--no-limits"],
            );
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            let (header, rows) = parse_states(&out);
            let mut expected_header = vec!["t".to_string()];
            expected_header.extend(joints.iter().map(|j| j.to_string()));
            expected_header.extend(joints.iter().map(|j| format!("{j}.vel")));
            assert_eq!(header, expected_header);
            assert_eq!(rows.len(), 2001, "initial state plus one row per step");
            let n = joints.len();
            let mut worst: f64 = 0.0;
            for s in entry["simulation"]["states"].as_array().unwrap() {
                let t = s["t"].as_f64().unwrap();
                let row = &rows[(t / 1e-3).round() as usize];
                assert!((row[0] - t).abs() < 1e-12);
                for (k, q) in s["q"].as_array().unwrap().iter().enumerate() {
                    worst = worst.max((row[1 + k] - q.as_f64().unwrap()).abs());
                }
                for (k, dq) in s["dq"].as_array().unwrap().iter().enumerate() {
                    assert!((row[1 + n + k] - dq.as_f64().unwrap()).abs() < 1e-6);
                }
            }
            assert!(
                worst < 1e-7,
                "{urdf}: worst position error {worst:e} rad through the CLI"
            );
        }
    }
}

/// Runs simulate on planar2 with a torque file; returns (success, stderr) and whether out exists.
fn run_with_tau(name: &str, tau: &str, extra: &[&str]) -> (bool, String, bool) {
    let dir = temp_dir(name);
    let tau_path = dir.join("tau.csv");
    std::fs::write(&tau_path, tau).unwrap();
    let out = dir.join("states.csv");
    let urdf = data_path("planar2.urdf");
    let o = simulate(&urdf, &tau_path, &out, extra);
    let exists = out.exists();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
        exists,
    )
}

#[test]
fn bad_torque_files_name_the_file_line_and_rule() {
    let cases: &[(&str, &str, &[&str])] = &[
        ("", "tau.csv:1: the file is empty", &[]),
        (
            "time,shoulder,elbow\n0,0,0\n",
            "tau.csv:1: the header must start with `t`",
            &[],
        ),
        (
            "t,shoulder,wrist\n0,0,0\n",
            "tau.csv:1: column `wrist` is not a joint of the robot",
            &[],
        ),
        (
            "t,shoulder\n0,0\n",
            "tau.csv:1: joint `elbow` has no column",
            &[],
        ),
        (
            "t,shoulder,shoulder,elbow\n0,0,0,0\n",
            "tau.csv:1: column `shoulder` appears twice",
            &[],
        ),
        (
            "t,shoulder,elbow\n0,0,0\n0.1,1\n",
            "tau.csv:3: expected 3 fields, got 2",
            &[],
        ),
        (
            "t,shoulder,elbow\n0,0,0\n0.1,abc,0\n",
            "tau.csv:3: column `shoulder`: `abc` is not a finite number",
            &[],
        ),
        (
            "t,shoulder,elbow\n0,0,0\n0.1,0,NaN\n",
            "tau.csv:3: column `elbow`: `NaN` is not a finite number",
            &[],
        ),
        (
            "t,shoulder,elbow\n0.5,0,0\n1,0,0\n",
            "tau.csv:2: the first row must be at t = 0",
            &[],
        ),
        (
            "t,shoulder,elbow\n0,0,0\n0.2,0,0\n0.1,0,0\n",
            "tau.csv:4: t must increase strictly",
            &[],
        ),
        ("t,shoulder,elbow\n", "tau.csv:1: no data rows", &[]),
        (
            "t,shoulder,elbow\n0,1,1\n",
            "a single row at t = 0 gives no duration",
            &[],
        ),
        (
            "t,shoulder,elbow\n0,0,0\n0.1,0,0\n",
            "--q0: expected 2 comma-separated angles",
            &["--q0", "1"],
        ),
        (
            "t,shoulder,elbow\n0,0,0\n0.1,0,0\n",
            "--q0: `x` for joint `elbow` is not a finite number",
            &["--q0", "0,x"],
        ),
        (
            "t,shoulder,elbow\n0,0,0\n0.1,0,0\n",
            "--dt: must be a positive number",
            &["--dt", "-1"],
        ),
        (
            "t,shoulder,elbow\n0,0,0\n0.1,0,0\n",
            "is 100000000000 steps, more than the 10000000 this command writes",
            &["--dt", "1e-12"],
        ),
        (
            "t,shoulder,elbow\n0,0,0\n0.1,0,0\n",
            "more than the 10000000 this command writes",
            &["--duration", "1e15"],
        ),
        (
            "t,shoulder,elbow\n0,0,0\n1e12,0,0\n",
            "the duration comes from the last row of",
            &[],
        ),
    ];
    for (k, (tau, message, extra)) in cases.iter().enumerate() {
        let (ok, stderr, exists) = run_with_tau(&format!("bad{k}"), tau, extra);
        assert!(!ok, "case {k} should fail");
        assert!(
            stderr.contains(message),
            "case {k}: expected `{message}` in `{stderr}`"
        );
        assert!(!exists, "case {k}: no output on error");
    }
}

#[test]
fn torque_rows_are_held_and_q0_and_duration_apply() {
    // One row of zero torque for 0.1 s then hold a torque; with --duration past the last row.
    let dir = temp_dir("held");
    let tau_path = dir.join("tau.csv");
    std::fs::write(&tau_path, "t,elbow,shoulder\n0,0,0\n0.05,2.5,-1\n").unwrap();
    let out = dir.join("states.csv");
    let urdf = data_path("planar2.urdf");
    let o = simulate(
        &urdf,
        &tau_path,
        &out,
        &[
            "--q0",
            "0.1,-0.2",
            "--duration",
            "0.1",
            "--dt",
            "0.002",
            "--integrator",
            "semi-implicit",
            "--friction",
            "none",
            "--no-limits",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (_, rows) = parse_states(&out);
    assert_eq!(rows.len(), 51);
    assert_eq!(&rows[0][1..], &[0.1, -0.2, 0.0, 0.0]);
    // The same run through the library, with the column order mapped to the URDF order.
    use sim_plant::friction::FrictionMode;
    use sim_plant::integrator::Integrator;
    use sim_plant::simulator::{SimOptions, Simulator, State};
    let model = crate::common::robot("planar2.urdf");
    let options = SimOptions {
        dt: 0.002,
        integrator: Integrator::SemiImplicitEuler,
        friction: FrictionMode::None,
        limits: false,
    };
    let mut sim = Simulator::new(model, options).unwrap();
    let mut state = State::at_rest(vec![0.1, -0.2]);
    for k in 0..50 {
        let tau = if k < 25 { [0.0, 0.0] } else { [-1.0, 2.5] };
        sim.step(&mut state, &tau).unwrap();
    }
    assert_eq!(&rows[50][1..3], &state.q[..]);
    assert_eq!(&rows[50][3..5], &state.dq[..]);
}

#[test]
fn bad_urdf_is_reported_by_the_cli() {
    let dir = temp_dir("badurdf");
    let urdf = dir.join("robot.urdf");
    std::fs::write(&urdf, "<robot name=\"r\">\n<link name=\"a\"/>\n<link name=\"b\"/>\n<joint name=\"j\" type=\"floating\">\n<parent link=\"a\"/><child link=\"b\"/></joint></robot>").unwrap();
    let tau = dir.join("tau.csv");
    std::fs::write(&tau, "t,j\n0,0\n1,0\n").unwrap();
    let out = dir.join("out.csv");
    let o = simulate(&urdf, &tau, &out, &[]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        stderr
            .contains("robot.urdf:4: <joint name=\"j\">: joint type \"floating\" is not supported"),
        "{stderr}"
    );
    assert!(!out.exists());
}

#[test]
fn a_continuous_joint_turns_past_a_full_turn_unwrapped_in_the_states_csv() {
    // A wheel about the vertical (gravity does no work on it), I = 0.01 kg m^2, driven by
    // 0.02 N m: q = t^2 exactly (RK4 integrates the quadratic without error), 9 rad at 3 s.
    let urdf = r#"<robot name="wheel">
  <link name="base"/>
  <link name="wheel">
    <inertial><mass value="1.0"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="spin" type="continuous">
    <parent link="base"/><child link="wheel"/><axis xyz="0 0 1"/>
  </joint>
</robot>"#;
    let dir = temp_dir("continuous");
    let urdf_path = dir.join("wheel.urdf");
    std::fs::write(&urdf_path, urdf).unwrap();
    let mut tau = String::from("t,spin\n");
    for step in 0..=3000 {
        tau.push_str(&format!("{:?},0.02\n", step as f64 * 1e-3));
    }
    let tau_path = dir.join("tau.csv");
    std::fs::write(&tau_path, tau).unwrap();
    let out = dir.join("states.csv");
    let o = simulate(&urdf_path, &tau_path, &out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (header, rows) = parse_states(&out);
    assert_eq!(header, ["t", "spin", "spin.vel"]);
    for row in &rows {
        let t = row[0];
        assert!((row[1] - t * t).abs() < 1e-9, "t = {t}: q = {}", row[1]);
        assert!((row[2] - 2.0 * t).abs() < 1e-9, "t = {t}: dq = {}", row[2]);
    }
    let last = rows.last().unwrap();
    assert!((last[1] - 9.0).abs() < 1e-9 && last[1] > std::f64::consts::TAU);
}

//! `exoteach sim --patient-pace`: the skill played to a simulated patient at the taught pace and
//! with follow, on the real processes in lockstep (each run on its own private instance).

use std::process::Command;

use super::sim_system::{assert_clean, out_dir, sim_seeded, ur5};

const EXE: &str = env!("CARGO_BIN_EXE_exoteach");

/// The patient's log as rows of its columns.
fn patient_rows(out: &std::path::Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(out.join("patient.csv")).expect("patient.csv");
    let mut lines = text.lines();
    let header = lines
        .next()
        .expect("header")
        .split(',')
        .map(String::from)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

#[test]
fn a_patient_at_0_8_gets_both_playbacks_measured_and_two_runs_agree() {
    let (a, b) = (out_dir("patient-a"), out_dir("patient-b"));
    // Seed 1: a skill whose pace_max (1.5x) stays within the velocity limits, so that the daemon
    // accepts --follow for it (seed 3's faster demonstrations are refused).
    let (first, stderr) = sim_seeded(&a, "1", &["--patient-pace", "0.8"]);
    let (second, _) = sim_seeded(&b, "1", &["--patient-pace", "0.8"]);
    assert!(
        stderr.contains("playing to the patient (follow)"),
        "{stderr}"
    );
    let p = &first["patient"];
    assert_eq!(p["pace"], 0.8);
    assert_eq!(p["stop_s"], 0.0);
    let number = |v: &serde_json::Value| v.as_f64().filter(|x| x.is_finite());
    for key in ["interaction_rms_nm", "interaction_max_nm"] {
        let fixed = number(&p["fixed"][key]).unwrap_or_else(|| panic!("fixed.{key}: {p}"));
        assert!(fixed > 0.0, "fixed.{key} = {fixed}");
        assert!(number(&p["follow"][key]).is_some(), "follow.{key}: {p}");
    }
    let error = number(&p["follow"]["phase_error_rms"]).expect("phase_error_rms");
    assert!((0.0..=1.0).contains(&error), "{error}");
    assert_eq!(p["follow"]["advance_during_stop"], 0.0);
    // RMS <= max, and the fixed pace drags a slower patient harder than a hand's tremor does.
    assert!(p["fixed"]["interaction_rms_nm"].as_f64() <= p["fixed"]["interaction_max_nm"].as_f64());
    assert!(
        p["fixed"]["interaction_rms_nm"].as_f64().unwrap() > 0.5,
        "{p}"
    );
    // Deterministic: the same logs, the teacher's and the patient's.
    assert_eq!(first["digest"], second["digest"]);
    assert_eq!(p["digest"], second["patient"]["digest"]);
    for out in [&a, &b] {
        assert_clean(out);
        for file in ["patient.csv", "patient.svg", "tracking.csv", "report.md"] {
            assert!(out.join(file).is_file(), "{file} missing");
        }
        let report = std::fs::read_to_string(out.join("report.md")).unwrap();
        assert!(report.contains("## The patient") && report.contains("patient.svg"));
    }
    // The fixed reference leaves phase 0 within a cycle of the patient's start (the end of the
    // approach), and the follow playback reports its estimate.
    let (header, rows) = patient_rows(&a);
    let column = |name: &str| header.iter().position(|h| h == name).expect(name);
    let (playback, t, truth, phase, estimate) = (
        column("playback"),
        column("t"),
        column("true_phase"),
        column("phase"),
        column("phase_estimate"),
    );
    let fixed: Vec<&Vec<String>> = rows.iter().filter(|r| r[playback] == "fixed").collect();
    let follow: Vec<&Vec<String>> = rows.iter().filter(|r| r[playback] == "follow").collect();
    assert_eq!(fixed[0][t], "0.0");
    let value = |r: &Vec<String>, c: usize| r[c].parse::<f64>().unwrap();
    assert!(value(fixed[0], phase) < 1e-3, "{:?}", fixed[0]);
    assert!(value(fixed[1], phase) > 0.0, "{:?}", fixed[1]);
    assert!(fixed.iter().all(|r| value(r, estimate) == -1.0));
    assert!(follow.iter().any(|r| value(r, estimate) >= 0.0));
    // The window covers the patient's whole motion (it ends at its last cycle or later).
    for rows in [&fixed, &follow] {
        assert!(value(rows[rows.len() - 1], truth) > 0.999);
    }
    for out in [a, b] {
        std::fs::remove_dir_all(out).unwrap();
    }
}

#[test]
fn a_patient_out_of_range_is_refused_naming_the_option_and_nothing_is_run() {
    let out = out_dir("patient-bad");
    let run = |args: &[&str]| {
        let output = Command::new(EXE)
            .arg("sim")
            .args(args)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert!(!output.status.success(), "{args:?} was accepted");
        String::from_utf8_lossy(&output.stderr).into_owned()
    };
    for (args, expected) in [
        (
            &["--patient-pace", "5"][..],
            "--patient-pace 5: must be between 0.25 and 4",
        ),
        (
            &["--patient-pace", "0.1"][..],
            "--patient-pace 0.1: must be between",
        ),
        (&["--patient-pace", "NaN"][..], "--patient-pace NaN"),
        (
            &["--patient-pace", "1", "--patient-stop", "-1"][..],
            "--patient-stop -1: must be",
        ),
        (
            &["--patient-pace", "1", "--patient-assist", "1.5"][..],
            "--patient-assist 1.5: must be",
        ),
        (
            &[
                "--patient-pace",
                "1",
                "--patient-stop",
                "1",
                "--patient-stop-at",
                "1",
            ][..],
            "--patient-stop-at 1: must be",
        ),
        (&["--patient-stop", "1"][..], "--patient-pace"),
    ] {
        let error = run(args);
        assert!(error.contains(expected), "{args:?}: {error}");
        assert!(!out.exists(), "{args:?} created {}", out.display());
    }
}

#[test]
fn a_patient_on_the_published_ur5_gets_both_playbacks_to_the_end() {
    let robots = out_dir("patient-ur5-robot");
    let urdf = ur5(&robots, str::to_string);
    let out = out_dir("patient-ur5");
    let args = ["--urdf", urdf.to_str().unwrap(), "--patient-pace", "0.8"];
    let (summary, stderr) = sim_seeded(&out, "1", &args);
    assert_eq!(summary["robot"], "ur5");
    assert_eq!(summary["overruns"], 0);
    assert!(
        stderr.contains("playing to the patient (follow)"),
        "{stderr}"
    );
    let p = &summary["patient"];
    let number = |v: &serde_json::Value| v.as_f64().filter(|x| x.is_finite());
    let rms = |playback: &str| {
        number(&p[playback]["interaction_rms_nm"]).unwrap_or_else(|| panic!("{playback}: {p}"))
    };
    // Following drags a slower patient less than the fixed pace does, on six joints too.
    assert!(rms("follow") < rms("fixed"), "{p}");
    let error = number(&p["follow"]["phase_error_rms"]).expect("phase_error_rms");
    assert!((0.0..=1.0).contains(&error), "{error}");
    // Neither playback had to be stopped by the patient: both ran to their end.
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("## The patient"), "{report}");
    assert!(!report.contains("the patient stopped it"), "{report}");
    assert_clean(&out);
    std::fs::remove_dir_all(&out).unwrap();
    std::fs::remove_dir_all(&robots).unwrap();
}

//! `exoteach hmm fit|score` run as a process on a golden case and on bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use exoteach_learn::hmm::Hmm;

const EXE: &str = env!("CARGO_BIN_EXE_exoteach");

/// A fresh folder for one test (removed at the end of the test).
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> TempDir {
        let dir =
            std::env::temp_dir().join(format!("exoteach-hmm-cli-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("temp dir");
        TempDir(dir)
    }

    fn write(&self, name: &str, text: &str) -> PathBuf {
        let path = self.0.join(name);
        std::fs::write(&path, text).expect("write input");
        path
    }

    fn entries(&self) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(&self.0)
            .expect("list")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn run(args: &[&str]) -> Output {
    Command::new(EXE)
        .args(args)
        .output()
        .expect("the binary runs")
}

/// Runs `exoteach hmm fit --model INIT --sequences SEQS --iterations K --out OUT`.
fn fit(init: &Path, seqs: &Path, iterations: &str, out: &Path) -> Output {
    fit_on(init, seqs, iterations, "1", out)
}

/// [`fit`] with `--threads THREADS`.
fn fit_on(init: &Path, seqs: &Path, iterations: &str, threads: &str, out: &Path) -> Output {
    run(&[
        "hmm",
        "fit",
        "--model",
        s(init),
        "--sequences",
        s(seqs),
        "--iterations",
        iterations,
        "--threads",
        threads,
        "--out",
        s(out),
    ])
}

fn last_log_likelihood(output: &Output) -> f64 {
    let stdout = String::from_utf8_lossy(&output.stdout);
    let last = stdout.lines().last().expect("some output");
    let value = last
        .strip_prefix("log_likelihood ")
        .unwrap_or_else(|| panic!("last line is `log_likelihood <total>`, got {last:?}"));
    value.parse().expect("a number")
}

/// The golden "left-right-keypoints" case: (init JSON, sequences JSON, iterations, fitted, total after).
fn golden_case() -> (String, String, usize, Hmm, f64) {
    let text = include_str!("../../../learn/tests/data/hmm_categorical.json");
    let golden: serde_json::Value = serde_json::from_str(text).expect("golden parses");
    let case = golden["cases"]
        .as_array()
        .and_then(|cases| cases.iter().find(|c| c["name"] == "left-right-keypoints"))
        .expect("case present");
    let bw = &case["baum_welch"];
    (
        case["init"].to_string(),
        case["sequences"].to_string(),
        bw["iterations"].as_u64().expect("iterations") as usize,
        serde_json::from_value(bw["fitted"].clone()).expect("fitted model"),
        bw["total_log_likelihood_after"].as_f64().expect("total"),
    )
}

fn s(path: &Path) -> &str {
    path.to_str().expect("utf-8 temp path")
}

#[test]
fn fit_agrees_with_the_golden_fitted_model_and_score_with_its_likelihood() {
    let dir = TempDir::new("fit");
    let (init, seqs, iterations, want, total_after) = golden_case();
    let init = dir.write("init.json", &init);
    let seqs = dir.write("seqs.json", &seqs);
    let out = dir.0.join("fit.json");
    let k = iterations.to_string();
    let output = fit(&init, &seqs, &k, &out);
    assert!(
        output.status.success(),
        "fit failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let got = last_log_likelihood(&output);
    assert!(
        (got - total_after).abs() <= 1e-9 * total_after.abs(),
        "{got} vs {total_after}"
    );
    let fitted: Hmm =
        serde_json::from_str(&std::fs::read_to_string(&out).expect("fit.json written"))
            .expect("fit.json is a valid model");
    for i in 0..want.n_states() {
        assert!((fitted.pi()[i] - want.pi()[i]).abs() <= 1e-8);
        for j in 0..want.n_states() {
            assert!((fitted.a(i, j) - want.a(i, j)).abs() <= 1e-8, "a[{i}][{j}]");
        }
        for v in 0..want.n_symbols() {
            assert!((fitted.b(i, v) - want.b(i, v)).abs() <= 1e-8, "b[{i}][{v}]");
        }
    }
    // No temporary file left next to the output.
    assert_eq!(dir.entries(), ["fit.json", "init.json", "seqs.json"]);

    let output = run(&["hmm", "score", "--model", s(&out), "--sequences", s(&seqs)]);
    assert!(output.status.success());
    let got = last_log_likelihood(&output);
    assert!(
        (got - total_after).abs() <= 1e-9 * total_after.abs(),
        "{got} vs {total_after}"
    );
}

#[test]
fn fit_on_several_threads_agrees_with_the_golden_model_and_repeats_itself() {
    let dir = TempDir::new("threads");
    let (init, seqs, iterations, want, total_after) = golden_case();
    let init = dir.write("init.json", &init);
    let seqs = dir.write("seqs.json", &seqs);
    let k = iterations.to_string();
    // Five sequences on three threads: two workers get two, one gets one.
    let outputs: Vec<(String, f64)> = ["a.json", "b.json"]
        .iter()
        .map(|name| {
            let out = dir.0.join(name);
            let output = fit_on(&init, &seqs, &k, "3", &out);
            assert!(
                output.status.success(),
                "fit failed: {}",
                String::from_utf8_lossy(&output.stderr)
            );
            let got = last_log_likelihood(&output);
            assert!(
                (got - total_after).abs() <= 1e-9 * total_after.abs(),
                "{got} vs {total_after}"
            );
            (std::fs::read_to_string(&out).expect("written"), got)
        })
        .collect();
    assert_eq!(outputs[0], outputs[1], "the same threads, the same model");
    let fitted: Hmm = serde_json::from_str(&outputs[0].0).expect("a valid model");
    for i in 0..want.n_states() {
        for j in 0..want.n_states() {
            assert!((fitted.a(i, j) - want.a(i, j)).abs() <= 1e-8, "a[{i}][{j}]");
        }
        for v in 0..want.n_symbols() {
            assert!((fitted.b(i, v) - want.b(i, v)).abs() <= 1e-8, "b[{i}][{v}]");
        }
    }
    let refused = fit_on(&init, &seqs, &k, "0", &dir.0.join("c.json"));
    assert!(!refused.status.success());
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(stderr.contains("--threads"), "{stderr}");
    assert!(!dir.0.join("c.json").exists());
}

/// Each bad input: (what, model text, sequences text, which file the message must name, a phrase
/// of the rule).
fn bad_inputs() -> Vec<(&'static str, String, String, &'static str, &'static str)> {
    let (init, seqs, ..) = golden_case();
    let good_model = init.clone();
    vec![
        (
            "bad JSON model",
            "{\"pi\": [1.0,".into(),
            seqs.clone(),
            "init.json",
            "not a valid model",
        ),
        (
            "row not summing to 1",
            r#"{"pi":[1.0],"a":[[0.5]],"b":[[1.0]]}"#.into(),
            "[[0]]".into(),
            "init.json",
            "must sum to 1",
        ),
        (
            "wrong dimensions",
            r#"{"pi":[0.5,0.5],"a":[[1.0]],"b":[[1.0],[1.0]]}"#.into(),
            "[[0]]".into(),
            "init.json",
            "expected 2 rows",
        ),
        (
            "unknown field",
            r#"{"pi":[1.0],"a":[[1.0]],"b":[[1.0]],"q":1}"#.into(),
            "[[0]]".into(),
            "init.json",
            "unknown field",
        ),
        (
            "bad JSON sequences",
            good_model.clone(),
            "[[0, 1".into(),
            "seqs.json",
            "not a list of sequences",
        ),
        (
            "negative symbol",
            good_model.clone(),
            "[[0, -1]]".into(),
            "seqs.json",
            "not a list of sequences",
        ),
        (
            "symbol out of range",
            good_model.clone(),
            "[[0, 1, 12]]".into(),
            "seqs.json",
            "out of range",
        ),
        (
            "no sequences",
            good_model.clone(),
            "[]".into(),
            "seqs.json",
            "no sequences",
        ),
        // State 0 must move to state 1, which cannot emit symbol 0: [0, 0] is impossible.
        (
            "zero probability",
            r#"{"pi":[1.0,0.0],"a":[[0.0,1.0],[0.0,1.0]],"b":[[1.0,0.0],[0.0,1.0]]}"#.into(),
            "[[0, 0]]".into(),
            "seqs.json",
            "probability zero",
        ),
    ]
}

#[test]
fn bad_inputs_fail_naming_the_file_and_write_nothing() {
    for (what, model, seqs, file, rule) in bad_inputs() {
        for command in ["fit", "score"] {
            let dir = TempDir::new(&format!("bad-{command}"));
            let init = dir.write("init.json", &model);
            let seqs = dir.write("seqs.json", &seqs);
            let out = dir.0.join("fit.json");
            let mut args = vec!["hmm", command, "--model", s(&init), "--sequences", s(&seqs)];
            if command == "fit" {
                args.extend(["--out", s(&out)]);
            }
            let output = run(&args);
            let stderr = String::from_utf8_lossy(&output.stderr);
            assert!(!output.status.success(), "{what} ({command}) must fail");
            assert!(
                stderr.contains(file),
                "{what} ({command}): {stderr:?} names {file}"
            );
            assert!(
                stderr.contains(rule),
                "{what} ({command}): {stderr:?} says {rule:?}"
            );
            assert_eq!(
                dir.entries(),
                ["init.json", "seqs.json"],
                "{what} ({command}) wrote nothing"
            );
        }
    }
}

#[test]
fn unreadable_input_and_unwritable_output_fail_cleanly() {
    let dir = TempDir::new("io");
    let (init, seqs, ..) = golden_case();
    let init = dir.write("init.json", &init);
    let seqs = dir.write("seqs.json", &seqs);
    let missing = dir.0.join("missing.json");
    let output = run(&[
        "hmm",
        "score",
        "--model",
        s(&missing),
        "--sequences",
        s(&seqs),
    ]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("missing.json") && stderr.contains("cannot read"),
        "{stderr}"
    );

    let out = dir.0.join("no-such-folder").join("fit.json");
    let output = fit(&init, &seqs, "1", &out);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("fit.json") && stderr.contains("cannot write"),
        "{stderr}"
    );
    assert_eq!(dir.entries(), ["init.json", "seqs.json"]);
}

#[test]
fn fit_writes_a_bare_file_name_into_the_current_folder() {
    // `--out fit.json` has an empty parent: the folder to fsync after the rename is ".".
    let dir = TempDir::new("bare");
    let (init, seqs, ..) = golden_case();
    dir.write("init.json", &init);
    dir.write("seqs.json", &seqs);
    let output = Command::new(EXE)
        .current_dir(&dir.0)
        .args([
            "hmm",
            "fit",
            "--model",
            "init.json",
            "--sequences",
            "seqs.json",
            "--iterations",
            "1",
            "--out",
            "fit.json",
        ])
        .output()
        .expect("the binary runs");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let fitted: Hmm = serde_json::from_str(
        &std::fs::read_to_string(dir.0.join("fit.json")).expect("fit.json written"),
    )
    .expect("fit.json is a valid model");
    assert_eq!(fitted.n_states(), golden_case().3.n_states());
    assert_eq!(dir.entries(), ["fit.json", "init.json", "seqs.json"]);
}

#[test]
fn a_reader_that_goes_away_ends_score_quietly() {
    // 20 000 lines of output (over 500 KB): far more than a pipe holds, so with the reading end
    // closed before anything is read the command's writes fail with a broken pipe, whatever the
    // timing. It stops without a message (and without a panic), with a failure status.
    let dir = TempDir::new("pipe");
    let model = dir.write("m.json", r#"{"pi":[1.0],"a":[[1.0]],"b":[[0.5,0.5]]}"#);
    let sequences = format!("[{}]", vec!["[0, 1, 1]"; 20_000].join(","));
    let sequences = dir.write("s.json", &sequences);
    let mut child = Command::new(EXE)
        .args([
            "hmm",
            "score",
            "--model",
            s(&model),
            "--sequences",
            s(&sequences),
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the binary runs");
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("wait");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.is_empty(), "{err}");
}

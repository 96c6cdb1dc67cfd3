//! Bad input: every rule gets an error that names the file, the line or
//! sample, and the rule; `exoteach train` writes nothing when anything fails.

use exoteach_learn::config::LearnConfig;
use exoteach_learn::demo::{Demo, DemoRule, Location};
use exoteach_learn::limits::JointRange;
use exoteach_learn::skill::Skill;
use exoteach_learn::train::{TrainError, train};
use exoteach_learn::trajectory::Trajectory;
use exoteach_test_support::learn::*;

fn csv(rows: &[(f64, f64, f64)]) -> String {
    let mut s = String::from("t,shoulder,elbow\n");
    for (t, a, b) in rows {
        s.push_str(&format!("{t},{a},{b}\n"));
    }
    s
}

/// A smooth back-and-forth motion of both joints, `swings` half periods.
fn swing(name: &str, swings: f64, n: usize) -> Demo {
    let t: Vec<f64> = (0..n).map(|l| l as f64 * 0.001).collect();
    let phase = |l: usize| std::f64::consts::PI * swings * l as f64 / (n - 1) as f64;
    let a = (0..n).map(|l| 0.5 * (1.0 - phase(l).cos())).collect();
    let b = (0..n).map(|l| 0.3 * phase(l).sin()).collect();
    Demo::new(name, vec!["shoulder".into(), "elbow".into()], t, vec![a, b]).unwrap()
}

fn range(name: &str, lower: f64, upper: f64) -> JointRange {
    JointRange {
        name: name.into(),
        lower,
        upper,
    }
}

/// Trains with the default configuration within the robot's joint `limits`.
fn train_within(demos: &[Demo], limits: &[JointRange]) -> Result<Skill, TrainError> {
    train(demos, &LearnConfig::default(), Some(limits), 1, &mut |_| {})
}

fn message(e: impl std::fmt::Display) -> String {
    e.to_string()
}

#[test]
fn csv_rules_name_file_line_and_rule() {
    let cases: [(&str, usize, &str); 9] = [
        ("t,shoulder,elbow\n0,0,0\n0.1,nan,0\n", 3, "not finite"),
        ("t,shoulder,elbow\n0,0,0\n0.1,0,inf\n", 3, "not finite"),
        (
            "t,shoulder,elbow\n0,0,0\n0.1,0,0\n0.1,0,0\n",
            4,
            "time must strictly increase",
        ),
        (
            "t,shoulder,elbow\n0,0,0\n-1,0,0\n",
            3,
            "time must strictly increase",
        ),
        ("t,shoulder,elbow\n0,0,0\n0.1,0\n", 3, "expected 3 fields"),
        ("t,shoulder,elbow\n0,0,zero\n", 2, "is not a number"),
        ("time,shoulder\n0,0\n", 1, "header must start with `t`"),
        ("t,shoulder,shoulder\n0,0,0\n", 1, "appears twice"),
        ("t,shoulder,elbow\n0,0,0\n\n0.1,0,0\n", 3, "blank line"),
    ];
    for (text, line, rule) in cases {
        let e = Demo::parse_csv(text, "demo.csv").unwrap_err();
        assert_eq!(e.location, Location::Line(line), "{text:?}: {e}");
        let m = message(&e);
        assert!(m.starts_with(&format!("demo.csv: line {line}: ")), "{m}");
        assert!(m.contains(rule), "{m}");
    }
    // A huge bad field (a corrupt file's header without commas or newlines) is quoted as a short
    // excerpt, in the header, a joint name and a value alike.
    let huge = "z".repeat(1 << 20);
    for (text, line) in [
        (huge.clone(), 1),
        (format!("t,{huge},{huge}\n0,0,0\n"), 1),
        (format!("t,a\n0,{huge}\n"), 2),
    ] {
        let e = Demo::parse_csv(&text, "big.csv").unwrap_err();
        let m = message(&e);
        assert!(
            m.starts_with(&format!("big.csv: line {line}: ")),
            "{}",
            &m[..100]
        );
        assert!(
            m.len() < 200 && m.contains(&format!("{} bytes", huge.len())),
            "{} bytes: {}",
            m.len(),
            &m[..m.len().min(300)]
        );
    }
    // Joint names: the header names none.
    let e = Demo::parse_csv("t\n0\n", "x.csv").unwrap_err();
    assert_eq!(e.rule, DemoRule::NoJoints);
    // Too short ("a demonstration shorter than a few samples").
    let e = Demo::parse_csv(&csv(&[(0.0, 0.0, 0.0), (0.1, 1.0, 1.0)]), "short.csv").unwrap_err();
    assert_eq!(e.rule, DemoRule::TooShort { found: 2, min: 5 });
    assert!(message(&e).starts_with("short.csv: 2 samples"), "{e}");
    // A trailing empty line is fine, and the text round-trips exactly.
    let rows: Vec<_> = (0..6)
        .map(|l| (l as f64 * 0.1, 0.1 * l as f64, 1.0 / 3.0))
        .collect();
    let d = Demo::parse_csv(&(csv(&rows) + "\n"), "ok.csv").unwrap();
    assert_eq!(Demo::parse_csv(&d.to_csv(), "again").unwrap().q(1), d.q(1));
    assert_eq!(d.q(1)[0], 1.0 / 3.0);
}

#[test]
fn in_memory_demos_name_the_sample() {
    let e = Demo::new(
        "mem",
        vec!["a".into()],
        vec![0.0, 1.0, 1.0],
        vec![vec![0.0; 3]],
    )
    .unwrap_err();
    assert_eq!(e.location, Location::Sample(2));
    assert!(
        message(&e).contains("mem: sample 2: time must strictly increase"),
        "{e}"
    );
    let e = Demo::new("mem", vec!["a".into()], vec![0.0, 1.0], vec![vec![0.0; 3]]).unwrap_err();
    assert!(matches!(e.rule, DemoRule::ColumnLength { .. }));
}

#[test]
fn fewer_than_two_demonstrations() {
    let e = train(
        &[swing("a.csv", 2.0, 800)],
        &LearnConfig::default(),
        None,
        1,
        &mut |_| {},
    )
    .unwrap_err();
    assert_eq!(e, TrainError::TooFewDemos { found: 1 });
    assert!(message(&e).contains("at least 2"));
}

#[test]
fn different_joint_sets_or_order() {
    let a = swing("a.csv", 2.0, 800);
    let b = swing("b.csv", 2.0, 800);
    let reordered = Demo::new(
        "c.csv",
        vec!["elbow".into(), "shoulder".into()],
        b.t().to_vec(),
        vec![b.q(1).to_vec(), b.q(0).to_vec()],
    )
    .unwrap();
    let e = train(
        &[a.clone(), reordered],
        &LearnConfig::default(),
        None,
        1,
        &mut |_| {},
    )
    .unwrap_err();
    let m = message(&e);
    assert!(
        m.starts_with("c.csv: joints [elbow, shoulder] differ from [shoulder, elbow] of a.csv"),
        "{m}"
    );
    let fewer = Demo::new(
        "d.csv",
        vec!["shoulder".into()],
        b.t().to_vec(),
        vec![b.q(0).to_vec()],
    )
    .unwrap();
    assert!(matches!(
        train(&[a, fewer], &LearnConfig::default(), None, 1, &mut |_| {}),
        Err(TrainError::JointsDiffer { .. })
    ));
}

#[test]
fn angles_outside_the_robots_limits_name_file_line_and_joint() {
    let good = swing("a.csv", 2.0, 800);
    // The same motion read from text, so that errors can name a line.
    let text = swing("b.csv", 2.0, 800).to_csv();
    let b = Demo::parse_csv(&text, "b.csv").unwrap();
    let limits = [range("shoulder", -1.0, 0.9), range("elbow", -1.0, 1.0)];
    let e = train_within(&[good.clone(), b.clone()], &limits).unwrap_err();
    let m = message(&e);
    // The first demonstration breaks it first, at its first sample above 0.9.
    let first = good.q(0).iter().position(|&x| x > 0.9).unwrap();
    assert!(
        m.starts_with(&format!("a.csv: sample {first}: joint `shoulder`")),
        "{m}"
    );
    assert!(m.contains("outside the robot's limits [-1, 0.9]"), "{m}");
    let e = train_within(&[b.clone(), good.clone()], &limits).unwrap_err();
    assert!(
        message(&e).starts_with(&format!("b.csv: line {}: joint `shoulder`", first + 2)),
        "{e}"
    );
    // Within limits it trains, and the limits are kept for clamping.
    let wide = [range("shoulder", -1.0, 1.5), range("elbow", -1.0, 1.0)];
    let skill = train_within(&[good.clone(), b.clone()], &wide).unwrap();
    assert_eq!(
        (skill.joint[0].lower, skill.joint[0].upper),
        (Some(-1.0), Some(1.5))
    );
    // A joint the robot does not have.
    let e = train_within(&[good, b], &wide[..1]).unwrap_err();
    assert_eq!(
        message(&e),
        "joint `elbow` of the demonstrations is not a joint of the robot"
    );
}

#[test]
fn a_joint_that_never_moves_gets_a_constant_trajectory() {
    let demos: Vec<Demo> = (0..3)
        .map(|r| {
            let m = swing(&format!("{r}.csv"), 2.0, 900 + 100 * r);
            Demo::new(
                m.source(),
                m.joints().to_vec(),
                m.t().to_vec(),
                vec![m.q(0).to_vec(), vec![0.7; m.len()]],
            )
            .unwrap()
        })
        .collect();
    // Even with a codebook size given for every joint, the static joint gets one codeword.
    let config = LearnConfig {
        codebook_size: Some(12),
        ..LearnConfig::default()
    };
    let mut notes = Vec::new();
    let skill = train(&demos, &config, None, 1, &mut |p| notes.push(p.to_string())).unwrap();
    assert!(
        notes
            .iter()
            .any(|n| n.contains("joint elbow") && n.contains("never moves")),
        "{notes:?}"
    );
    assert_eq!(skill.joint[1].codebook.codewords(), &[0.7]);
    assert_eq!(skill.joint[0].codebook.len(), 12);
    let traj = Trajectory::from_skill(&skill, None).unwrap();
    let (mut q, mut dq, mut ddq) = ([0.0; 2], [0.0; 2], [0.0; 2]);
    for l in 0..=100 {
        traj.evaluate(
            traj.duration() * l as f64 / 100.0,
            &mut q,
            &mut dq,
            &mut ddq,
        );
        assert_eq!((q[1], dq[1], ddq[1]), (0.7, 0.0, 0.0));
    }
}

#[test]
fn a_codebook_larger_than_the_distinct_samples() {
    // Joint elbow takes only 3 distinct values.
    let demos: Vec<Demo> = (0..2)
        .map(|r| {
            let m = swing(&format!("{r}.csv"), 2.0, 600);
            let steps = m
                .q(1)
                .iter()
                .map(|&x| (x * 5.0).round() / 5.0 * 0.5)
                .collect();
            Demo::new(
                m.source(),
                m.joints().to_vec(),
                m.t().to_vec(),
                vec![m.q(0).to_vec(), steps],
            )
            .unwrap()
        })
        .collect();
    let distinct = {
        let mut v: Vec<f64> = demos.iter().flat_map(|d| d.q(1).to_vec()).collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v.len()
    };
    let config = LearnConfig {
        codebook_size: Some(distinct + 1),
        ..LearnConfig::default()
    };
    let e = train(&demos, &config, None, 1, &mut |_| {}).unwrap_err();
    assert_eq!(
        message(&e),
        format!(
            "joint `elbow`: codebook of {} codewords is larger than the {distinct} distinct sample values",
            distinct + 1
        )
    );
}

#[test]
fn a_sequence_the_model_gives_zero_probability() {
    // Two demonstrations swing three times, one only once: with N_s = median regions and a band of
    // 2, the short sequence cannot reach the end state.
    let demos = [
        swing("long1.csv", 6.0, 3000),
        swing("once.csv", 1.0, 3000),
        swing("long2.csv", 6.0, 3000),
    ];
    let e = train(&demos, &LearnConfig::default(), None, 1, &mut |_| {}).unwrap_err();
    let m = message(&e);
    assert!(
        m.starts_with("once.csv: joint `shoulder`: the model gives its symbol sequence"),
        "{m}"
    );
    assert!(m.contains("zero probability"), "{m}");
}

#[test]
fn bad_configuration_is_refused_by_field() {
    let demos = [swing("a.csv", 2.0, 800), swing("b.csv", 2.0, 800)];
    let e = train(
        &demos,
        &LearnConfig {
            hysteresis: 1.5,
            ..LearnConfig::default()
        },
        None,
        1,
        &mut |_| {},
    )
    .unwrap_err();
    assert_eq!(message(&e), "learn.hysteresis: must be in [0, 1)");
}

/// Planar arm demonstrations still train under the same rules (a sanity anchor for the above).
#[test]
fn planar_demonstrations_train() {
    let demos: Vec<Demo> = (0..2)
        .map(|r| {
            demo(
                Path::Circle,
                Timing::uniform(2.0),
                500.0,
                0.0,
                r,
                &format!("{r}"),
            )
        })
        .collect();
    assert!(train(&demos, &LearnConfig::default(), None, 1, &mut |_| {}).is_ok());
}

/// Realistic formatting of real recordings: CRLF line endings, a UTF-8 byte order mark, spaces
/// after commas and a trailing empty line are read as the same numbers as the plain text.
#[test]
fn realistic_csv_formatting_is_accepted_unchanged() {
    let plain = swing("a.csv", 2.0, 50).to_csv();
    let reference = Demo::parse_csv(&plain, "a.csv").unwrap();
    let crlf = plain.replace('\n', "\r\n");
    let bom = format!("\u{feff}{plain}");
    let spaced = plain.replace(',', ", ");
    let trailing = format!("{crlf}\r\n");
    for (label, text) in [
        ("crlf", &crlf),
        ("bom", &bom),
        ("spaces", &spaced),
        ("trailing empty line", &trailing),
    ] {
        let d = Demo::parse_csv(text, "a.csv").unwrap_or_else(|e| panic!("{label}: {e}"));
        assert_eq!(d.joints(), reference.joints(), "{label}");
        assert_eq!(d.t(), reference.t(), "{label}");
        assert_eq!(d.q(0), reference.q(0), "{label}");
        assert_eq!(d.q(1), reference.q(1), "{label}");
    }
}

/// Degrees instead of radians: the limits error says so.
#[test]
fn degrees_are_refused_with_a_hint() {
    let good = swing("rad.csv", 2.0, 800);
    let deg = Demo::new(
        "deg.csv",
        good.joints().to_vec(),
        good.t().to_vec(),
        vec![
            good.q(0).iter().map(|x| x.to_degrees()).collect(),
            good.q(1).iter().map(|x| x.to_degrees()).collect(),
        ],
    )
    .unwrap();
    let limits = ["shoulder", "elbow"].map(|name| range(name, -1.5, 1.5));
    let e = train_within(&[good, deg], &limits).unwrap_err();
    let m = message(&e);
    assert!(m.starts_with("deg.csv: sample "), "{m}");
    assert!(m.contains("within the limits in degrees"), "{m}");
}

/// Joint order differs between files: refused, naming both files and both orders.
#[test]
fn different_joint_order_names_both_files() {
    let a = Demo::parse_csv(
        "t,shoulder,elbow\n0,0,0\n1,1,1\n2,2,2\n3,3,3\n4,4,4\n",
        "a.csv",
    )
    .unwrap();
    let b = Demo::parse_csv(
        "t,elbow,shoulder\n0,0,0\n1,1,1\n2,2,2\n3,3,3\n4,4,4\n",
        "b.csv",
    )
    .unwrap();
    let m = message(train(&[a, b], &LearnConfig::default(), None, 1, &mut |_| {}).unwrap_err());
    assert_eq!(
        m,
        "b.csv: joints [elbow, shoulder] differ from [shoulder, elbow] of a.csv (same joints, same order)"
    );
}

/// A demonstration that is all rest (the recording was started and stopped without moving):
/// refused by name, not learned as a collapsed model.
#[test]
fn a_demonstration_that_never_moves_is_refused() {
    let moving = swing("moving.csv", 2.0, 800);
    let still = Demo::new(
        "still.csv",
        moving.joints().to_vec(),
        moving.t().to_vec(),
        vec![vec![0.0; 800], vec![0.0; 800]],
    )
    .unwrap();
    let demos = [moving.clone(), still, swing("again.csv", 2.0, 800)];
    let m = message(train(&demos, &LearnConfig::default(), None, 1, &mut |_| {}).unwrap_err());
    assert!(m.starts_with("still.csv: no joint moves"), "{m}");
}

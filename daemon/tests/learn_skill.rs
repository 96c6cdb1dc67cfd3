//! The skill file: exact round-trip through TOML; another version, a missing field, an unknown
//! field or inconsistent contents are refused with the file and the field named.

mod learn_support;

use exoteach::learn::config::LearnConfig;
use exoteach::learn::skill::Skill;
use exoteach::learn::train::train;
use learn_support::*;

fn skill() -> Skill {
    let demos: Vec<_> = (0..3)
        .map(|r| {
            let timing = Timing {
                motion: 1.0 + 0.3 * r as f64,
                rest: (0.1, 0.2),
                warp: 0.2 * r as f64,
                pause: None,
            };
            demo(
                Path::BrokenLine,
                timing,
                500.0,
                1e-4,
                r as u64,
                &format!("demos/{r}.csv"),
            )
        })
        .collect();
    train(&demos, &LearnConfig::default(), None, &mut |_| {}).unwrap()
}

#[test]
fn round_trip_is_exact() {
    let skill = skill();
    let text = skill.to_toml_string().unwrap();
    let back = Skill::from_toml_str(&text, "s.toml").unwrap();
    assert_eq!(back, skill); // every f64 bit for bit
    assert_eq!(back.to_toml_string().unwrap(), text);
    assert!(text.starts_with("format_version = 1\n"), "{}", &text[..80]);
    assert_eq!(skill.demos.len(), 3);
    assert_eq!(skill.demos[0].sha256.len(), 64);
    assert_ne!(skill.demos[0].sha256, skill.demos[1].sha256);
}

#[test]
fn other_version_missing_or_unknown_field_refused() {
    let text = skill().to_toml_string().unwrap();
    let v2 = text.replacen("format_version = 1", "format_version = 2", 1);
    let e = Skill::from_toml_str(&v2, "s.toml").unwrap_err().to_string();
    assert!(
        e.starts_with("s.toml: format_version = 2: unsupported (this build reads version 1)"),
        "{e}"
    );

    let no_version = text.replacen("format_version = 1\n", "", 1);
    let e = Skill::from_toml_str(&no_version, "s.toml")
        .unwrap_err()
        .to_string();
    assert_eq!(e, "s.toml: missing field `format_version`");

    let duration_line = text.lines().find(|l| l.starts_with("duration = ")).unwrap();
    let no_duration = text.replacen(&format!("{duration_line}\n"), "", 1);
    let e = Skill::from_toml_str(&no_duration, "s.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("s.toml: ") && e.contains("missing field `duration`"),
        "{e}"
    );

    let unknown = text.replacen(
        "format_version = 1\n",
        "format_version = 1\ncolour = 3\n",
        1,
    );
    let e = Skill::from_toml_str(&unknown, "s.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown field `colour`"), "{e}");

    let e = Skill::from_toml_str("not toml [", "s.toml")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("s.toml: "), "{e}");
}

#[test]
fn inconsistent_contents_refused() {
    // An HMM row that does not sum to 1 (edited in the text, as a corrupted file would be).
    let mut table: toml::Table = toml::from_str(&skill().to_toml_string().unwrap()).unwrap();
    let joint = table["joint"].as_array_mut().unwrap()[1]
        .as_table_mut()
        .unwrap();
    let a = joint["hmm"].as_table_mut().unwrap()["a"]
        .as_array_mut()
        .unwrap();
    a[0].as_array_mut().unwrap()[0] = toml::Value::Float(0.75);
    let e = Skill::from_toml_str(&toml::to_string(&table).unwrap(), "s.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("s.toml: TOML parse error at line ") && e.contains("[joint.hmm]"),
        "{e}"
    );
    assert!(
        e.contains("a[0]: sums to 1.75, but a row of probabilities must sum to 1"),
        "{e}"
    );

    let mut s = skill();
    s.joint[0].knots.swap(1, 2);
    let e = Skill::from_toml_str(&s.to_toml_string().unwrap(), "s.toml")
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "s.toml: joint `shoulder`: knots[2]: times must strictly increase"
    );

    let mut s = skill();
    s.joints.swap(0, 1);
    let e = Skill::from_toml_str(&s.to_toml_string().unwrap(), "s.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("joint.name = `shoulder` where joints lists `elbow`"),
        "{e}"
    );

    let mut s = skill();
    s.duration = -1.0;
    let e = Skill::from_toml_str(&s.to_toml_string().unwrap(), "s.toml")
        .unwrap_err()
        .to_string();
    assert_eq!(e, "s.toml: duration = -1: must be finite and > 0");
}

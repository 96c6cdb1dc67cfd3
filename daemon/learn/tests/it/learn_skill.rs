//! The skill file: exact round-trip through TOML; another version, a missing field, an unknown
//! field or inconsistent contents are refused with the file and the field named.

use exoteach_learn::config::LearnConfig;
use exoteach_learn::skill::Skill;
use exoteach_learn::train::train;
use exoteach_test_support::learn::*;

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
    train(&demos, &LearnConfig::default(), None, 1, &mut |_| {}).unwrap()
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

/// The HMM's transition matrix is stored as its band and its emission matrix as a base value per
/// row plus the other entries: a fraction of the dense size, the same model, and dense files are
/// still read.
#[test]
fn matrices_stored_compactly_exactly_and_dense_still_read() {
    let skill = skill();
    let text = skill.to_toml_string().unwrap();
    let table: toml::Table = toml::from_str(&text).unwrap();
    let mut dense_table = table.clone();
    for (j, joint) in dense_table["joint"]
        .as_array_mut()
        .unwrap()
        .iter_mut()
        .enumerate()
    {
        let hmm = joint.as_table_mut().unwrap().get_mut("hmm").unwrap();
        let n = skill.joint[j].hmm.n_states();
        let band = hmm["a_band"].as_array().unwrap().clone();
        let first = hmm["a_first"].as_array().unwrap().clone();
        // Each row stores at most band + 1 = 3 entries (default band 2).
        assert!(band.iter().all(|r| r.as_array().unwrap().len() <= 3));
        let dense: Vec<toml::Value> = (0..n)
            .map(|i| {
                let mut row = vec![toml::Value::Float(0.0); n];
                let f = first[i].as_integer().unwrap() as usize;
                for (k, v) in band[i].as_array().unwrap().iter().enumerate() {
                    row[f + k] = v.clone();
                    assert_eq!(v.as_float(), Some(skill.joint[j].hmm.a(i, f + k)));
                }
                toml::Value::Array(row)
            })
            .collect();
        let m = skill.joint[j].hmm.n_symbols();
        assert_eq!(hmm["b_width"].as_integer(), Some(m as i64));
        let (base, columns, values) = (
            hmm["b_base"].as_array().unwrap().clone(),
            hmm["b_columns"].as_array().unwrap().clone(),
            hmm["b_values"].as_array().unwrap().clone(),
        );
        let mut stored = 0;
        let dense_b: Vec<toml::Value> = (0..n)
            .map(|i| {
                let mut row = vec![base[i].clone(); m];
                let cols = columns[i].as_array().unwrap();
                stored += cols.len();
                for (c, v) in cols.iter().zip(values[i].as_array().unwrap()) {
                    row[c.as_integer().unwrap() as usize] = v.clone();
                }
                for (v, x) in row.iter().enumerate() {
                    assert_eq!(
                        x.as_float().map(f64::to_bits),
                        Some(skill.joint[j].hmm.b(i, v).to_bits())
                    );
                }
                toml::Value::Array(row)
            })
            .collect();
        // Most of each row is its base value.
        assert!(stored * 4 < n * m, "{stored} of {} entries stored", n * m);
        let hmm = hmm.as_table_mut().unwrap();
        hmm.remove("a_band");
        hmm.remove("a_first");
        hmm.insert("a".into(), toml::Value::Array(dense));
        for key in ["b_width", "b_base", "b_columns", "b_values"] {
            hmm.remove(key);
        }
        hmm.insert("b".into(), toml::Value::Array(dense_b));
    }
    let dense_text = toml::to_string(&dense_table).unwrap();
    assert!(dense_text.len() > text.len());
    println!(
        "skill file: {} bytes with compact matrices, {} dense",
        text.len(),
        dense_text.len()
    );
    assert_eq!(Skill::from_toml_str(&dense_text, "d.toml").unwrap(), skill);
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

/// The error reading the test skill after `edit` changed its first joint's `[joint.hmm]` table.
fn error_with_hmm(edit: impl FnOnce(&mut toml::Table)) -> String {
    let mut table: toml::Table = toml::from_str(&skill().to_toml_string().unwrap()).unwrap();
    let hmm = table["joint"].as_array_mut().unwrap()[0]
        .as_table_mut()
        .unwrap()["hmm"]
        .as_table_mut()
        .unwrap();
    edit(hmm);
    Skill::from_toml_str(&toml::to_string(&table).unwrap(), "s.toml")
        .unwrap_err()
        .to_string()
}

#[test]
fn inconsistent_contents_refused() {
    // An HMM row that does not sum to 1 (edited in the text, as a corrupted file would be).
    let mut table: toml::Table = toml::from_str(&skill().to_toml_string().unwrap()).unwrap();
    let joint = table["joint"].as_array_mut().unwrap()[1]
        .as_table_mut()
        .unwrap();
    let hmm = joint["hmm"].as_table_mut().unwrap();
    assert_eq!(hmm["a_first"].as_array().unwrap()[0].as_integer(), Some(0));
    let a = hmm["a_band"].as_array_mut().unwrap();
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

    // Emission entries in a column past the symbols, or out of order.
    for (columns, wanted) in [
        (
            "[99]",
            "hmm.b_columns[0]: columns must increase and lie below b_width",
        ),
        (
            "[3, 1]",
            "hmm.b_columns[0]: columns must increase and lie below b_width",
        ),
        ("[1]", "hmm.b_columns[0]: 1 columns for 2 values"),
    ] {
        let e = error_with_hmm(|hmm| {
            hmm["b_columns"].as_array_mut().unwrap()[0] =
                toml::from_str::<toml::Table>(&format!("x = {columns}")).unwrap()["x"].clone();
            let two = toml::Value::Array(vec![toml::Value::Float(0.1), toml::Value::Float(0.2)]);
            hmm["b_values"].as_array_mut().unwrap()[0] = if columns == "[99]" {
                toml::Value::Array(vec![toml::Value::Float(0.1)])
            } else {
                two
            };
        });
        assert!(
            e.starts_with("s.toml: ") && e.contains(wanted),
            "{columns}: {e}"
        );
    }

    // Sizes a damaged file claims are refused before any matrix of that size is built.
    let e = error_with_hmm(|hmm| {
        hmm.insert("b_width".into(), toml::Value::Integer(100_000_000_000));
    });
    assert!(
        e.contains("hmm.b_width: 100000000000 symbols, more than the 1024 a skill may have"),
        "{e}"
    );
    let e = error_with_hmm(|hmm| {
        let many = vec![toml::Value::Float(0.0); 50_000];
        hmm.insert("pi".into(), toml::Value::Array(many));
    });
    assert!(
        e.contains("hmm.pi: 50000 states, more than the 1024 a skill may have"),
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

/// The demonstration records set `generate`'s default rate: each is checked on reading, and the
/// rate is their median, to 9 significant digits.
#[test]
fn demonstration_records_checked_and_their_median_rate() {
    let skill = skill();
    // Recorded at 500 Hz: 500, not 499.99999999999994 or so.
    assert_eq!(skill.sample_rate(), Some(500.0));
    for (edit, wanted) in [
        (
            "duration = 0.0",
            "demos[1].duration = 0: must be finite and > 0",
        ),
        (
            "duration = -2.0",
            "demos[1].duration = -2: must be finite and > 0",
        ),
        (
            "duration = nan",
            "demos[1].duration = NaN: must be finite and > 0",
        ),
        (
            "trimmed = [40, 40]",
            "demos[1].trimmed = [40, 40]: must be increasing and within its",
        ),
        (
            "trimmed = [40, 100000]",
            "demos[1].trimmed = [40, 100000]: must be increasing and within its",
        ),
    ] {
        let (key, value) = edit.split_once(" = ").unwrap();
        let mut table: toml::Table = toml::from_str(&skill.to_toml_string().unwrap()).unwrap();
        let demo = table["demos"].as_array_mut().unwrap()[1]
            .as_table_mut()
            .unwrap();
        demo[key] = toml::from_str::<toml::Table>(&format!("x = {value}")).unwrap()["x"].clone();
        let e = Skill::from_toml_str(&toml::to_string(&table).unwrap(), "s.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("s.toml: ") && e.contains(wanted),
            "{edit}: {e}"
        );
    }
    // The median: with rates 500, 250 and 1000 it is 500; with a fourth at 2000, the mean of
    // 500 and 1000; with no record, none.
    let mut s = skill;
    s.demos[1].duration *= 2.0;
    s.demos[2].duration /= 2.0;
    assert_eq!(s.sample_rate(), Some(500.0));
    let mut fourth = s.demos[2].clone();
    fourth.duration /= 2.0;
    s.demos.push(fourth);
    assert_eq!(s.sample_rate(), Some(750.0));
    s.demos.clear();
    assert_eq!(s.sample_rate(), None);
}

#[test]
fn a_skill_without_the_phase_table_still_loads() {
    let skill = skill();
    let phase = skill
        .phase
        .clone()
        .expect("training writes the phase table");
    assert_eq!(phase.spread.len(), skill.joints.len());
    let mut old = skill.clone();
    old.phase = None;
    let text = old.to_toml_string().unwrap();
    assert!(!text.contains("[phase]"));
    let back = Skill::from_toml_str(&text, "old.toml").unwrap();
    assert_eq!(back.phase, None);
    // A table that does not fit the skill is refused, naming the file and the field.
    let mut bad = skill;
    bad.phase.as_mut().unwrap().spread.pop();
    let text = bad.to_toml_string().unwrap();
    let err = Skill::from_toml_str(&text, "bad.toml")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("bad.toml") && err.contains("phase.spread"),
        "{err}"
    );
}

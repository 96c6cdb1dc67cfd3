//! The Python mirror (`shared-types/python/exoteach_types`) against the Rust structs: every
//! message's iceoryx2 type name, size, alignment and field offsets and sizes, the constants and
//! every code's name and value; and a demonstration split into chunks by Python is byte for byte
//! the one `DemoChunk::split` makes. Python prints what it has; the expectations come from the
//! compiler (`size_of`, `align_of`, `offset_of!`) and the Rust code itself, not from numbers
//! written here.
//!
//! Without `python3` the tests print why they skip, except under CI (`CI` set and not "false"
//! or "0"), where a missing interpreter fails them: the mirror must be checked there.

use std::collections::BTreeMap;
use std::io::Write;
use std::process::{Command, Stdio};

use core::mem::{align_of, size_of};

use shared_types::*;

/// Runs `python3 <args>` with the mirror importable and `stdin` as its input; `None` (after
/// saying why) when there is no python3 outside CI.
fn python(args: &[&str], stdin: &[u8]) -> Option<Vec<u8>> {
    let spawned = Command::new("python3")
        .args(args)
        .env("PYTHONPATH", exoteach_test_support::python::python_path())
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn();
    let mut child = match spawned {
        Ok(child) => child,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            exoteach_test_support::python::skip(
                "python3 is not installed, the Python mirror is not checked",
            );
            return None;
        }
        Err(e) => panic!("cannot run python3: {e}"),
    };
    let mut input = child.stdin.take().expect("stdin is piped");
    input.write_all(stdin).expect("write to python3");
    drop(input);
    let out = child.wait_with_output().expect("wait for python3");
    assert!(
        out.status.success(),
        "python3 {args:?} failed ({}):\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    Some(out.stdout)
}

/// The facts Python must print about a message, from the compiler. The fields must tile the
/// struct ([`crate::measure::fields`]), so a Rust field missing from the list fails the test instead of
/// going unchecked.
macro_rules! rust_layout {
    ($out:ident, $ty:ident, [$($field:ident),+ $(,)?]) => {{
        let name = stringify!($ty);
        let type_name = crate::measure::type_name::<$ty>();
        $out.push(format!("message {name} {type_name} {} {}", size_of::<$ty>(), align_of::<$ty>()));
        for (field, offset, size) in crate::measure::fields!($ty, [$($field),+]) {
            $out.push(format!("field {name} {field} {offset} {size}"));
        }
    }};
}

fn rust_message_facts() -> Vec<String> {
    let mut out = Vec::new();
    rust_layout!(
        out,
        JointState,
        [
            seq,
            stamp_ns,
            sim_time_ns,
            count,
            overruns,
            q,
            dq,
            tau_applied
        ]
    );
    rust_layout!(
        out,
        JointCommand,
        [seq, stamp_ns, state_seq, count, pad0, tau]
    );
    rust_layout!(
        out,
        InteractionTorque,
        [seq, stamp_ns, state_seq, count, pad0, tau]
    );
    rust_layout!(
        out,
        ControlRequest,
        [seq, stamp_ns, arg, value, assist, kind, flags, skill]
    );
    rust_layout!(
        out,
        ControlResponse,
        [
            seq,
            stamp_ns,
            request_seq,
            value,
            code,
            mode,
            skill_index,
            skill_count,
            skill_demos,
            skill_trained,
            skill,
            reason
        ]
    );
    rust_layout!(
        out,
        DemoChunk,
        [
            seq,
            stamp_ns,
            upload_id,
            checksum,
            chunk_index,
            last,
            total_samples,
            n_samples,
            count,
            pad0,
            skill,
            joint_names,
            t,
            q
        ]
    );
    rust_layout!(
        out,
        DemoAck,
        [
            seq,
            stamp_ns,
            upload_id,
            chunk_index,
            code,
            samples_received,
            pad0,
            reason
        ]
    );
    rust_layout!(
        out,
        DaemonStatus,
        [
            seq,
            stamp_ns,
            sim_time_ns,
            cycles,
            overruns,
            command_failures,
            lateness_median_ns,
            lateness_p99_ns,
            lateness_max_ns,
            state_age_ns,
            mode,
            fault_joint,
            fault_rule,
            clock,
            sched,
            ready,
            training,
            skill_count,
            count,
            follow,
            training_progress,
            active_skill,
            training_skill,
            fault_reason
        ]
    );
    rust_layout!(
        out,
        TrackingSample,
        [
            seq,
            stamp_ns,
            sim_time_ns,
            state_seq,
            mode,
            count,
            q_des,
            dq_des,
            q,
            dq,
            tau,
            phase,
            phase_estimate
        ]
    );
    out
}

fn rust_code_facts() -> Vec<String> {
    /// `code <enum> <name> <value>` for every value of each wire code enum.
    macro_rules! codes {
        ($($code:ident),+) => {{
            let mut out = Vec::new();
            $(for code in $code::ALL {
                out.push(format!("code {} {} {}", stringify!($code), code.name(), code.as_u32()));
            })+
            out
        }};
    }
    codes!(
        RequestKind,
        ResponseCode,
        Mode,
        FaultRule,
        Clock,
        SchedMode,
        TrainingState,
        FollowStatus
    )
}

/// The Python facts, by kind ("message", "field", "constant", "code").
fn python_facts() -> Option<BTreeMap<String, Vec<String>>> {
    let out = python(&["-m", "exoteach_types.layout"], b"")?;
    let text = String::from_utf8(out).expect("python prints UTF-8");
    let mut by_kind: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for line in text.lines() {
        let kind = line.split(' ').next().unwrap_or("").to_owned();
        by_kind.entry(kind).or_default().push(line.to_owned());
    }
    Some(by_kind)
}

#[test]
fn python_messages_have_the_rust_type_names_sizes_alignments_and_field_offsets() {
    let Some(facts) = python_facts() else { return };
    let rust = rust_message_facts();
    let mut python: Vec<String> = facts.get("message").cloned().unwrap_or_default();
    python.extend(facts.get("field").cloned().unwrap_or_default());
    let mut rust_sorted = rust.clone();
    rust_sorted.sort();
    python.sort();
    for line in &rust_sorted {
        assert!(
            python.contains(line),
            "Python differs from Rust: expected `{line}`"
        );
    }
    assert_eq!(python, rust_sorted, "Python has facts Rust has not");
    // 9 messages, every one present.
    assert_eq!(rust.iter().filter(|l| l.starts_with("message")).count(), 9);
}

#[test]
fn python_codes_have_the_rust_names_and_values() {
    let Some(facts) = python_facts() else { return };
    assert_eq!(
        facts.get("code").cloned().unwrap_or_default(),
        rust_code_facts()
    );
}

#[test]
fn python_constants_equal_the_rust_ones() {
    let Some(facts) = python_facts() else { return };
    let python: BTreeMap<String, String> = facts
        .get("constant")
        .into_iter()
        .flatten()
        .map(|line| {
            let mut parts = line.splitn(3, ' ').skip(1);
            let name = parts.next().unwrap_or("").to_owned();
            (name, parts.next().unwrap_or("").to_owned())
        })
        .collect();
    let int = |name: &str| -> u64 {
        python
            .get(name)
            .unwrap_or_else(|| panic!("Python lacks {name}"))
            .parse()
            .unwrap_or_else(|e| panic!("{name}: {e}"))
    };
    let float = |name: &str| -> f64 {
        python
            .get(name)
            .unwrap_or_else(|| panic!("Python lacks {name}"))
            .parse()
            .unwrap_or_else(|e| panic!("{name}: {e}"))
    };
    assert_eq!(int("MAX_JOINTS"), MAX_JOINTS as u64);
    assert_eq!(int("SKILL_NAME_CAP"), SKILL_NAME_CAP as u64);
    assert_eq!(int("JOINT_NAME_CAP"), JOINT_NAME_CAP as u64);
    assert_eq!(int("REASON_CAP"), REASON_CAP as u64);
    assert_eq!(int("DEMO_CHUNK_SAMPLES"), DEMO_CHUNK_SAMPLES as u64);
    assert_eq!(int("MAX_DEMO_SAMPLES"), u64::from(MAX_DEMO_SAMPLES));
    assert_eq!(int("INSTANCE_NAME_MAX"), services::INSTANCE_NAME_MAX as u64);
    assert_eq!(float("PLAY_SPEED_MIN"), PLAY_SPEED_MIN);
    assert_eq!(float("PLAY_SPEED_MAX"), PLAY_SPEED_MAX);
    assert_eq!(int("PLAY_FLAG_FOLLOW"), u64::from(PLAY_FLAG_FOLLOW));
    assert_eq!(int("PLAY_FLAGS"), u64::from(PLAY_FLAGS));
    assert_eq!(python["DEFAULT_INSTANCE"], services::DEFAULT_INSTANCE);
    // The same rule in the same environment (this test's, which the Python process inherits).
    assert_eq!(
        python["DEFAULT_ROOT_PATH"],
        shared_types::runtime::default_root_path()
            .display()
            .to_string()
    );
    assert_eq!(
        python["SYSTEM_RUNTIME_DIR"],
        shared_types::runtime::SYSTEM_RUNTIME_DIR
    );
}

/// The bytes of a chunk as they travel.
fn chunk_bytes(chunk: &DemoChunk) -> &[u8] {
    // SAFETY: DemoChunk is #[repr(C)] with no implicit padding (tests/layout.rs), made of
    // integers, floats and byte arrays only, so all its size_of bytes are initialised.
    unsafe {
        core::slice::from_raw_parts(
            (chunk as *const DemoChunk).cast::<u8>(),
            size_of::<DemoChunk>(),
        )
    }
}

/// Python's `split_demo` gives the same bytes as `DemoChunk::split` for a demonstration with
/// awkward values (negative zero, subnormals, huge and tiny magnitudes, non-ASCII joint names)
/// over several chunks, the last one partial.
#[test]
fn python_split_demo_is_byte_identical_to_the_rust_split() {
    let joints = ["shoulder_flexion", "coude-é", "j.3"];
    let n = 2 * DEMO_CHUNK_SAMPLES + 7;
    let t: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3 + 1.0 / 3.0).collect();
    let rows: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            let x = i as f64;
            [
                (x * 0.37).sin() * 1.234_567_890_123_456_7,
                if i % 5 == 0 { -0.0 } else { 1e-310 * x },
                1e300 / (x + 1.0) - 0.1 * x,
            ]
        })
        .collect();
    let q: Vec<&[f64]> = rows.iter().map(|r| &r[..]).collect();
    let upload_id = 0xfeed_beef_0123_4567;
    let chunks = DemoChunk::split(upload_id, "reach-2", &joints, &t, &q).unwrap();
    let expected: Vec<u8> = chunks
        .iter()
        .flat_map(|c| chunk_bytes(c).to_vec())
        .collect();

    // Values travel as Rust's shortest round-trip decimal text, which Python parses exactly.
    let mut input = String::new();
    for (ts, r) in t.iter().zip(&rows) {
        input.push_str(&format!("{ts:?} {:?} {:?} {:?}\n", r[0], r[1], r[2]));
    }
    let script = format!(
        "import sys, exoteach_types as w\n\
         rows = [[float(v) for v in line.split()] for line in sys.stdin]\n\
         chunks = w.split_demo({upload_id}, 'reach-2', {joints:?}, [r[0] for r in rows],\n\
                               [r[1:] for r in rows])\n\
         sys.stdout.buffer.write(b''.join(c.to_bytes() for c in chunks))\n"
    );
    let Some(actual) = python(&["-c", &script], input.as_bytes()) else {
        return;
    };
    assert_eq!(actual.len(), expected.len(), "number of chunk bytes");
    if let Some(at) = (0..expected.len()).find(|&i| actual[i] != expected[i]) {
        panic!(
            "Python's chunks differ from Rust's at byte {at} (chunk {}, offset {})",
            at / size_of::<DemoChunk>(),
            at % size_of::<DemoChunk>()
        );
    }
}

/// Python refuses what `DemoChunk::split` refuses, naming the field.
#[test]
fn python_split_demo_refuses_what_rust_refuses() {
    let script = r#"
import exoteach_types as w
cases = [
    ('bad skill', lambda: w.split_demo(1, 'a b', ['j'], [0.0], [[0.0]])),
    ('time', lambda: w.split_demo(1, 's', ['j'], [0.0, 0.0], [[0.0], [1.0]])),
    ('nan', lambda: w.split_demo(1, 's', ['j'], [0.0], [[float('nan')]])),
    ('dup', lambda: w.split_demo(1, 's', ['j', 'j'], [0.0], [[0.0, 1.0]])),
    ('comma', lambda: w.split_demo(1, 's', ['a,b'], [0.0], [[0.0]])),
    ('joints', lambda: w.split_demo(1, 's', ['j%d' % i for i in range(9)], [0.0], [[0.0] * 9])),
    ('row', lambda: w.split_demo(1, 's', ['a', 'b'], [0.0], [[0.0]])),
    ('empty', lambda: w.split_demo(1, 's', ['a'], [], [])),
    ('speed', lambda: w.request(w.RequestKind.PLAY, skill='s', speed=4.5)),
    ('hold skill', lambda: w.request(w.RequestKind.HOLD, skill='s')),
    ('assist', lambda: w.request(w.RequestKind.PLAY, skill='s', speed=1.0, follow=True, assist=1.5)),
    ('assist nan', lambda: w.request(w.RequestKind.PLAY, skill='s', speed=1.0, follow=True,
                                     assist=float('nan'))),
    ('fixed assist', lambda: w.request(w.RequestKind.PLAY, skill='s', speed=1.0, assist=0.5)),
    ('hold follow', lambda: w.request(w.RequestKind.HOLD, follow=True)),
]
for name, f in cases:
    try:
        f()
        print(name, 'ACCEPTED')
    except w.WireError as e:
        print(name, '|', e)
"#;
    let Some(out) = python(&["-c", script], b"") else {
        return;
    };
    let text = String::from_utf8(out).unwrap();
    let expected_fields = [
        ("bad skill", "`skill`"),
        ("time", "`t[1]`"),
        ("nan", "`q[0][0]`"),
        ("dup", "`joint_names[1]`"),
        ("comma", "`joint_names[0]`"),
        ("joints", "`count`"),
        ("row", "`q`"),
        ("empty", "`total_samples`"),
        ("speed", "`value[0]`"),
        ("hold skill", "`skill`"),
        ("assist", "`assist[0]`"),
        ("assist nan", "`assist[0]`"),
        ("fixed assist", "`assist`"),
        ("hold follow", "`flags`"),
    ];
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), expected_fields.len(), "{text}");
    for (line, (case, field)) in lines.iter().zip(expected_fields) {
        assert!(
            line.starts_with(&format!("{case} |")) && line.contains(field),
            "case {case}: expected an error naming {field}, got `{line}`"
        );
    }
    // The same inputs are refused by Rust, naming the same fields.
    assert!(DemoChunk::split(1, "a b", &["j"], &[0.0], &[&[0.0]]).is_err());
    assert!(DemoChunk::split(1, "s", &["j", "j"], &[0.0], &[&[0.0, 1.0]]).is_err());
    assert!(DemoChunk::split(1, "s", &["a,b"], &[0.0], &[&[0.0]]).is_err());
    let err = DemoChunk::split(1, "s", &["j"], &[0.0, 0.0], &[&[0.0], &[1.0]]).unwrap_err();
    assert!(err.to_string().contains("`t[1]`"), "{err}");
    let play = |options| Request::Play {
        skill: "s",
        options,
    };
    for (options, field) in [
        (PlayOptions::following(1.0, 1.5), "`assist[0]`"),
        (PlayOptions::following(1.0, f64::NAN), "`assist[0]`"),
        (
            PlayOptions {
                assist: 0.5,
                ..PlayOptions::fixed(1.0)
            },
            "`assist`",
        ),
    ] {
        let err = ControlRequest::encode(1, 0, &play(options)).unwrap_err();
        assert!(err.to_string().contains(field), "{options:?}: {err}");
    }
}

/// One skill-name rule on both sides: Python's `check_skill_name` accepts exactly the names that
/// `shared_types::text::check_skill_name` accepts (among them a leading `-` or `_`, refused).
#[test]
fn python_and_rust_accept_the_same_skill_names() {
    let longest = "a".repeat(SKILL_NAME_CAP - 1);
    let too_long = "a".repeat(SKILL_NAME_CAP);
    let names = [
        "reach", "Reach_2", "0-start", "x", "-x", "_x", "--help", "a b", "a/b", "..", ".x", "é",
        "a\tb", "", &longest, &too_long,
    ];
    let script = r#"
import sys, exoteach_types as w
for line in sys.stdin:
    name = bytes.fromhex(line.strip()).decode('utf-8')
    try:
        w.check_skill_name(name)
        print('ok')
    except w.WireError as e:
        print('refused', e)
"#;
    // One name a line, as hexadecimal UTF-8 (names may be empty or hold whitespace).
    let input: String = names
        .iter()
        .map(|name| name.bytes().map(|b| format!("{b:02x}")).collect::<String>() + "\n")
        .collect();
    let Some(out) = python(&["-c", script], input.as_bytes()) else {
        return;
    };
    let text = String::from_utf8(out).expect("utf-8");
    let verdicts: Vec<&str> = text.lines().collect();
    assert_eq!(verdicts.len(), names.len(), "{text}");
    for (name, python) in names.iter().zip(verdicts) {
        let rust = text::check_skill_name(name, SKILL_NAME_CAP, "skill");
        assert_eq!(
            python == "ok",
            rust.is_ok(),
            "{name:?}: Python says `{python}`, Rust says {rust:?}"
        );
    }
    for refused in ["-x", "_x"] {
        assert!(text::check_skill_name(refused, SKILL_NAME_CAP, "skill").is_err());
    }
}

//! Python's demonstration reader (`exoteach_client.Demo`) against the daemon's (`Demo`). Without
//! `python3` or its `iceoryx2` package the test says why and skips, except under CI (`CI` set),
//! where it fails: CI installs them from tests/python/requirements.txt.

use std::process::Command;

use exoteach_learn::Demo;
use exoteach_test_support::python::{python_path, python_ready};

/// Python reads a demonstration CSV as the daemon's reader does: the same files accepted, with
/// bit-identical values (an upload from Python stores the same file as `exoteach upload`), and the
/// same files refused, naming the same line.
#[test]
fn python_reads_demonstration_csv_exactly_as_the_daemon() {
    if !python_ready(&["iceoryx2", "exoteach_client"]) {
        return;
    }
    // (name, file, whether the reader accepts it). Accepted files have at least MIN_SAMPLES rows.
    let cases: &[(&str, &[u8], bool)] = &[
        (
            "plain",
            b"t,a,b\n0,0.1,0.2\n0.001,1e-310,-0\n0.002,1,2\n0.003,3,4\n0.004,5,6\n",
            true,
        ),
        (
            "forms",
            b"t,a\n+0.5,.5\n5.,1E+2\n6.25e1,  2.5 \n7e1,-.75e-3\n80,-0.0\n\n\n",
            true,
        ),
        (
            "digits",
            b"t,a\n0,0.30000000000000004\n1,123456789012345678901234567890\n2,2.2250738585072014e-308\n3,4.9e-324\n4,1.7976931348623157e308\n",
            true,
        ),
        // A byte order mark, CRLF line endings and a no-break space around a number.
        (
            "bom",
            b"\xef\xbb\xbft,a\n0,1\n1,2\n2,3\n3,4\n4,5\n",
            true,
        ),
        ("crlf", b"t,a\r\n0,1\r\n1,2\r\n2,3\r\n3,4\r\n4,5\r\n", true),
        (
            "no-break space",
            b"t,a\n0,\xc2\xa01\n1,2\n2,3\n3,4\n4,5\n",
            true,
        ),
        ("few", b"t,a\n0,1\n1,2\n", false),
        ("underscore", b"t,a\n0,1_0\n", false),
        ("hex", b"t,a\n0,0x10\n", false),
        ("exponent", b"t,a\n0,1e\n", false),
        ("dot", b"t,a\n0,.\n", false),
        ("nan", b"t,a\n0,nan\n", false),
        ("inf", b"t,a\n0,-inf\n", false),
        ("fields", b"t,a\n0,1,2\n", false),
        ("empty field", b"t,a\n0,\n", false),
        ("time", b"t,a\n0,1\n0,2\n", false),
        ("header", b"x,a\n0,1\n", false),
        ("duplicate", b"t,a,a\n0,1,2\n", false),
        ("blank", b"t,a\n0,1\n\n1,2\n", false),
        // Only "\n" ends a line (Python's splitlines also splits at "\r" and form feeds), and
        // U+001F is no space to Rust (it is to Python's strip).
        ("lone cr", b"t,a\r0,1\r1,2\r2,3\r3,4\r4,5\r", false),
        (
            "form feed",
            b"t,a\n0,1\x0c1,2\n2,3\n3,4\n4,5\n5,6\n",
            false,
        ),
        (
            "unit separator",
            b"t,a\n0,1\x1f\n1,2\n2,3\n3,4\n4,5\n",
            false,
        ),
        ("not utf-8", b"t,a\n0,\xff\n1,2\n2,3\n3,4\n4,5\n", false),
    ];
    let dir = std::env::temp_dir().join(format!("exoteach-pycsv-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut script = String::from(
        "import sys, struct\nfrom exoteach_client import Demo, DemoError\n\
         for path in sys.argv[1:]:\n\
         \x20   try:\n\
         \x20       d = Demo.read_csv(path)\n\
         \x20       bits = [struct.pack('<d', v).hex() for row in zip(d.t, *zip(*d.q)) for v in row]\n\
         \x20       print('ok', ' '.join(bits))\n\
         \x20   except DemoError as e:\n\
         \x20       print('error', str(e).split(': ')[1])\n",
    );
    script.push('\n');
    let mut paths = Vec::new();
    for (name, text, _) in cases {
        let path = dir.join(format!("{}.csv", name.replace(' ', "_")));
        std::fs::write(&path, text).unwrap();
        paths.push(path);
    }
    let mut args: Vec<&std::ffi::OsStr> = vec!["-c".as_ref(), script.as_ref()];
    args.extend(paths.iter().map(|p| p.as_os_str()));
    let out = Command::new("python3")
        .args(&args)
        .env("PYTHONPATH", python_path())
        .output()
        .unwrap();
    let rust: Vec<_> = paths.iter().map(|p| Demo::read_csv(p)).collect();
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let answers: Vec<String> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(str::to_owned)
        .collect();
    assert_eq!(answers.len(), cases.len());
    for (((name, _, accepted), answer), rust) in cases.iter().zip(&answers).zip(rust) {
        assert_eq!(rust.is_ok(), *accepted, "case {name}: Rust says {rust:?}");
        match rust {
            Ok(demo) => {
                let mut bits = Vec::new();
                for l in 0..demo.len() {
                    bits.push(format!("{:016x}", demo.t()[l].to_bits().swap_bytes()));
                    for i in 0..demo.joints().len() {
                        bits.push(format!("{:016x}", demo.q(i)[l].to_bits().swap_bytes()));
                    }
                }
                assert_eq!(answer, &format!("ok {}", bits.join(" ")), "case {name}");
            }
            Err(e) => {
                // Both name the same line ("line N"), whatever their wording of the rule.
                let line = e
                    .to_string()
                    .split("line ")
                    .nth(1)
                    .and_then(|rest| rest.split(|c: char| !c.is_ascii_digit()).next())
                    .map(str::to_owned);
                assert!(
                    answer.starts_with("error"),
                    "case {name}: Rust refuses ({e}), Python: {answer}"
                );
                if let Some(line) = line {
                    assert_eq!(
                        answer,
                        &format!("error line {line}"),
                        "case {name}: Rust says {e}"
                    );
                }
            }
        }
    }
}

//! The committed baseline data in daemon/learn/tests/data/baseline/: demonstrations the tests generate
//! (checked to be exactly what the code generates, so that the baselines computed on them stay
//! valid) and tslearn's DBA of them (written by tests/python/dba_baseline.py).

use std::path::{Path, PathBuf};

use exoteach_learn::demo::Demo;

/// A file in daemon/learn/tests/data/baseline/.
pub fn baseline_data(file: &str) -> PathBuf {
    crate::workspace()
        .join("daemon/learn/tests/data/baseline")
        .join(file)
}

/// Asserts that the committed demonstration `file` is `demo`, after rewriting it when
/// `EXOTEACH_WRITE_BASELINE` is set: the same joints and times, and angles equal to 1e-12 rad (so
/// that a libm that rounds sin or atan2 differently in the last bit does not matter).
pub fn assert_committed(file: &Path, demo: &Demo) {
    if std::env::var_os("EXOTEACH_WRITE_BASELINE").is_some() {
        std::fs::write(file, demo.to_csv()).unwrap();
    }
    let committed = Demo::read_csv(file).unwrap();
    assert_eq!(committed.joints(), demo.joints(), "{}", file.display());
    assert_eq!(
        committed.t(),
        demo.t(),
        "{} is stale: regenerate it and DBA's curves as tests/python/dba_baseline.py says",
        file.display()
    );
    for i in 0..demo.joints().len() {
        let worst = committed
            .q(i)
            .iter()
            .zip(demo.q(i))
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 1e-12,
            "{} is stale ({worst}): regenerate it and DBA's curves as tests/python/dba_baseline.py says",
            file.display()
        );
    }
}

/// Reads a committed `k,<joints>` curve (its header must name `joints`): its points.
pub fn read_curve(file: &str, joints: &[String]) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(baseline_data(file)).unwrap();
    let mut lines = text.lines();
    let header = format!("k,{}", joints.join(","));
    assert_eq!(lines.next(), Some(header.as_str()), "{file}");
    lines
        .map(|l| {
            let point: Vec<f64> = l.split(',').skip(1).map(|x| x.parse().unwrap()).collect();
            assert_eq!(point.len(), joints.len(), "{file}: {l}");
            point
        })
        .collect()
}

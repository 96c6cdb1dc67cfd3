//! Following the wearer through the daemon, in lockstep: `play --follow` of a skill trained
//! before the phase table existed, and bad follow options, are refused with a reason and change
//! nothing; a skill trained now follows, and its status and tracking say so.

use std::time::Duration;

use exoteach_system_tests::{System, reach_skill};
use shared_types::Mode;

#[test]
fn follow_refuses_an_old_skill_and_bad_options_and_changes_nothing() {
    let mut system = System::new("follow-refusals");
    let skills = system.dir.join("data/skills");
    std::fs::create_dir_all(&skills).expect("skills folder");
    let new = reach_skill();
    assert!(new.phase.is_some());
    let mut old = new.clone();
    old.phase = None;
    for (name, skill) in [("old", &old), ("new", &new)] {
        let text = skill.to_toml_string().expect("toml");
        std::fs::write(skills.join(format!("{name}.toml")), text).expect("write");
    }
    system.start_daemon();
    system.start_plant();
    system.wait_ready(Duration::from_secs(30));
    system.cli_ok(&["hold"]);
    let held = system.status();
    assert_eq!(held["mode"], "hold", "{held}");

    // An old skill: refused by the daemon, naming what is missing and saying retrain.
    let output = system.cli(&["play", "old", "--follow"]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("[phase] table") && stderr.contains("retrain it"),
        "{stderr}"
    );
    // Bad options: refused by the command line, before the daemon.
    for (args, names) in [
        (
            &["play", "new", "--follow", "--assist", "1.5"][..],
            "--assist",
        ),
        (
            &["play", "new", "--follow", "--assist=-0.1"][..],
            "--assist",
        ),
        (&["play", "new", "--assist", "0.5"][..], "--follow"),
    ] {
        let output = system.cli(args);
        assert!(!output.status.success(), "{args:?}");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(stderr.contains(names), "{args:?}: {stderr}");
    }
    // Nothing changed: still holding, nothing active, nothing following.
    let after = system.status();
    assert_eq!(after["mode"], "hold", "{after}");
    assert_eq!(after["active_skill"], "", "{after}");
    assert_eq!(after["follow"]["state"], "off", "{after}");
    assert_eq!(after["fault"], serde_json::Value::Null);

    // The old skill still plays at a fixed pace, and the new one follows.
    assert!(system.cli_ok(&["play", "old"]).contains("mode play"));
    system.wait_mode("hold", Duration::from_secs(120));
    let tracking = system.tracking();
    assert!(
        system
            .cli_ok(&["play", "new", "--follow", "--assist", "0.8"])
            .contains("mode play")
    );
    let samples = tracking.collect(Duration::from_secs(60), |s| {
        s.mode == Mode::Play.as_u32() && s.phase_estimate >= 0.0
    });
    let following = samples.last().expect("samples");
    assert!((0.0..=1.0).contains(&following.phase), "{following:?}");
    let status = system.status();
    assert_eq!(status["mode"], "play", "{status}");
    assert_ne!(status["follow"]["state"], "off", "{status}");
    assert!(status["follow"]["why"].is_string(), "{status}");
}

//! `exoteach console` refuses to start where it would let the network in without a token, and
//! says why (before it touches the daemon's instance).

use std::process::Command;

const EXE: &str = env!("CARGO_BIN_EXE_exoteach");

fn console(args: &[&str]) -> (bool, String) {
    let output = Command::new(EXE)
        .arg("console")
        .args(["--instance", &format!("console_cli_{}", std::process::id())])
        .args(args)
        .output()
        .expect("exoteach runs");
    (
        output.status.success(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

#[test]
fn anything_but_loopback_without_a_token_file_is_refused_with_the_reason() {
    let (ok, stderr) = console(&["--listen", "0.0.0.0:0"]);
    assert!(!ok);
    assert!(
        stderr.contains("0.0.0.0:0") && stderr.contains("needs --token-file"),
        "{stderr}"
    );
}

#[test]
fn a_token_file_that_cannot_serve_is_named_with_its_rule() {
    let dir = std::env::temp_dir().join(format!("exoteach-console-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("folder");
    let file = dir.join("token");
    std::fs::write(&file, "abc\n").expect("write");
    let path = file.display().to_string();
    let (ok, stderr) = console(&["--listen", "0.0.0.0:0", "--token-file", &path]);
    assert!(!ok);
    assert!(
        stderr.contains(&path) && stderr.contains("at least 16"),
        "{stderr}"
    );
    let missing = dir.join("missing").display().to_string();
    let (ok, stderr) = console(&["--token-file", &missing]);
    assert!(!ok);
    assert!(
        stderr.contains(&missing) && stderr.contains("cannot read"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_configuration_whose_robot_cannot_be_read_is_named_with_the_field() {
    let dir = std::env::temp_dir().join(format!("exoteach-console-robot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("folder");
    let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/exoteach.toml");
    let text = std::fs::read_to_string(shipped).expect("the shipped configuration");
    let missing = dir.join("none.urdf");
    let text = text.replacen(
        "robot = \"robots/exo4.urdf\"",
        &format!("robot = {:?}", missing.display().to_string()),
        1,
    );
    let config = dir.join("exoteach.toml");
    std::fs::write(&config, text).expect("write");
    let (ok, stderr) = console(&["--config", &config.display().to_string()]);
    assert!(!ok);
    assert!(
        stderr.contains(&config.display().to_string())
            && stderr.contains("field `robot`")
            && stderr.contains("none.urdf"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

//! `exoteachd`: the control daemon.

fn main() -> std::process::ExitCode {
    eprintln!("exoteachd: not implemented yet");
    std::process::ExitCode::FAILURE
}

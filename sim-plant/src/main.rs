//! `exoteach-plant`: the simulated exoskeleton's command line.

fn main() -> std::process::ExitCode {
    eprintln!("exoteach-plant: no subcommand is implemented yet");
    std::process::ExitCode::FAILURE
}

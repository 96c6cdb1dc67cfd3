//! Connects to a running daemon and prints its status and skills:
//! `cargo run -p exoteach-client --example status -- --instance NAME [--root PATH]`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use exoteach_client::{Client, IpcSettings, Mode};

/// Prints the status of the exoteachd of an instance.
#[derive(Debug, Parser)]
struct Args {
    /// The daemon's instance.
    #[arg(long, default_value = "exoteach")]
    instance: String,
    /// The instance's iceoryx2 root path (default: the daemon's default root path).
    #[arg(long)]
    root: Option<PathBuf>,
    /// How long to wait for the daemon, ms.
    #[arg(long, default_value_t = 2000)]
    timeout_ms: u64,
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("status: {error}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &Args) -> Result<(), Box<dyn std::error::Error>> {
    let root = args
        .root
        .clone()
        .unwrap_or_else(shared_types::runtime::default_root_path);
    let settings = IpcSettings::new(&args.instance, root)?;
    let mut client = Client::builder(settings)
        .timeout(Duration::from_millis(args.timeout_ms))
        .create()?;
    let status = client.status()?;
    let mode = Mode::try_from(status.mode).map_or("unknown", Mode::name);
    println!(
        "mode {mode}, {} cycles, {} overruns",
        status.cycles, status.overruns
    );
    for skill in client.skills()? {
        println!(
            "{}: {} demonstrations, {}",
            skill.name,
            skill.demos,
            if skill.trained {
                "trained"
            } else {
                "not trained"
            }
        );
    }
    Ok(())
}

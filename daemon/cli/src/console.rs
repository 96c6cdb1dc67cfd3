//! `exoteach console`: the operator's console in the browser, a gateway to the running daemon
//! ([`exoteach_console`]) until interrupted.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use exoteach_console::{DEFAULT_LISTEN, Gateway, Settings, Token, daemon_joints};

use super::CliResult;
use super::online::{Connection, instance};

/// `exoteach console [--listen ADDR:PORT] [--token-file FILE]`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    connection: Connection,
    /// Where to serve the page; any address but loopback needs --token-file.
    #[arg(long, default_value = DEFAULT_LISTEN)]
    listen: SocketAddr,
    /// A file whose first line is the token every call must carry (16 characters or more).
    #[arg(long)]
    token_file: Option<PathBuf>,
}

/// `exoteach console`.
pub fn run(args: Args) -> CliResult {
    let connection = &args.connection;
    let (ipc, config) = instance(connection.config.as_deref(), connection.instance.as_deref())?;
    let token = args.token_file.as_deref().map(Token::read).transpose()?;
    let joints = config.as_ref().map(daemon_joints).transpose()?;
    let gateway = Gateway::start(Settings {
        ipc,
        data_dir: config.map(|config| config.data_dir),
        joints: joints.unwrap_or_default(),
        listen: args.listen,
        token,
        timeout: Duration::from_millis(connection.timeout_ms),
    })?;
    tracing::info!("the console is on http://{}", gateway.address());
    gateway.serve_until_signal()?;
    Ok(())
}

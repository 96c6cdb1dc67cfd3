//! The programs' logs: `tracing` events to standard error, filtered by `EXOTEACH_LOG` (the
//! `tracing` filter syntax, for example `warn` or `exoteachd=debug`; default `info`). Under
//! systemd (`JOURNAL_STREAM` set) lines carry no timestamp and no colour: journald adds its own.
//! The control loop never logs; everything else does through `tracing::{info, warn, error}`.

use std::io::IsTerminal;

use tracing_subscriber::EnvFilter;

/// The environment variable that sets the filter.
pub const FILTER_VARIABLE: &str = "EXOTEACH_LOG";

/// Installs the logger of this process (once; later calls do nothing). A filter that does not
/// parse falls back to `info`, and says so.
pub fn init() {
    let given = std::env::var(FILTER_VARIABLE).ok();
    let (filter, refused) = match given.as_deref().map(EnvFilter::try_new) {
        None => (EnvFilter::new("info"), None),
        Some(Ok(filter)) => (filter, None),
        Some(Err(error)) => (EnvFilter::new("info"), Some(error)),
    };
    let journald = std::env::var_os("JOURNAL_STREAM").is_some();
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(!journald && std::io::stderr().is_terminal())
        .with_target(false);
    let installed = if journald {
        builder.without_time().try_init()
    } else {
        builder.try_init()
    };
    if let (Ok(()), Some(error)) = (installed, refused) {
        tracing::warn!(
            "{FILTER_VARIABLE}={:?}: {error}; logging at info",
            given.unwrap_or_default()
        );
    }
}

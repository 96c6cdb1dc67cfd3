//! The daemon's client on blocking threads: one lane for every call, and one kept free for STOP so
//! that a long upload never delays it.

use std::sync::{Arc, Mutex, PoisonError};

use exoteach_client::Client;

use super::{ApiError, ConsoleError, Settings};

/// Which lane a call takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lane {
    /// Requests, skills, uploads, status.
    General,
    /// STOP only.
    Stop,
}

/// The two clients, each used by one blocking call at a time.
pub struct Lanes {
    general: Arc<Mutex<Client>>,
    stop: Arc<Mutex<Client>>,
}

impl Lanes {
    /// One client (a node of the instance) per lane.
    pub fn new(settings: &Settings) -> Result<Lanes, ConsoleError> {
        let client = |lane: &str| {
            Client::builder(settings.ipc.clone())
                .node_name(&format!("exoteach-console-{}-{lane}", std::process::id()))
                .timeout(settings.timeout)
                .create()
                .map(|client| Arc::new(Mutex::new(client)))
        };
        Ok(Lanes {
            general: client("calls")?,
            stop: client("stop")?,
        })
    }

    /// Runs `call` with the lane's client on a blocking thread.
    pub async fn call<T: Send + 'static>(
        &self,
        lane: Lane,
        call: impl FnOnce(&mut Client) -> Result<T, ApiError> + Send + 'static,
    ) -> Result<T, ApiError> {
        let client = Arc::clone(match lane {
            Lane::General => &self.general,
            Lane::Stop => &self.stop,
        });
        tokio::task::spawn_blocking(move || {
            let mut client = client.lock().unwrap_or_else(PoisonError::into_inner);
            call(&mut client)
        })
        .await
        .map_err(|e| {
            ApiError::new(
                axum::http::StatusCode::INTERNAL_SERVER_ERROR,
                "internal_error",
                format!("the call failed: {e}"),
            )
        })?
    }
}

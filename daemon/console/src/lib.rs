//! The operator's console: a gateway that serves a page and a JSON API and streams the status and
//! the tracking, all through the daemon's client ([`exoteach_client`]); `exoteach console` runs it.

mod api;
mod assets;
mod auth;
mod error;
mod lanes;
mod stream;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;

use exoteach_client::IpcSettings;
use exoteachd::config::DaemonConfig;
use tokio::net::TcpListener;

pub use auth::Token;
pub use error::{ApiError, ConsoleError};
pub use stream::{Decimator, FRAME_PERIOD, PlotSample, TRACE_PERIOD_NS};

/// The address `exoteach console` listens on unless told otherwise.
pub const DEFAULT_LISTEN: &str = "127.0.0.1:8090";

/// What the gateway serves and for whom.
#[derive(Debug, Clone)]
pub struct Settings {
    /// The daemon's instance.
    pub ipc: IpcSettings,
    /// The daemon's data folder (skill files are downloaded from `<data>/skills`), when known.
    pub data_dir: Option<PathBuf>,
    /// The daemon's joint names in its order (the page's labels), empty when unknown.
    pub joints: Vec<String>,
    /// Where to listen.
    pub listen: SocketAddr,
    /// The token every call must carry; required unless `listen` is a loopback address.
    pub token: Option<Token>,
    /// How long each call waits for the daemon.
    pub timeout: std::time::Duration,
}

/// The joint names of the robot the daemon of `config` drives (its URDF's, in model order).
pub fn daemon_joints(config: &DaemonConfig) -> Result<Vec<String>, ConsoleError> {
    let model =
        sim_plant::urdf::from_file(&config.robot).map_err(|source| ConsoleError::Robot {
            file: config.source.clone(),
            source,
        })?;
    Ok(model.joint_names().to_vec())
}

/// A running gateway: its address, and its stream thread and server until dropped.
pub struct Gateway {
    address: SocketAddr,
    shutdown: Option<tokio::sync::oneshot::Sender<()>>,
    server: Option<std::thread::JoinHandle<Result<(), ConsoleError>>>,
}

impl Gateway {
    /// Checks `settings`, binds and serves on a runtime of its own (two worker threads).
    pub fn start(settings: Settings) -> Result<Gateway, ConsoleError> {
        let (shutdown, stopped) = tokio::sync::oneshot::channel::<()>();
        let (bound, address) = std::sync::mpsc::channel();
        let server = std::thread::Builder::new()
            .name("console".into())
            .spawn(move || {
                let runtime = tokio::runtime::Builder::new_multi_thread()
                    .worker_threads(2)
                    .enable_all()
                    .build()
                    .map_err(|source| ConsoleError::Runtime { source })?;
                runtime.block_on(async move {
                    // Told when the gateway stops: the streams end, so that serving can.
                    let (closing, closed) = tokio::sync::watch::channel(false);
                    let listening = listen(settings, closed).await;
                    let (listener, app) = match listening {
                        Ok(ready) => ready,
                        Err(error) => {
                            let _ = bound.send(Err(error));
                            return Ok(());
                        }
                    };
                    let local = listener.local_addr().map_err(|source| ConsoleError::Bind {
                        address: None,
                        source,
                    })?;
                    let _ = bound.send(Ok(local));
                    axum::serve(listener, app)
                        .with_graceful_shutdown(async move {
                            let _ = stopped.await;
                            let _ = closing.send(true);
                        })
                        .await
                        .map_err(|source| ConsoleError::Bind {
                            address: Some(local),
                            source,
                        })
                })
            })
            .map_err(|source| ConsoleError::Runtime { source })?;
        match address.recv() {
            Ok(Ok(address)) => Ok(Gateway {
                address,
                shutdown: Some(shutdown),
                server: Some(server),
            }),
            Ok(Err(error)) => {
                let _ = server.join();
                Err(error)
            }
            Err(_) => match server.join() {
                Ok(Err(error)) => Err(error),
                _ => Err(ConsoleError::Runtime {
                    source: std::io::Error::other("the gateway's thread ended before binding"),
                }),
            },
        }
    }

    /// The address it listens on (the port chosen when asked for port 0).
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// Serves until SIGINT or SIGTERM (what `exoteach console` does), then stops.
    pub fn serve_until_signal(mut self) -> Result<(), ConsoleError> {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|source| ConsoleError::Runtime { source })?;
        let waited: std::io::Result<()> = runtime.block_on(async {
            use tokio::signal::unix::{SignalKind, signal};
            let mut terminate = signal(SignalKind::terminate())?;
            tokio::select! {
                interrupted = tokio::signal::ctrl_c() => interrupted,
                _ = terminate.recv() => Ok(()),
            }
        });
        self.stop();
        waited.map_err(|source| ConsoleError::Runtime { source })
    }

    fn stop(&mut self) {
        if let Some(shutdown) = self.shutdown.take() {
            let _ = shutdown.send(());
        }
        if let Some(server) = self.server.take() {
            let _ = server.join();
        }
    }
}

impl Drop for Gateway {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Checks the rule of `settings`, binds, and builds the app (with its stream thread); `closed`
/// turns true when the gateway stops.
async fn listen(
    settings: Settings,
    closed: tokio::sync::watch::Receiver<bool>,
) -> Result<(TcpListener, axum::Router), ConsoleError> {
    if !settings.listen.ip().is_loopback() && settings.token.is_none() {
        return Err(ConsoleError::TokenRequired {
            address: settings.listen,
        });
    }
    let listener =
        TcpListener::bind(settings.listen)
            .await
            .map_err(|source| ConsoleError::Bind {
                address: Some(settings.listen),
                source,
            })?;
    let lanes = lanes::Lanes::new(&settings)?;
    let frames = stream::Frames::start(&settings)?;
    let state = Arc::new(api::State {
        lanes,
        frames,
        closed,
        token: settings.token,
        data_dir: settings.data_dir,
    });
    Ok((listener, api::router(state)))
}

//! The client: a node on the daemon's instance, its requests, skills and status.

use std::time::{Duration, Instant};

use shared_types::ipc::{ControlService, DemosClient, DemosService, Ipc, IpcError, IpcSettings};
use shared_types::time::monotonic_ns;
use shared_types::{ControlRequest, ControlResponse, DaemonStatus, Request, ResponseCode};

use super::exchange::{Control, Exchange};
use super::streams::{StatusStream, Tracking};
use super::{ClientError, SkillInfo};

/// How long a client waits for an answer unless told otherwise.
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(2);
/// How long a blocking call sleeps between two looks for an answer.
pub(crate) const POLL: Duration = Duration::from_micros(200);

/// Sets up a [`Client`]: `Client::builder(settings).timeout(..).node_name(..).create()`.
#[derive(Debug, Clone)]
pub struct ClientBuilder {
    settings: IpcSettings,
    node_name: Option<String>,
    timeout: Duration,
}

impl ClientBuilder {
    /// A client of the daemon of the instance `settings`, with the default timeout.
    pub fn new(settings: IpcSettings) -> Self {
        ClientBuilder {
            settings,
            node_name: None,
            timeout: DEFAULT_TIMEOUT,
        }
    }

    /// The node's name (default `exoteach-client-<pid>`).
    pub fn node_name(mut self, name: &str) -> Self {
        self.node_name = Some(name.to_owned());
        self
    }

    /// How long each blocking call waits for the daemon (at least 1 ms).
    pub fn timeout(mut self, timeout: Duration) -> Self {
        self.timeout = timeout.max(Duration::from_millis(1));
        self
    }

    /// Creates the client's node; the daemon's services are opened when first used.
    pub fn create(self) -> Result<Client, ClientError> {
        let name = self
            .node_name
            .unwrap_or_else(|| format!("exoteach-client-{}", std::process::id()));
        let ipc = Ipc::new(&self.settings, &name)?;
        Ok(Client {
            control: None,
            demos: None,
            timeout: self.timeout,
            seq: 0,
            uploads: 0,
            node: Node(Some(ipc)),
        })
    }
}

/// A client of one daemon. It is `Send`: ports are made per call (or handed out, see
/// [`Client::tracking`]), so it can move between threads, for example into `spawn_blocking`.
#[derive(Debug)]
pub struct Client {
    control: Option<ControlService>,
    demos: Option<DemosService>,
    timeout: Duration,
    seq: u64,
    uploads: u64,
    // Last: fields drop in order, so the services above are gone before the node closes.
    node: Node,
}

/// The client's node. Dropping it closes the node and, when no other process of the instance is
/// left (a client run with no daemon), removes the file iceoryx2 would leave ([`Ipc::close`]).
#[derive(Debug)]
struct Node(Option<Ipc>);

impl std::ops::Deref for Node {
    type Target = Ipc;

    fn deref(&self) -> &Ipc {
        // Only `drop` takes the node out.
        self.0.as_ref().expect("the client's node lives until drop")
    }
}

impl Drop for Node {
    fn drop(&mut self) {
        if let Some(ipc) = self.0.take() {
            ipc.close();
        }
    }
}

/// A request sent with [`Client::send`], awaiting its answer.
pub struct PendingAnswer(Exchange<Control>);

impl PendingAnswer {
    /// The answer, whatever its code, if it arrived; does not wait.
    pub fn poll(&mut self) -> Result<Option<ControlResponse>, ClientError> {
        self.0.poll()
    }
}

impl Client {
    /// The builder of a client of the instance `settings`.
    pub fn builder(settings: IpcSettings) -> ClientBuilder {
        ClientBuilder::new(settings)
    }

    /// The instance.
    pub fn settings(&self) -> &IpcSettings {
        self.node.settings()
    }

    /// The client's node, for other services of the instance (the sim's plant ports).
    pub fn node(&self) -> &Ipc {
        &self.node
    }

    /// How long blocking calls wait.
    pub fn timeout(&self) -> Duration {
        self.timeout
    }

    /// The error for the missing `service`, or `error` itself.
    pub(crate) fn open_error(&self, service: &'static str, error: IpcError) -> ClientError {
        match error {
            IpcError::DoesNotExist { .. } => ClientError::NoDaemon {
                instance: self.settings().instance().to_owned(),
                root: self.settings().root_path().to_path_buf(),
                service,
            },
            other => other.into(),
        }
    }

    /// The error for `what` not arriving within the timeout.
    pub(crate) fn timed_out(&self, what: &'static str) -> ClientError {
        ClientError::Timeout {
            instance: self.settings().instance().to_owned(),
            root: self.settings().root_path().to_path_buf(),
            what,
            timeout: self.timeout,
        }
    }

    /// Polls `poll` every [`POLL`] until it yields, or fails with a timeout naming `what`.
    pub(crate) fn wait<T>(
        &self,
        what: &'static str,
        mut poll: impl FnMut() -> Result<Option<T>, ClientError>,
    ) -> Result<T, ClientError> {
        let deadline = Instant::now() + self.timeout;
        loop {
            if let Some(value) = poll()? {
                return Ok(value);
            }
            if Instant::now() > deadline {
                return Err(self.timed_out(what));
            }
            std::thread::sleep(POLL);
        }
    }

    /// A client port of the `demos` service (the service is opened on first use).
    pub(crate) fn demos_port(&mut self) -> Result<DemosClient, ClientError> {
        let service = match self.demos.take() {
            Some(service) => service,
            None => self
                .node
                .open_demos()
                .map_err(|e| self.open_error("demos", e))?,
        };
        let port = service.client();
        self.demos = Some(service);
        Ok(port?)
    }

    /// A new upload id: the process, the clock and the client's count of uploads.
    pub(crate) fn next_upload_id(&mut self) -> u64 {
        self.uploads += 1;
        (u64::from(std::process::id()) << 32) ^ (monotonic_ns() & 0xffff_ffff) ^ self.uploads
    }

    /// Sends `request` without waiting; [`PendingAnswer::poll`] gives its answer.
    pub fn send(&mut self, request: &Request<'_>) -> Result<PendingAnswer, ClientError> {
        let message = ControlRequest::encode(self.seq + 1, monotonic_ns(), request)
            .map_err(ClientError::Invalid)?;
        let service = match self.control.take() {
            Some(service) => service,
            None => self
                .node
                .open_control()
                .map_err(|e| self.open_error("control", e))?,
        };
        let port = service.client();
        self.control = Some(service);
        let port = port?;
        self.seq += 1;
        Ok(PendingAnswer(Exchange::start(port, message)?))
    }

    /// Sends `request` and waits for its answer, whatever its code.
    pub fn ask(&mut self, request: &Request<'_>) -> Result<ControlResponse, ClientError> {
        let mut pending = self.send(request)?;
        self.wait("answer", || pending.poll())
    }

    /// Sends `request` and waits for its answer: [`ClientError::Refused`] unless it is `Ok`.
    pub fn request(&mut self, request: &Request<'_>) -> Result<ControlResponse, ClientError> {
        let response = self.ask(request)?;
        refused(request, &response)?;
        Ok(response)
    }

    /// The daemon's skills, in its order.
    pub fn skills(&mut self) -> Result<Vec<SkillInfo>, ClientError> {
        let mut skills = Vec::new();
        for index in 0.. {
            let request = Request::SkillInfo { index };
            match SkillInfo::from_response(&request, &self.ask(&request)?)? {
                Some(skill) => skills.push(skill),
                None => break,
            }
        }
        Ok(skills)
    }

    /// The daemon's newest status (it publishes one about every 20 ms).
    pub fn status(&self) -> Result<DaemonStatus, ClientError> {
        self.status_stream()?.after(self, 0)
    }

    /// A subscription to the daemon's status (a port: use it on the thread that made it).
    pub fn status_stream(&self) -> Result<StatusStream, ClientError> {
        let subscriber = self
            .node
            .open_status()
            .and_then(|service| service.subscriber())
            .map_err(|e| self.open_error("status", e))?;
        Ok(StatusStream::new(subscriber))
    }

    /// A subscription to the tracking samples, one per control cycle from now on (a port: use it
    /// on the thread that made it).
    pub fn tracking(&self) -> Result<Tracking, ClientError> {
        let subscriber = self
            .node
            .open_tracking()
            .and_then(|service| service.subscriber())
            .map_err(|e| self.open_error("tracking", e))?;
        Ok(Tracking::new(subscriber))
    }
}

/// [`ClientError::Refused`] for an answer to `request` that is not `Ok`.
pub fn refused(request: &Request<'_>, response: &ControlResponse) -> Result<(), ClientError> {
    let code = response
        .response_code()
        .map_err(|error| ClientError::InvalidAnswer {
            what: "control response",
            error,
        })?;
    if code == ResponseCode::Ok {
        return Ok(());
    }
    Err(ClientError::Refused {
        request: request.kind(),
        code,
        reason: response.reason_text().unwrap_or("").to_owned(),
    })
}

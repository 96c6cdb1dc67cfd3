//! The client: a node on the daemon's instance, its requests, skills and status.

use std::time::{Duration, Instant};

use shared_types::ipc::{
    ControlClient, ControlService, DemosClient, DemosService, Ipc, IpcError, IpcSettings,
};
use shared_types::time::monotonic_ns;
use shared_types::{ControlRequest, ControlResponse, DaemonStatus, Request, ResponseCode};

use super::error::invalid_answer;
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
            uploads: 0,
            node: Node(Some(ipc)),
        })
    }
}

/// A client of one daemon. It is `Send` (for example into `spawn_blocking`): it keeps no port,
/// but makes one per call or hands one out ([`Client::requester`], [`Client::tracking`]).
#[derive(Debug)]
pub struct Client {
    control: Option<ControlService>,
    demos: Option<DemosService>,
    timeout: Duration,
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

/// Control requests over one port, from the thread that made it (not `Send`): for many
/// requests in a row, without the port per call that [`Client::ask`] makes.
pub struct Requester {
    port: ControlClient,
    seq: u64,
    timeout: Duration,
    settings: IpcSettings,
}

/// A request sent with [`Requester::send`], awaiting its answer.
pub struct PendingAnswer<'p>(Exchange<'p, Control>);

impl PendingAnswer<'_> {
    /// The answer, whatever its code, if it arrived; does not wait.
    pub fn poll(&mut self) -> Result<Option<ControlResponse>, ClientError> {
        self.0.poll()
    }
}

impl Requester {
    /// Sends `request` without waiting; [`PendingAnswer::poll`] gives its answer.
    pub fn send(&mut self, request: &Request<'_>) -> Result<PendingAnswer<'_>, ClientError> {
        let message = ControlRequest::encode(self.seq + 1, monotonic_ns(), request)
            .map_err(ClientError::Invalid)?;
        self.seq += 1;
        Ok(PendingAnswer(Exchange::start(&self.port, message)?))
    }

    /// Sends `request` and waits for its answer, whatever its code.
    pub fn ask(&mut self, request: &Request<'_>) -> Result<ControlResponse, ClientError> {
        let (settings, timeout) = (self.settings.clone(), self.timeout);
        let mut pending = self.send(request)?;
        wait(&settings, timeout, "answer", || pending.poll())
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
}

/// Polls `poll` every [`POLL`] until it yields, or fails after `timeout` naming `what`.
pub(crate) fn wait<T>(
    settings: &IpcSettings,
    timeout: Duration,
    what: &'static str,
    mut poll: impl FnMut() -> Result<Option<T>, ClientError>,
) -> Result<T, ClientError> {
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(value) = poll()? {
            return Ok(value);
        }
        if Instant::now() > deadline {
            return Err(ClientError::Timeout {
                instance: settings.instance().to_owned(),
                root: settings.root_path().to_path_buf(),
                what,
                timeout,
            });
        }
        std::thread::sleep(POLL);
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
    fn open_error(&self, service: &'static str, error: IpcError) -> ClientError {
        match error {
            IpcError::DoesNotExist { .. } => ClientError::NoDaemon {
                instance: self.settings().instance().to_owned(),
                root: self.settings().root_path().to_path_buf(),
                service,
            },
            other => other.into(),
        }
    }

    /// The service `name`, opened with `open` on the client's node.
    fn open<S>(
        &self,
        name: &'static str,
        open: fn(&Ipc) -> Result<S, IpcError>,
    ) -> Result<S, ClientError> {
        open(&self.node).map_err(|e| self.open_error(name, e))
    }

    /// A client port of the `demos` service (the service is opened on first use).
    pub(crate) fn demos_port(&mut self) -> Result<DemosClient, ClientError> {
        let service = match self.demos.take() {
            Some(service) => service,
            None => self.open("demos", Ipc::open_demos)?,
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

    /// A [`Requester`]: a port of its own for many requests from this thread.
    pub fn requester(&mut self) -> Result<Requester, ClientError> {
        let service = match self.control.take() {
            Some(service) => service,
            None => self.open("control", Ipc::open_control)?,
        };
        let port = service.client();
        self.control = Some(service);
        Ok(Requester {
            port: port?,
            seq: 0,
            timeout: self.timeout,
            settings: self.settings().clone(),
        })
    }

    /// Sends `request` and waits for its answer, whatever its code.
    pub fn ask(&mut self, request: &Request<'_>) -> Result<ControlResponse, ClientError> {
        self.requester()?.ask(request)
    }

    /// Sends `request` and waits for its answer: [`ClientError::Refused`] unless it is `Ok`.
    pub fn request(&mut self, request: &Request<'_>) -> Result<ControlResponse, ClientError> {
        self.requester()?.request(request)
    }

    /// The daemon's skills, in its order.
    pub fn skills(&mut self) -> Result<Vec<SkillInfo>, ClientError> {
        self.requester()?.skills()
    }

    /// The daemon's newest status (it publishes one about every 20 ms).
    pub fn status(&self) -> Result<DaemonStatus, ClientError> {
        self.status_stream()?.after(self, 0)
    }

    /// A subscription to the daemon's status (a port: use it on the thread that made it).
    pub fn status_stream(&self) -> Result<StatusStream, ClientError> {
        let subscriber = self.open("status", Ipc::open_status)?.subscriber()?;
        Ok(StatusStream::new(subscriber))
    }

    /// A subscription to the tracking samples, one per control cycle from now on (a port: use it
    /// on the thread that made it).
    pub fn tracking(&self) -> Result<Tracking, ClientError> {
        let subscriber = self.open("tracking", Ipc::open_tracking)?.subscriber()?;
        Ok(Tracking::new(subscriber))
    }
}

/// [`ClientError::Refused`] for an answer to `request` that is not `Ok`.
pub fn refused(request: &Request<'_>, response: &ControlResponse) -> Result<(), ClientError> {
    let code = response
        .response_code()
        .map_err(invalid_answer("control response"))?;
    if code == ResponseCode::Ok {
        return Ok(());
    }
    Err(ClientError::Refused {
        request: request.kind(),
        code,
        reason: response.reason_text().unwrap_or("").to_owned(),
    })
}

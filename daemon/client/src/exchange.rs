//! The one rule of both request-response services (`control` and `demos`): a request that reached
//! no server is sent again, one that reached a server never is, and an answer to anything but
//! this request is skipped.

use std::time::{Duration, Instant};

use shared_types::ipc::{
    Checked, ControlClient, ControlPending, DemosClient, DemosPending, IpcError,
};
use shared_types::{ControlRequest, ControlResponse, DemoAck, DemoChunk};

use super::ClientError;

/// How long a request that reached no server waits before it is sent again.
pub const RESEND_AFTER: Duration = Duration::from_millis(5);

/// A request-response service of the daemon, as [`Exchange`] uses it.
pub(crate) trait Service {
    /// What the client sends.
    type Request: Copy;
    /// What the daemon answers.
    type Response: Copy;
    /// The client's port.
    type Port;
    /// A sent request awaiting its answer.
    type Pending;
    /// The answer's name in errors.
    const ANSWER: &'static str;

    /// Sends `request` on `port`.
    fn send(port: &Self::Port, request: &Self::Request) -> Result<Self::Pending, IpcError>;
    /// The next answer to `pending`, validated.
    fn receive(pending: &Self::Pending) -> Result<Option<Checked<Self::Response>>, IpcError>;
    /// Whether a server holds the request (false once it let go of it, or when none got it).
    fn is_connected(pending: &Self::Pending) -> bool;
    /// Whether `response` answers `request` (and not a request of someone else).
    fn answers(request: &Self::Request, response: &Self::Response) -> bool;
}

/// The `control` service: [`ControlResponse::request_seq`] names the request answered.
pub(crate) struct Control;

impl Service for Control {
    type Request = ControlRequest;
    type Response = ControlResponse;
    type Port = ControlClient;
    type Pending = ControlPending;
    const ANSWER: &'static str = "control response";

    fn send(port: &ControlClient, request: &ControlRequest) -> Result<ControlPending, IpcError> {
        port.send(request)
    }
    fn receive(pending: &ControlPending) -> Result<Option<Checked<ControlResponse>>, IpcError> {
        pending.receive()
    }
    fn is_connected(pending: &ControlPending) -> bool {
        pending.is_connected()
    }
    fn answers(request: &ControlRequest, response: &ControlResponse) -> bool {
        response.request_seq == request.seq
    }
}

/// The `demos` service: an ack names its upload and chunk.
pub(crate) struct Demos;

impl Service for Demos {
    type Request = DemoChunk;
    type Response = DemoAck;
    type Port = DemosClient;
    type Pending = DemosPending;
    const ANSWER: &'static str = "upload ack";

    fn send(port: &DemosClient, request: &DemoChunk) -> Result<DemosPending, IpcError> {
        port.send(request)
    }
    fn receive(pending: &DemosPending) -> Result<Option<Checked<DemoAck>>, IpcError> {
        pending.receive()
    }
    fn is_connected(pending: &DemosPending) -> bool {
        pending.is_connected()
    }
    fn answers(request: &DemoChunk, response: &DemoAck) -> bool {
        response.upload_id == request.upload_id && response.chunk_index == request.chunk_index
    }
}

/// One request on its way: sent, resent while no server holds it, until its own answer arrives.
pub(crate) struct Exchange<S: Service> {
    port: S::Port,
    request: S::Request,
    pending: S::Pending,
    sent: Instant,
    reached: bool,
}

impl<S: Service> Exchange<S> {
    /// Sends `request` on `port`.
    pub(crate) fn start(port: S::Port, request: S::Request) -> Result<Self, ClientError> {
        let pending = S::send(&port, &request)?;
        Ok(Exchange {
            port,
            request,
            pending,
            sent: Instant::now(),
            reached: false,
        })
    }

    /// The answer if it arrived; resends the request if no server holds it (without waiting).
    pub(crate) fn poll(&mut self) -> Result<Option<S::Response>, ClientError> {
        // Read before receiving: a server answers before it lets go of a request, so an answer
        // given before this reading is received below.
        self.reached |= S::is_connected(&self.pending);
        while let Some(answer) = S::receive(&self.pending)? {
            let answer = answer.map_err(|error| ClientError::InvalidAnswer {
                what: S::ANSWER,
                error,
            })?;
            if S::answers(&self.request, &answer) {
                return Ok(Some(answer));
            }
        }
        if !self.reached && self.sent.elapsed() >= RESEND_AFTER {
            self.pending = S::send(&self.port, &self.request)?;
            self.sent = Instant::now();
        }
        Ok(None)
    }

    /// The port, for the next request.
    pub(crate) fn into_port(self) -> S::Port {
        self.port
    }
}

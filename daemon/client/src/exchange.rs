//! The one rule of both request-response services (`control` and `demos`): a request that reached
//! no server is sent again, one that reached a server never is, and an answer to anything but
//! this request is skipped.

use std::time::{Duration, Instant};

use shared_types::ipc::{
    Checked, ControlClient, ControlPending, DemosClient, DemosPending, IpcError,
};
use shared_types::{ControlRequest, ControlResponse, DemoAck, DemoChunk};

use super::ClientError;
use super::error::invalid_answer;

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

/// Declares a [`Service`]: its types, the answer's name and whether a response answers a request.
macro_rules! service {
    ($(#[$doc:meta])* $name:ident: $request:ty => $response:ty, $port:ty, $pending:ty, $answer:literal,
     |$req:ident, $resp:ident| $answers:expr) => {
        $(#[$doc])*
        pub(crate) struct $name;

        impl Service for $name {
            type Request = $request;
            type Response = $response;
            type Port = $port;
            type Pending = $pending;
            const ANSWER: &'static str = $answer;

            fn send(port: &$port, request: &$request) -> Result<$pending, IpcError> {
                port.send(request)
            }
            fn receive(pending: &$pending) -> Result<Option<Checked<$response>>, IpcError> {
                pending.receive()
            }
            fn is_connected(pending: &$pending) -> bool {
                pending.is_connected()
            }
            fn answers($req: &$request, $resp: &$response) -> bool {
                $answers
            }
        }
    };
}

service!(
    /// The `control` service: [`ControlResponse::request_seq`] names the request answered.
    Control: ControlRequest => ControlResponse, ControlClient, ControlPending, "control response",
    |request, response| response.request_seq == request.seq
);
service!(
    /// The `demos` service: an ack names its upload and chunk.
    Demos: DemoChunk => DemoAck, DemosClient, DemosPending, "upload ack",
    |request, response| {
        response.upload_id == request.upload_id && response.chunk_index == request.chunk_index
    }
);

/// One request on its way: sent, resent while no server holds it, until its own answer arrives.
pub(crate) struct Exchange<'p, S: Service> {
    port: &'p S::Port,
    request: S::Request,
    pending: S::Pending,
    sent: Instant,
    reached: bool,
}

impl<'p, S: Service> Exchange<'p, S> {
    /// Sends `request` on `port`.
    pub(crate) fn start(port: &'p S::Port, request: S::Request) -> Result<Self, ClientError> {
        let pending = S::send(port, &request)?;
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
            let answer = answer.map_err(invalid_answer(S::ANSWER))?;
            if S::answers(&self.request, &answer) {
                return Ok(Some(answer));
            }
        }
        if !self.reached && self.sent.elapsed() >= RESEND_AFTER {
            self.pending = S::send(self.port, &self.request)?;
            self.sent = Instant::now();
        }
        Ok(None)
    }
}

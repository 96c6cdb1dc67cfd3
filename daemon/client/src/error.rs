//! Why a call of the client failed.

use std::path::PathBuf;
use std::time::Duration;

use shared_types::ipc::IpcError;
use shared_types::{RequestKind, ResponseCode, ValidationError};

/// A failed call; each message names the instance, the request or the rule broken.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ClientError {
    /// A service of the daemon does not exist on the instance: no daemon runs there.
    #[error(
        "no exoteachd runs instance {instance:?} (root {}): its {service} service does not exist (is it running?)",
        root.display()
    )]
    NoDaemon {
        /// The instance.
        instance: String,
        /// Its root path.
        root: PathBuf,
        /// The service looked for (`control`, `demos`, `status`, `tracking`).
        service: &'static str,
    },
    /// The daemon did not answer within the timeout.
    #[error(
        "no exoteachd answers on instance {instance:?} (root {}): no {what} within {} ms",
        root.display(),
        timeout.as_millis()
    )]
    Timeout {
        /// The instance.
        instance: String,
        /// Its root path.
        root: PathBuf,
        /// What was awaited (`answer`, `status`).
        what: &'static str,
        /// How long the client waited.
        timeout: Duration,
    },
    /// The daemon refused a request.
    #[error("{request} {code}: {reason}")]
    Refused {
        /// The request refused.
        request: RequestKind,
        /// The daemon's code.
        code: ResponseCode,
        /// The daemon's reason.
        reason: String,
    },
    /// The daemon refused a chunk of an upload; nothing of the demonstration is stored.
    #[error("upload refused ({code}): {reason}")]
    UploadRefused {
        /// The daemon's code.
        code: ResponseCode,
        /// The daemon's reason.
        reason: String,
    },
    /// What the client was asked to send breaks a rule of the wire (a skill name, a sample).
    #[error(transparent)]
    Invalid(ValidationError),
    /// A message the daemon sent breaks a rule of the wire.
    #[error("{what} from the daemon: {error}")]
    InvalidAnswer {
        /// Which message.
        what: &'static str,
        /// The rule broken.
        error: ValidationError,
    },
    /// Any other shared-memory failure.
    #[error(transparent)]
    Ipc(#[from] IpcError),
}

impl ClientError {
    /// Whether the daemon's services do not exist (yet): worth waiting for a daemon starting up.
    pub fn is_no_daemon(&self) -> bool {
        matches!(self, ClientError::NoDaemon { .. })
    }
}

/// [`ClientError::InvalidAnswer`] for the daemon's message `what`.
pub(crate) fn invalid_answer(what: &'static str) -> impl Fn(ValidationError) -> ClientError {
    move |error| ClientError::InvalidAnswer { what, error }
}

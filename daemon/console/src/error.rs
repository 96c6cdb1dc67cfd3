//! Why the gateway cannot start, and the answer of a failed call.

use std::net::SocketAddr;
use std::path::PathBuf;

use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use exoteach_client::{ClientError, ResponseCode};

/// The gateway cannot start.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConsoleError {
    /// Anything but loopback would let the network in without a token.
    #[error(
        "listening on {address} (not a loopback address) needs --token-file FILE: every call must then carry its token"
    )]
    TokenRequired {
        /// The address asked for.
        address: SocketAddr,
    },
    /// The token file cannot be used.
    #[error("{}: {rule}", file.display())]
    TokenFile {
        /// The file.
        file: PathBuf,
        /// What is wrong with it.
        rule: String,
    },
    /// The address cannot be bound (or serving on it failed).
    #[error("listening on {}: {source}", address.map_or_else(|| "?".into(), |a| a.to_string()))]
    Bind {
        /// The address.
        address: Option<SocketAddr>,
        /// Why.
        source: std::io::Error,
    },
    /// The runtime or a thread of the gateway cannot be started.
    #[error("the gateway's runtime: {source}")]
    Runtime {
        /// Why.
        source: std::io::Error,
    },
    /// The daemon's client cannot be created.
    #[error(transparent)]
    Client(#[from] ClientError),
    /// The robot of the daemon's configuration cannot be read.
    #[error("{}: field `robot`: {source}", file.display())]
    Robot {
        /// The configuration file.
        file: PathBuf,
        /// Why.
        source: sim_plant::urdf::UrdfError,
    },
}

/// A failed call: an HTTP status and a JSON body `{"error": code, "reason": text}`.
#[derive(Debug, Clone, PartialEq)]
pub struct ApiError {
    /// The HTTP status.
    pub status: StatusCode,
    /// A short code: the daemon's (`not_found`, `refused`, ...) or the gateway's.
    pub code: String,
    /// Why, in words.
    pub reason: String,
}

impl ApiError {
    /// An error of the gateway's own.
    pub fn new(status: StatusCode, code: &str, reason: impl Into<String>) -> ApiError {
        ApiError {
            status,
            code: code.to_owned(),
            reason: reason.into(),
        }
    }

    /// A request the gateway refuses before the daemon sees it (400).
    pub fn bad_request(reason: impl Into<String>) -> ApiError {
        ApiError::new(StatusCode::BAD_REQUEST, "bad_request", reason)
    }
}

/// The HTTP status of the daemon's refusal `code`: 4xx for anything the request did.
fn refusal_status(code: ResponseCode) -> StatusCode {
    match code {
        ResponseCode::NotFound => StatusCode::NOT_FOUND,
        ResponseCode::Refused | ResponseCode::Busy => StatusCode::CONFLICT,
        ResponseCode::InternalError => StatusCode::INTERNAL_SERVER_ERROR,
        _ => StatusCode::UNPROCESSABLE_ENTITY,
    }
}

impl From<ClientError> for ApiError {
    fn from(error: ClientError) -> ApiError {
        let reason = error.to_string();
        match error {
            ClientError::Refused { code, reason, .. }
            | ClientError::UploadRefused { code, reason } => ApiError {
                status: refusal_status(code),
                code: code.to_string(),
                reason,
            },
            ClientError::NoDaemon { .. } | ClientError::Timeout { .. } => {
                ApiError::new(StatusCode::SERVICE_UNAVAILABLE, "no_daemon", reason)
            }
            ClientError::Invalid(_) => ApiError::bad_request(reason),
            _ => ApiError::new(StatusCode::BAD_GATEWAY, "daemon_error", reason),
        }
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let body = serde_json::json!({ "error": self.code, "reason": self.reason });
        (self.status, axum::Json(body)).into_response()
    }
}

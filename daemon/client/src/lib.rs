//! A client of a running `exoteachd` (requests, uploads, status, tracking): blocking calls with
//! explicit timeouts, and a [`Client`] that is `Send` (from async code, use `spawn_blocking`).
//! `cargo run -p exoteach-client --example status -- --instance NAME` shows the calls.

mod client;
mod document;
mod error;
mod exchange;
mod streams;
mod upload;

pub use client::{Client, ClientBuilder, DEFAULT_TIMEOUT, PendingAnswer, Requester, refused};
pub use document::{code_name, follow_text, skill_json, status_json};
pub use error::ClientError;
pub use exchange::RESEND_AFTER;
pub use shared_types::ipc::IpcSettings;
pub use shared_types::{
    ControlResponse, DaemonStatus, Mode, PlayOptions, Request, ResponseCode, TrackingSample,
    TrainingState,
};
pub use streams::{StatusStream, Tracking};
pub use upload::Demonstration;

/// One of the daemon's skills, as `skill_info` tells it.
#[derive(Debug, Clone, PartialEq)]
pub struct SkillInfo {
    /// The skill's name.
    pub name: String,
    /// Demonstrations stored.
    pub demos: u32,
    /// Whether it is trained.
    pub trained: bool,
    /// The trained trajectory's duration, s (0 when not trained).
    pub duration_s: f64,
}

impl SkillInfo {
    /// The skill in the answer to a `skill_info` request; `None` past the last skill.
    pub fn from_response(
        request: &Request<'_>,
        response: &ControlResponse,
    ) -> Result<Option<SkillInfo>, ClientError> {
        let invalid = error::invalid_answer("control response");
        match response.response_code().map_err(&invalid)? {
            ResponseCode::Ok => Ok(Some(SkillInfo {
                name: response.skill_name().map_err(&invalid)?.to_owned(),
                demos: response.skill_demos,
                trained: response.skill_trained == 1,
                duration_s: response.value,
            })),
            ResponseCode::NotFound => Ok(None),
            _ => refused(request, response).map(|()| None),
        }
    }
}

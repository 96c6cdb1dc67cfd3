//! The routes: the page, the login, the JSON API and the stream. Every call but the page's and
//! the login's carries the token (when the gateway has one); every POST comes from the page's own
//! origin. A refused or malformed call answers 4xx with the reason and changes nothing.

use std::convert::Infallible;
use std::path::PathBuf;
use std::sync::Arc;

use axum::Router;
use axum::body::Bytes;
use axum::extract::{DefaultBodyLimit, Path, Request as HttpRequest, State as Extract};
use axum::http::{HeaderMap, Method, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Json, Response};
use axum::routing::{get, post};
use exoteach_client::{Client, ControlResponse, Mode, Request, code_name, skill_json, status_json};
use exoteach_learn::demo::Demo;
use futures_util::Stream;
use serde::Deserialize;
use serde::de::DeserializeOwned;
use serde_json::{Value, json};
use shared_types::{PLAY_SPEED_MAX, PLAY_SPEED_MIN, SKILL_NAME_CAP};
use tokio::sync::broadcast::error::RecvError;

use super::auth::{check_origin, check_token};
use super::lanes::{Lane, Lanes};
use super::stream::Frames;
use super::{ApiError, Token, assets};

/// The largest request body taken (a demonstration CSV of the longest allowed recording).
const BODY_LIMIT: usize = 32 << 20;

/// What every handler shares.
pub struct State {
    /// The daemon's client.
    pub lanes: Lanes,
    /// The live stream.
    pub frames: Frames,
    /// True once the gateway stops (every stream then ends).
    pub closed: tokio::sync::watch::Receiver<bool>,
    /// The token, when one is required.
    pub token: Option<Token>,
    /// The daemon's data folder, when known.
    pub data_dir: Option<PathBuf>,
}

type Shared = Arc<State>;
type Answer = Result<Json<Value>, ApiError>;

/// The gateway's routes.
pub fn router(state: Shared) -> Router {
    let api = Router::new()
        .route("/api/status", get(status))
        .route("/api/skills", get(skills))
        .route("/api/skills/{name}", get(download))
        .route("/api/skills/{name}/demos", post(upload))
        .route("/api/hold", post(hold))
        .route("/api/stop", post(stop))
        .route("/api/reset", post(reset))
        .route("/api/teach", post(teach))
        .route("/api/teach-stop", post(teach_stop))
        .route("/api/train", post(train))
        .route("/api/play", post(play))
        .route("/api/stream", get(stream))
        .route_layer(middleware::from_fn_with_state(Arc::clone(&state), guard));
    Router::new()
        .route("/", get(assets::index))
        .route("/app.js", get(assets::script))
        .route("/app.css", get(assets::style))
        .route("/api/login", post(login))
        .merge(api)
        .fallback(not_found)
        .layer(DefaultBodyLimit::max(BODY_LIMIT))
        .with_state(state)
}

/// The token on every API call, the origin on every one that may change something.
async fn guard(Extract(state): Extract<Shared>, request: HttpRequest, next: Next) -> Response {
    let checked =
        check_token(state.token.as_ref(), request.headers()).and_then(|()| {
            match *request.method() {
                Method::GET | Method::HEAD => Ok(()),
                _ => check_origin(request.headers()),
            }
        });
    match checked {
        Ok(()) => next.run(request).await,
        Err(error) => error.into_response(),
    }
}

async fn not_found() -> ApiError {
    ApiError::new(StatusCode::NOT_FOUND, "not_found", "no such page or call")
}

/// `POST /api/login` `{"token": ..}`: sets the HttpOnly cookie that the page's calls carry.
async fn login(Extract(state): Extract<Shared>, headers: HeaderMap, body: Bytes) -> Response {
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Login {
        token: String,
    }
    let result = check_origin(&headers).and_then(|()| parse::<Login>(&body));
    let login = match result {
        Ok(login) => login,
        Err(error) => return error.into_response(),
    };
    match &state.token {
        None => Json(json!({ "token_required": false })).into_response(),
        Some(token) if token.matches(&login.token) => (
            [(header::SET_COOKIE, token.cookie())],
            Json(json!({ "token_required": true })),
        )
            .into_response(),
        Some(_) => {
            ApiError::new(StatusCode::UNAUTHORIZED, "unauthorized", "wrong token").into_response()
        }
    }
}

/// A JSON body of type `T` (fields unknown to it are refused).
fn parse<T: DeserializeOwned>(body: &Bytes) -> Result<T, ApiError> {
    serde_json::from_slice(body).map_err(|e| {
        ApiError::bad_request(format!("the request body is not the JSON expected: {e}"))
    })
}

/// An empty body or `{}`: the calls that take no argument refuse anything else.
fn no_arguments(body: &Bytes) -> Result<(), ApiError> {
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Nothing {}
    if body.iter().all(u8::is_ascii_whitespace) {
        return Ok(());
    }
    parse::<Nothing>(body).map(|Nothing {}| ())
}

/// The skill naming rule, checked before anything is sent or read.
fn skill_name(name: &str) -> Result<(), ApiError> {
    shared_types::text::check_skill_name(name, SKILL_NAME_CAP, "skill")
        .map_err(|e| ApiError::bad_request(e.to_string()))
}

/// The daemon's answer to a request that changes the mode: the mode and its reason.
fn mode_answer(response: &ControlResponse) -> Value {
    json!({
        "mode": code_name::<Mode>(response.mode, "unknown"),
        "reason": response.reason_text().unwrap_or(""),
    })
}

/// A mode request that takes no argument.
async fn plain(state: &State, body: &Bytes, request: Request<'static>) -> Answer {
    no_arguments(body)?;
    let response = state
        .lanes
        .call(Lane::General, move |client| Ok(client.request(&request)?))
        .await?;
    Ok(Json(mode_answer(&response)))
}

async fn hold(Extract(state): Extract<Shared>, body: Bytes) -> Answer {
    plain(&state, &body, Request::Hold).await
}

/// STOP takes its own lane (it never waits behind another call) and no body: whatever a client
/// sends with it, it stops.
async fn stop(Extract(state): Extract<Shared>) -> Answer {
    let response = state
        .lanes
        .call(Lane::Stop, |client| Ok(client.request(&Request::Stop)?))
        .await?;
    Ok(Json(mode_answer(&response)))
}

async fn reset(Extract(state): Extract<Shared>, body: Bytes) -> Answer {
    plain(&state, &body, Request::Reset).await
}

async fn teach_stop(Extract(state): Extract<Shared>, body: Bytes) -> Answer {
    plain(&state, &body, Request::TeachStop).await
}

/// `{"skill": ..}`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SkillBody {
    skill: String,
}

/// A request about the skill the body names.
async fn about_skill(state: &State, body: &Bytes, request: fn(&str) -> Request<'_>) -> Answer {
    let SkillBody { skill } = parse(body)?;
    skill_name(&skill)?;
    let response = state
        .lanes
        .call(Lane::General, move |client| {
            Ok(client.request(&request(&skill))?)
        })
        .await?;
    Ok(Json(mode_answer(&response)))
}

async fn teach(Extract(state): Extract<Shared>, body: Bytes) -> Answer {
    about_skill(&state, &body, |skill| Request::Teach { skill }).await
}

async fn train(Extract(state): Extract<Shared>, body: Bytes) -> Answer {
    about_skill(&state, &body, |skill| Request::Train { skill }).await
}

/// `{"skill": .., "speed": ..}` (speed 1 unless given).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PlayBody {
    skill: String,
    #[serde(default = "taught_speed")]
    speed: f64,
}

fn taught_speed() -> f64 {
    1.0
}

async fn play(Extract(state): Extract<Shared>, body: Bytes) -> Answer {
    let PlayBody { skill, speed } = parse(&body)?;
    skill_name(&skill)?;
    if !(PLAY_SPEED_MIN..=PLAY_SPEED_MAX).contains(&speed) {
        return Err(ApiError::bad_request(format!(
            "speed {speed}: must be from {PLAY_SPEED_MIN} to {PLAY_SPEED_MAX} (a fraction of the taught speed)"
        )));
    }
    let response = state
        .lanes
        .call(Lane::General, move |client| {
            Ok(client.request(&Request::Play {
                skill: &skill,
                options: shared_types::PlayOptions::fixed(speed),
            })?)
        })
        .await?;
    Ok(Json(mode_answer(&response)))
}

/// `GET /api/status`: the document of `exoteach status --json`.
async fn status(Extract(state): Extract<Shared>) -> Answer {
    let document = state
        .lanes
        .call(Lane::General, |client: &mut Client| {
            let status = client.status()?;
            Ok(status_json(&status, &client.skills()?))
        })
        .await?;
    Ok(Json(document))
}

async fn skills(Extract(state): Extract<Shared>) -> Answer {
    let skills = state
        .lanes
        .call(Lane::General, |client| Ok(client.skills()?))
        .await?;
    Ok(Json(Value::Array(skills.iter().map(skill_json).collect())))
}

/// `POST /api/skills/{name}/demos`, a CSV body: checked as `exoteach upload` checks a file, then
/// uploaded; nothing is stored unless all of it is.
async fn upload(Extract(state): Extract<Shared>, Path(name): Path<String>, body: Bytes) -> Answer {
    skill_name(&name)?;
    let text = std::str::from_utf8(&body).map_err(|_| {
        ApiError::bad_request(
            "the demonstration is not text: a CSV file `t,<joint names>` is expected",
        )
    })?;
    let demo = Demo::parse_csv(text, "the uploaded demonstration")
        .map_err(|e| ApiError::bad_request(e.to_string()))?;
    let columns: Vec<&[f64]> = (0..demo.joints().len()).map(|i| demo.q(i)).collect();
    let demonstration =
        exoteach_client::Demonstration::from_columns(demo.joints(), demo.t(), &columns);
    let samples = demo.len();
    let stored = state
        .lanes
        .call(Lane::General, move |client| {
            Ok(client.upload(&name, &demonstration)?)
        })
        .await?;
    Ok(Json(json!({ "stored": stored, "samples": samples })))
}

/// `GET /api/skills/{name}`: the trained skill's file, as the daemon stored it.
async fn download(Extract(state): Extract<Shared>, Path(name): Path<String>) -> Response {
    let read = || -> Result<Vec<u8>, ApiError> {
        skill_name(&name)?;
        let data = state.data_dir.as_ref().ok_or_else(|| {
            ApiError::new(
                StatusCode::NOT_FOUND,
                "not_found",
                "the console was started without the daemon's --config: its skill files are unknown",
            )
        })?;
        let path = data.join("skills").join(format!("{name}.toml"));
        std::fs::read(&path).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => ApiError::new(
                StatusCode::NOT_FOUND,
                "not_found",
                format!("no trained skill {name:?}"),
            ),
            _ => ApiError::new(
                StatusCode::INTERNAL_SERVER_ERROR,
                "internal_error",
                format!("{}: {e}", path.display()),
            ),
        })
    };
    match read() {
        Ok(bytes) => (
            [
                (header::CONTENT_TYPE, "application/toml".to_owned()),
                (
                    header::CONTENT_DISPOSITION,
                    format!("attachment; filename=\"{name}.toml\""),
                ),
            ],
            bytes,
        )
            .into_response(),
        Err(error) => error.into_response(),
    }
}

/// `GET /api/stream`: server-sent events, one JSON frame each; a client that is behind loses
/// the frames it did not take.
async fn stream(
    Extract(state): Extract<Shared>,
) -> Sse<impl Stream<Item = Result<Event, Infallible>>> {
    let watch = (state.frames.subscribe(), state.closed.clone());
    let events = futures_util::stream::unfold(watch, |(mut frames, mut closed)| async move {
        loop {
            let frame = tokio::select! {
                frame = frames.recv() => frame,
                _ = closed.wait_for(|closed| *closed) => return None,
            };
            match frame {
                Ok(frame) => return Some((Ok(Event::default().data(&*frame)), (frames, closed))),
                Err(RecvError::Lagged(_)) => continue,
                Err(RecvError::Closed) => return None,
            }
        }
    });
    Sse::new(events).keep_alive(KeepAlive::default())
}

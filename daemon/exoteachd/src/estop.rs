//! The emergency stop that does not go through iceoryx2: a Unix stream socket
//! `<root path>/<instance>.estop` ([`shared_types::runtime::estop_socket`]) served by a thread of
//! its own. Connecting is the stop: a peer of this user or root (`SO_PEERCRED`) sets
//! [`LoopShared::estop`] and reads one line, `stopped <mode>` once the loop left every motion
//! mode, or `pending <mode>` if it has not within [`CONFIRM`]. Nothing is read from the peer, so
//! no peer and no number of peers can hold the stop up (each is answered and closed at once).

use std::io::Write;
use std::os::unix::fs::PermissionsExt;
use std::os::unix::io::AsRawFd;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use shared_types::Mode;

use super::loop_thread::LoopShared;

/// How long a stop waits for the loop to confirm it (many control periods).
pub const CONFIRM: Duration = Duration::from_millis(200);
/// How long the answer to a peer may take to write.
const WRITE_TIMEOUT: Duration = Duration::from_millis(100);

/// The emergency stop's socket cannot be served.
#[derive(Debug, thiserror::Error)]
#[error("emergency stop socket {}: cannot {operation}: {source}", path.display())]
pub struct EstopError {
    /// The socket's path.
    pub path: PathBuf,
    /// What was attempted.
    pub operation: &'static str,
    /// What the system said.
    #[source]
    pub source: std::io::Error,
}

/// The serving thread's socket; dropping it removes the socket file (the thread itself ends with
/// the process).
#[derive(Debug)]
pub struct EstopSocket {
    path: PathBuf,
}

impl Drop for EstopSocket {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Binds `path` (a stale socket of a crashed daemon is replaced: the caller has checked that no
/// other daemon runs and that the folder is private) and serves it on a thread.
pub fn serve(path: &Path, shared: Arc<LoopShared>) -> Result<EstopSocket, EstopError> {
    let err = |operation| {
        move |source| EstopError {
            path: path.to_path_buf(),
            operation,
            source,
        }
    };
    match std::fs::remove_file(path) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(err("remove the old socket")(e)),
    }
    let listener = UnixListener::bind(path).map_err(err("bind"))?;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600))
        .map_err(err("make private (chmod 0600)"))?;
    let own = shared_types::runtime::effective_uid();
    std::thread::Builder::new()
        .name("exoteachd-estop".into())
        .stack_size(shared_types::rt::SMALL_STACK_BYTES)
        .spawn(move || {
            for stream in listener.incoming() {
                match stream {
                    Ok(stream) => answer(stream, own, &shared),
                    Err(e) => tracing::warn!("emergency stop socket: accept failed: {e}"),
                }
            }
        })
        .map_err(err("start its thread"))?;
    Ok(EstopSocket {
        path: path.to_path_buf(),
    })
}

/// Stops for a peer of user `own` or root, and tells it the outcome in one line.
fn answer(mut stream: UnixStream, own: u32, shared: &LoopShared) {
    let _ = stream.set_write_timeout(Some(WRITE_TIMEOUT));
    let line = match peer_uid(&stream) {
        Ok(uid) if uid == own || uid == 0 => {
            shared.estop.store(true, Ordering::SeqCst);
            tracing::warn!("emergency stop by uid {uid}");
            let deadline = Instant::now() + CONFIRM;
            let mut mode = current_mode(shared);
            while mode.is_some_and(moving) && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(1));
                mode = current_mode(shared);
            }
            let word = if mode.is_some_and(moving) {
                "pending"
            } else {
                "stopped"
            };
            format!("{word} {}\n", mode.map_or("unknown", Mode::name))
        }
        Ok(uid) => {
            tracing::warn!("emergency stop refused for uid {uid} (not uid {own} or root)");
            format!("refused uid {uid}: only uid {own} or root may stop\n")
        }
        Err(e) => format!("refused: cannot read the peer's credentials: {e}\n"),
    };
    let _ = stream.write_all(line.as_bytes());
}

fn current_mode(shared: &LoopShared) -> Option<Mode> {
    Mode::try_from(shared.mode.load(Ordering::SeqCst)).ok()
}

/// Whether the arm is moved by a motion mode (anything but idle and fault).
fn moving(mode: Mode) -> bool {
    !matches!(mode, Mode::Idle | Mode::Fault)
}

/// The user id of the process at the other end of `stream`.
fn peer_uid(stream: &UnixStream) -> std::io::Result<u32> {
    let mut cred = libc::ucred {
        pid: 0,
        uid: 0,
        gid: 0,
    };
    let mut len = std::mem::size_of::<libc::ucred>() as libc::socklen_t;
    // SAFETY: the descriptor is a connected Unix socket owned by `stream` for the whole call;
    // `cred` and `len` are valid for writes and `len` holds the size of `cred`, as SO_PEERCRED
    // requires.
    let rc = unsafe {
        libc::getsockopt(
            stream.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_PEERCRED,
            (&raw mut cred).cast(),
            &raw mut len,
        )
    };
    if rc != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(cred.uid)
}

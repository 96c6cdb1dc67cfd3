//! Readiness for service managers: the `sd_notify` protocol without libsystemd.
//!
//! systemd (with `Type=notify`) passes the path of a unix datagram socket in `NOTIFY_SOCKET`; a
//! service writes newline-separated assignments such as `READY=1` to it. The path is a file, or
//! an abstract socket name when it starts with `@`. Without `NOTIFY_SOCKET` (not started by
//! systemd) every call here does nothing. Never called from the control loop: it does I/O.

use std::os::unix::net::UnixDatagram;

/// The environment variable systemd sets for `Type=notify` services.
pub const NOTIFY_SOCKET: &str = "NOTIFY_SOCKET";

/// Sending a notification failed.
#[derive(Debug, thiserror::Error)]
#[error("sd_notify to {socket:?}: {source}")]
pub struct NotifyError {
    /// The socket named by `NOTIFY_SOCKET`.
    pub socket: String,
    /// What the system said.
    #[source]
    pub source: std::io::Error,
}

/// Tells the service manager that the daemon is ready (its services exist and it serves
/// requests). Returns whether a manager was told (false without `NOTIFY_SOCKET`).
pub fn ready() -> Result<bool, NotifyError> {
    notify("READY=1\nSTATUS=serving")
}

/// Tells the service manager that the daemon is stopping.
pub fn stopping() -> Result<bool, NotifyError> {
    notify("STOPPING=1")
}

/// Sends `state` (newline-separated `KEY=value` assignments) to the socket in `NOTIFY_SOCKET`.
pub fn notify(state: &str) -> Result<bool, NotifyError> {
    match std::env::var_os(NOTIFY_SOCKET) {
        Some(socket) if !socket.is_empty() => {
            let socket = socket.to_string_lossy().into_owned();
            notify_to(&socket, state)?;
            Ok(true)
        }
        _ => Ok(false),
    }
}

/// Sends `state` to the notification socket `socket` (a path, or `@name` for an abstract one).
pub fn notify_to(socket: &str, state: &str) -> Result<(), NotifyError> {
    let fail = |source| NotifyError {
        socket: socket.to_owned(),
        source,
    };
    let sender = UnixDatagram::unbound().map_err(fail)?;
    let sent = match socket.strip_prefix('@') {
        Some(name) => {
            use std::os::linux::net::SocketAddrExt;
            let address = std::os::unix::net::SocketAddr::from_abstract_name(name.as_bytes())
                .map_err(fail)?;
            sender.send_to_addr(state.as_bytes(), &address)
        }
        None => sender.send_to(state.as_bytes(), socket),
    }
    .map_err(fail)?;
    if sent != state.len() {
        return Err(fail(std::io::Error::new(
            std::io::ErrorKind::WriteZero,
            "the notification was cut short",
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn receive(socket: &UnixDatagram) -> String {
        socket
            .set_read_timeout(Some(std::time::Duration::from_secs(5)))
            .unwrap();
        let mut buffer = [0u8; 256];
        let n = socket.recv(&mut buffer).unwrap();
        String::from_utf8(buffer[..n].to_vec()).unwrap()
    }

    #[test]
    fn ready_reaches_a_socket_named_by_path() {
        let dir = std::env::temp_dir().join(format!("exoteach-notify-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("notify.sock");
        let _ = std::fs::remove_file(&path);
        let manager = UnixDatagram::bind(&path).unwrap();
        notify_to(path.to_str().unwrap(), "READY=1\nSTATUS=serving").unwrap();
        assert_eq!(receive(&manager), "READY=1\nSTATUS=serving");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn ready_reaches_an_abstract_socket() {
        use std::os::linux::net::SocketAddrExt;
        let name = format!("exoteach-notify-test-{}", std::process::id());
        let address = std::os::unix::net::SocketAddr::from_abstract_name(name.as_bytes()).unwrap();
        let manager = UnixDatagram::bind_addr(&address).unwrap();
        notify_to(&format!("@{name}"), "STOPPING=1").unwrap();
        assert_eq!(receive(&manager), "STOPPING=1");
    }

    #[test]
    fn a_missing_socket_is_an_error_naming_it() {
        let err = notify_to("/nonexistent/exoteach/notify.sock", "READY=1").unwrap_err();
        assert!(
            err.to_string()
                .contains("/nonexistent/exoteach/notify.sock")
        );
    }
}

//! SIGTERM and SIGINT set a flag that the loops poll (iceoryx2's own handling is disabled).

/// Installs the handler for SIGTERM and SIGINT (`shared_types::signals`).
pub fn install() -> Result<(), String> {
    shared_types::signals::catch_stop()
}

/// Whether SIGTERM or SIGINT arrived.
pub fn requested() -> bool {
    shared_types::signals::received().is_some()
}

//! Stop signals for every exoteach process: SIGTERM, SIGINT (and what else a process asks for)
//! set a flag that its loops poll. iceoryx2's own signal handling is disabled (see `ipc`), so this
//! is the one handler of the project.

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);
static RECEIVED: AtomicI32 = AtomicI32::new(0);

extern "C" fn on_signal(signal: libc::c_int) {
    // Only atomic stores: async-signal-safe.
    RECEIVED.store(signal, Ordering::SeqCst);
    STOP.store(true, Ordering::SeqCst);
}

/// Catches each of `signals` (without SA_RESTART, so that a blocking sleep returns EINTR and the
/// loop sees the flag at once). The error names the signal that could not be caught.
pub fn catch(signals: &[libc::c_int]) -> Result<(), String> {
    for &signal in signals {
        // SAFETY: `action` is fully initialised (zeroed, then the handler and an empty mask are
        // set); the handler only stores to atomics, which is async-signal-safe; the pointers are
        // valid for the call.
        let result = unsafe {
            let mut action: libc::sigaction = core::mem::zeroed();
            action.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
            libc::sigemptyset(&mut action.sa_mask);
            action.sa_flags = 0;
            libc::sigaction(signal, &action, core::ptr::null_mut())
        };
        if result != 0 {
            return Err(format!(
                "cannot catch {}: {}",
                signal_name(signal),
                std::io::Error::last_os_error()
            ));
        }
    }
    Ok(())
}

/// Catches SIGTERM and SIGINT, the signals that stop a daemon, the plant or a recorder.
pub fn catch_stop() -> Result<(), String> {
    catch(&[libc::SIGTERM, libc::SIGINT])
}

/// The flag a caught signal sets, for loops that take an `&AtomicBool`.
pub fn stop_flag() -> &'static AtomicBool {
    &STOP
}

/// The last caught signal, if one arrived.
pub fn received() -> Option<libc::c_int> {
    match RECEIVED.load(Ordering::SeqCst) {
        0 => None,
        signal => Some(signal),
    }
}

/// A readable name of a signal number, e.g. `SIGTERM (15)`.
pub fn signal_name(signal: libc::c_int) -> String {
    let name = match signal {
        libc::SIGHUP => "SIGHUP",
        libc::SIGINT => "SIGINT",
        libc::SIGQUIT => "SIGQUIT",
        libc::SIGILL => "SIGILL",
        libc::SIGABRT => "SIGABRT",
        libc::SIGBUS => "SIGBUS",
        libc::SIGFPE => "SIGFPE",
        libc::SIGKILL => "SIGKILL",
        libc::SIGSEGV => "SIGSEGV",
        libc::SIGPIPE => "SIGPIPE",
        libc::SIGTERM => "SIGTERM",
        _ => return format!("signal {signal}"),
    };
    format!("{name} ({signal})")
}

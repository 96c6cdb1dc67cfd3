//! Stop signals for every exoteach process: SIGTERM, SIGINT (and what else a process asks for)
//! set a flag that its loops poll. The handlers are `signal-hook`'s; iceoryx2's own signal
//! handling is disabled (see `ipc`), so these are the project's only ones.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use signal_hook::consts::FORBIDDEN;

static STOP: AtomicBool = AtomicBool::new(false);
static RECEIVED: AtomicUsize = AtomicUsize::new(0);

/// A signal that cannot be caught: its name and why.
#[derive(Debug, thiserror::Error)]
#[error("cannot catch {}: {reason}", signal_name(*signal))]
#[non_exhaustive]
pub struct SignalError {
    /// The signal's number.
    pub signal: libc::c_int,
    /// Why not.
    pub reason: String,
}

/// Catches each of `signals`: from then on it sets [`stop_flag`] and [`received`] instead of
/// ending the process. The error names the signal that cannot be caught and why.
pub fn catch(signals: &[libc::c_int]) -> Result<(), SignalError> {
    for &signal in signals {
        let refused = |why: &dyn std::fmt::Display| SignalError {
            signal,
            reason: why.to_string(),
        };
        if FORBIDDEN.contains(&signal) {
            return Err(refused(&"its default action cannot be replaced"));
        }
        let number = usize::try_from(signal).map_err(|e| refused(&e))?;
        // The signal's number first, so that a loop that sees the flag finds it.
        signal_hook::flag::register_usize(signal, &RECEIVED, number).map_err(|e| refused(&e))?;
        signal_hook::flag::register(signal, &STOP).map_err(|e| refused(&e))?;
    }
    Ok(())
}

/// Catches SIGTERM and SIGINT, the signals that stop a daemon, the plant or a recorder.
pub fn catch_stop() -> Result<(), SignalError> {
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
        signal => libc::c_int::try_from(signal).ok(),
    }
}

/// A readable name of a signal number, e.g. `SIGTERM (15)`.
pub fn signal_name(signal: libc::c_int) -> String {
    match signal_hook::low_level::signal_name(signal) {
        Some(name) => format!("{name} ({signal})"),
        None => format!("signal {signal}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_caught_signal_sets_the_flag_and_is_named() {
        assert_eq!(received(), None);
        catch(&[libc::SIGUSR1]).expect("SIGUSR1 can be caught");
        signal_hook::low_level::raise(libc::SIGUSR1).expect("raise");
        assert!(stop_flag().load(Ordering::SeqCst));
        assert_eq!(received(), Some(libc::SIGUSR1));
        assert_eq!(signal_name(libc::SIGTERM), "SIGTERM (15)");
        assert_eq!(signal_name(libc::SIGUSR1), "SIGUSR1 (10)");
        assert_eq!(signal_name(1000), "signal 1000");
    }

    #[test]
    fn a_signal_that_cannot_be_caught_is_refused_by_name() {
        let error = catch(&[libc::SIGKILL]).unwrap_err();
        assert_eq!(
            error.to_string(),
            "cannot catch SIGKILL (9): its default action cannot be replaced"
        );
        assert!(
            catch(&[libc::SIGSEGV])
                .unwrap_err()
                .to_string()
                .contains("SIGSEGV (11)")
        );
    }
}

//! The monotonic clock every `stamp_ns` uses.

/// `CLOCK_MONOTONIC` in nanoseconds: the clock of every message's `stamp_ns`. It is shared by all
/// processes of one machine, so a receiver may compare a stamp with its own `monotonic_ns()`.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux, so the
    // call cannot fail (if it did, `ts` stays zero and the stamp is 0, which is harmless).
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
    }
    (ts.tv_sec as u64)
        .saturating_mul(1_000_000_000)
        .saturating_add(ts.tv_nsec as u64)
}

/// Sleeps until the monotonic clock reaches `deadline_ns`, with `clock_nanosleep(TIMER_ABSTIME)`:
/// absolute, so no drift accumulates however long the work before it took. A signal does not
/// end the sleep early (the caller polls its stop flag once the deadline has passed).
pub fn sleep_until_ns(deadline_ns: u64) {
    let deadline = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    while monotonic_ns() < deadline_ns {
        // SAFETY: `deadline` is a valid timespec and the remainder pointer may be null with
        // TIMER_ABSTIME. EINTR only wakes us early, which this loop handles.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &deadline,
                std::ptr::null_mut(),
            )
        };
        if rc != 0 && rc != libc::EINTR {
            break;
        }
    }
}

/// Asks the kernel to wake this thread within `ns` of its timers instead of the default 50 us
/// slack of SCHED_OTHER threads. Best effort: on failure the default slack stays.
/// Async-signal-safe (a single prctl), so it may run between fork and exec.
pub fn set_timer_slack(ns: u64) {
    // SAFETY: PR_SET_TIMERSLACK takes one integer argument (ns) and only changes this thread's
    // timer slack; the other arguments are ignored.
    unsafe {
        libc::prctl(libc::PR_SET_TIMERSLACK, ns as libc::c_ulong, 0, 0, 0);
    }
}

/// Waits between polls for a message another process sends soon (the lockstep hand-offs):
/// yields for `YIELD_FOR_NS`, then sleeps 10 to 50 us, then 1 ms after `IDLE_AFTER_NS`. It never
/// spins; it changes how fast a wait ends, never its outcome (docs/decisions.md, Runtime). The
/// waiting thread should run with a fine timer slack ([`set_timer_slack`]), else every sleep
/// lasts up to 50 us longer than asked.
#[derive(Debug, Default, Clone, Copy)]
pub struct Backoff {
    started_ns: u64,
    polls: u32,
    sleeps: u32,
}

impl Backoff {
    /// How long polls yield before they sleep.
    pub const YIELD_FOR_NS: u64 = 200_000;
    /// The first sleep; each later one doubles, up to `MAX_SLEEP_US`.
    pub const MIN_SLEEP_US: u64 = 10;
    /// The longest sleep while the wait is young: a message that comes meanwhile waits for the
    /// sleep's end.
    pub const MAX_SLEEP_US: u64 = 50;
    /// After this long, every poll sleeps 1 ms.
    pub const IDLE_AFTER_NS: u64 = 5_000_000;

    /// A backoff at the start of its schedule.
    pub fn new() -> Self {
        Backoff::default()
    }

    /// Starts the schedule over (after the awaited message came).
    pub fn reset(&mut self) {
        *self = Backoff::default();
    }

    /// Waits before the next poll, longer the longer the wait has lasted.
    pub fn wait(&mut self) {
        if self.polls == 0 {
            self.started_ns = monotonic_ns();
        }
        self.polls = self.polls.saturating_add(1);
        let waited = monotonic_ns().saturating_sub(self.started_ns);
        if waited < Self::YIELD_FOR_NS {
            std::thread::yield_now();
            return;
        }
        let us = if waited >= Self::IDLE_AFTER_NS {
            1_000
        } else {
            (Self::MIN_SLEEP_US << self.sleeps.min(5)).min(Self::MAX_SLEEP_US)
        };
        self.sleeps = self.sleeps.saturating_add(1);
        std::thread::sleep(std::time::Duration::from_micros(us));
    }
}

/// A UTC calendar time, for file and folder names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UtcTime {
    /// Year (proleptic Gregorian).
    pub year: i64,
    /// Month, 1..=12.
    pub month: u32,
    /// Day of the month, 1..=31.
    pub day: u32,
    /// Hour, 0..=23.
    pub hour: u32,
    /// Minute, 0..=59.
    pub minute: u32,
    /// Second, 0..=59.
    pub second: u32,
}

impl UtcTime {
    /// The UTC calendar time `seconds` after 1970-01-01 (H. Hinnant's civil-from-days).
    pub fn from_unix_seconds(seconds: u64) -> UtcTime {
        let days = (seconds / 86_400) as i64;
        let second_of_day = (seconds % 86_400) as u32;
        let z = days + 719_468;
        let era = z.div_euclid(146_097);
        let doe = z - era * 146_097;
        let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
        let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
        let mp = (5 * doy + 2) / 153;
        let day = (doy - (153 * mp + 2) / 5 + 1) as u32;
        let month = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
        UtcTime {
            year: yoe + era * 400 + i64::from(month <= 2),
            month,
            day,
            hour: second_of_day / 3600,
            minute: second_of_day / 60 % 60,
            second: second_of_day % 60,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{Backoff, monotonic_ns, sleep_until_ns};

    #[test]
    fn sleep_until_wakes_at_or_after_an_absolute_deadline() {
        let deadline = monotonic_ns() + 3_000_000;
        sleep_until_ns(deadline);
        assert!(monotonic_ns() >= deadline);
        // A deadline in the past returns at once.
        let start = monotonic_ns();
        sleep_until_ns(start - 1_000_000);
        assert!(monotonic_ns() - start < 1_000_000_000);
    }

    #[test]
    fn monotonic_never_goes_back_and_tracks_std_instant() {
        let start = std::time::Instant::now();
        let a = monotonic_ns();
        std::thread::sleep(std::time::Duration::from_millis(2));
        let b = monotonic_ns();
        let elapsed = start.elapsed().as_nanos() as u64;
        assert!(b >= a + 2_000_000, "{a} -> {b}");
        assert!(b - a <= elapsed + 1_000_000, "{} vs {elapsed}", b - a);
    }

    #[test]
    fn backoff_yields_then_sleeps() {
        let mut b = Backoff::new();
        let start = monotonic_ns();
        // The first poll yields; it does not sleep.
        b.wait();
        assert_eq!(b.sleeps, 0);
        // Yields until YIELD_FOR_NS, then sleeps at least the first step.
        while b.sleeps == 0 {
            b.wait();
        }
        assert!(monotonic_ns() - start >= Backoff::YIELD_FOR_NS);
        let before = monotonic_ns();
        b.wait();
        assert!(monotonic_ns() - before >= 2 * Backoff::MIN_SLEEP_US * 1000);
        b.reset();
        assert_eq!((b.polls, b.sleeps), (0, 0));
    }
}

//! Waiting: absolute deadlines for the realtime clock (the lockstep clock polls with
//! `shared_types::time::Backoff`).

use shared_types::time::monotonic_ns;

/// Sleeps until `deadline_ns` on CLOCK_MONOTONIC with `clock_nanosleep(TIMER_ABSTIME)` (absolute:
/// no drift however long the step took). Returns early only when a signal interrupts the sleep.
pub fn sleep_until(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: `ts` is a valid timespec and the remainder pointer may be null with TIMER_ABSTIME.
    // The call returns 0, EINTR (a signal: the caller checks its shutdown flag) or EINVAL (not for
    // a valid timespec and clock), so its result needs no further handling.
    unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            core::ptr::null_mut(),
        );
    }
}

/// Lateness statistics of the realtime loop.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Lateness {
    /// Wake-ups measured.
    pub wakeups: u64,
    /// Periods missed: a wake-up later than one whole period after its deadline counts the
    /// periods it skipped.
    pub overruns: u64,
    /// The largest lateness, ns.
    pub max_ns: u64,
    /// Sum of the lateness, ns (for the mean).
    pub total_ns: u64,
}

impl Lateness {
    /// Records a wake-up for `deadline_ns` at `now_ns`; returns the periods skipped.
    pub fn record(&mut self, deadline_ns: u64, now_ns: u64, period_ns: u64) -> u64 {
        let late = now_ns.saturating_sub(deadline_ns);
        self.wakeups += 1;
        self.max_ns = self.max_ns.max(late);
        self.total_ns = self.total_ns.saturating_add(late);
        let skipped = late / period_ns.max(1);
        self.overruns += skipped;
        skipped
    }

    /// Mean lateness, ns.
    pub fn mean_ns(&self) -> u64 {
        self.total_ns.checked_div(self.wakeups).unwrap_or(0)
    }
}

/// Now on CLOCK_MONOTONIC, ns.
pub fn now_ns() -> u64 {
    monotonic_ns()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sleep_until_wakes_at_or_after_an_absolute_deadline() {
        let deadline = now_ns() + 3_000_000;
        sleep_until(deadline);
        assert!(now_ns() >= deadline);
        // A deadline in the past returns at once.
        let start = now_ns();
        sleep_until(start - 1_000_000);
        assert!(now_ns() - start < 1_000_000_000);
    }

    #[test]
    fn lateness_counts_skipped_periods() {
        let mut l = Lateness::default();
        assert_eq!(l.record(1_000, 1_500, 1_000), 0);
        assert_eq!(l.record(2_000, 4_100, 1_000), 2);
        assert_eq!(
            (l.wakeups, l.overruns, l.max_ns, l.mean_ns()),
            (2, 2, 2_100, 1_300)
        );
    }
}

//! Pacing of a realtime loop (the daemon's control loop, the plant's step loop): absolute
//! deadlines of the monotonic clock shared by every process on the machine (never a relative
//! sleep: that drifts), and the histogram of the wake-ups' lateness.

use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};

use crate::time::{monotonic_ns, sleep_until_ns};

/// Wakes a loop on absolute deadlines `start + k * period`, optionally sleeping until `spin_ns`
/// before each deadline and spinning the rest (only sensible on a SCHED_FIFO thread).
#[derive(Debug)]
pub struct Ticker {
    period_ns: u64,
    spin_ns: u64,
    next_ns: u64,
}

/// What one wake-up was like.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tick {
    /// The deadline this wake-up was for.
    pub deadline_ns: u64,
    /// How long after the deadline the thread woke.
    pub lateness_ns: u64,
    /// Whole periods skipped because the previous cycle ran past them.
    pub missed: u64,
}

impl Ticker {
    /// A ticker whose first deadline is one period after `start_ns`.
    pub fn new(start_ns: u64, period_ns: u64, spin_ns: u64) -> Ticker {
        let period_ns = period_ns.max(1);
        Ticker {
            period_ns,
            spin_ns: spin_ns.min(period_ns),
            next_ns: start_ns + period_ns,
        }
    }

    /// Waits for the next deadline. A deadline already missed by more than a period is skipped
    /// (counted in `missed`) rather than run late in a burst.
    pub fn wait(&mut self) -> Tick {
        let deadline = self.next_ns;
        if self.spin_ns > 0 {
            sleep_until_ns(deadline.saturating_sub(self.spin_ns));
            while monotonic_ns() < deadline {
                std::hint::spin_loop();
            }
        } else {
            sleep_until_ns(deadline);
        }
        self.woke_at(monotonic_ns())
    }

    /// The tick of a wake-up at `now_ns` for the pending deadline, and the deadline after it:
    /// the next multiple of the period after `now_ns` (the clock's part of [`Ticker::wait`]).
    fn woke_at(&mut self, now_ns: u64) -> Tick {
        let deadline = self.next_ns;
        let lateness_ns = now_ns.saturating_sub(deadline);
        let missed = lateness_ns / self.period_ns;
        self.next_ns = deadline + (missed + 1) * self.period_ns;
        Tick {
            deadline_ns: deadline,
            lateness_ns,
            missed,
        }
    }
}

/// Number of 1-microsecond bins of [`Lateness`]; later wake-ups land in the last bin.
pub const LATENESS_BINS: usize = 5000;

/// A histogram of wake-up lateness written by the control loop (one writer, no lock, no
/// allocation) and read by the request thread for the status.
#[derive(Debug)]
pub struct Lateness {
    bins: Box<[AtomicU32]>,
    max_ns: AtomicU64,
    count: AtomicU64,
}

/// Median, 99th percentile and maximum of the lateness, in nanoseconds (bin resolution 1 us).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct LatenessSummary {
    /// Wake-ups counted.
    pub count: u64,
    /// Median, ns.
    pub median_ns: u64,
    /// 99th percentile, ns.
    pub p99_ns: u64,
    /// Largest, ns (exact).
    pub max_ns: u64,
}

impl Default for Lateness {
    fn default() -> Self {
        Lateness {
            bins: (0..LATENESS_BINS).map(|_| AtomicU32::new(0)).collect(),
            max_ns: AtomicU64::new(0),
            count: AtomicU64::new(0),
        }
    }
}

impl Lateness {
    /// Counts one wake-up (only the control loop calls this).
    pub fn record(&self, lateness_ns: u64) {
        let bin = ((lateness_ns / 1000) as usize).min(LATENESS_BINS - 1);
        self.bins[bin].fetch_add(1, Ordering::Relaxed);
        self.max_ns.fetch_max(lateness_ns, Ordering::Relaxed);
        self.count.fetch_add(1, Ordering::Relaxed);
    }

    /// The current median, p99 and maximum (upper bin edges, so never optimistic).
    pub fn summary(&self) -> LatenessSummary {
        let counts: Vec<u64> = self
            .bins
            .iter()
            .map(|bin| u64::from(bin.load(Ordering::Relaxed)))
            .collect();
        let total: u64 = counts.iter().sum();
        let max_ns = self.max_ns.load(Ordering::Relaxed);
        let quantile = |q: f64| -> u64 {
            if total == 0 {
                return 0;
            }
            let rank = ((q * total as f64).ceil() as u64).max(1);
            let mut seen = 0;
            for (bin, count) in counts.iter().enumerate() {
                seen += count;
                if seen >= rank {
                    return ((bin as u64 + 1) * 1000).min(max_ns);
                }
            }
            max_ns
        };
        LatenessSummary {
            count: self.count.load(Ordering::Relaxed),
            median_ns: quantile(0.5),
            p99_ns: quantile(0.99),
            max_ns,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticker_deadlines_are_absolute_multiples_of_the_period() {
        // The arithmetic, on given wake-up times.
        let mut ticker = Ticker::new(10_000, 1_000, 0);
        let on_time = ticker.woke_at(11_020);
        assert_eq!(
            (on_time.deadline_ns, on_time.lateness_ns, on_time.missed),
            (11_000, 20, 0)
        );
        // Woken 3.5 periods late: the three deadlines slept through are skipped and counted, not
        // run in a burst, and the next deadline stays on the grid.
        let late = ticker.woke_at(15_500);
        assert_eq!(
            (late.deadline_ns, late.lateness_ns, late.missed),
            (12_000, 3_500, 3)
        );
        assert_eq!(ticker.woke_at(16_000).deadline_ns, 16_000);
        assert_eq!(ticker.next_ns, 17_000);
        // On the real clock: whatever the machine's load, every deadline is on the grid and
        // after the previous one, and a wake-up is never earlier than its deadline.
        let start = monotonic_ns();
        let mut ticker = Ticker::new(start, 1_000_000, 0);
        let mut previous = start;
        for _ in 0..5 {
            let tick = ticker.wait();
            assert_eq!((tick.deadline_ns - start) % 1_000_000, 0, "{tick:?}");
            assert!(tick.deadline_ns > previous, "{tick:?}");
            assert_eq!(tick.missed, tick.lateness_ns / 1_000_000);
            previous = tick.deadline_ns;
        }
    }

    #[test]
    fn lateness_quantiles_match_a_known_distribution() {
        let lateness = Lateness::default();
        // 1..=100 us, one each: median 50 us, p99 99 us, max 100 us.
        for us in 1..=100u64 {
            lateness.record(us * 1000 - 1);
        }
        let summary = lateness.summary();
        assert_eq!(summary.count, 100);
        assert_eq!(summary.median_ns, 50_000);
        assert_eq!(summary.p99_ns, 99_000);
        assert_eq!(summary.max_ns, 99_999);
        lateness.record(1_000_000_000);
        assert_eq!(lateness.summary().max_ns, 1_000_000_000);
    }
}

//! The realtime loop's lateness (it sleeps with `shared_types::time::sleep_until_ns`; the
//! lockstep clock polls with `shared_types::time::Backoff`).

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

#[cfg(test)]
mod tests {
    use super::*;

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

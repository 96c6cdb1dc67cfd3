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

#[cfg(test)]
mod tests {
    use super::monotonic_ns;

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
}

//! Real-time set-up of a loop's thread (the daemon's control loop, the plant's step loop):
//! SCHED_FIFO, mlockall, CPU pinning and a fine timer slack, each tried as asked; whatever the
//! system refuses is gathered into ONE warning and the loop carries on with the normal scheduler.

use thread_priority::{
    RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
    set_thread_priority_and_policy, thread_native_id,
};

/// What to ask of the system.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RtRequest {
    /// SCHED_FIFO priority (1..=99); 0 keeps the normal scheduler.
    pub fifo_priority: u8,
    /// Lock all memory of the process (mlockall).
    pub mlockall: bool,
    /// Pin the thread to this CPU.
    pub cpu: Option<usize>,
}

/// What the real-time set-up achieved (reported in the daemon's status).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RtReport {
    /// The control thread runs under SCHED_FIFO.
    pub fifo: bool,
    /// All memory is locked.
    pub mlocked: bool,
    /// The control thread is pinned to the configured CPU.
    pub pinned: bool,
    /// The one warning (everything that was configured and refused), if any.
    pub warning: Option<String>,
}

impl RtReport {
    /// The `rt` byte of the status: bit 0 SCHED_FIFO, bit 1 mlockall, bit 2 pinned.
    pub fn bits(&self) -> u8 {
        u8::from(self.fifo) | (u8::from(self.mlocked) << 1) | (u8::from(self.pinned) << 2)
    }
}

/// Stack of a real-time loop's thread. Under `mlockall(MCL_FUTURE)` a thread's whole stack
/// mapping is faulted in and locked when it is created; the control thread touches about 240 KiB
/// (most of it opening its iceoryx2 ports), so 512 KiB leaves it twice that.
pub const LOOP_STACK_BYTES: usize = 512 * 1024;
/// Stack of a thread that only waits and answers (the emergency stop's socket): it touches
/// under 16 KiB; the default 2 MiB would all be locked.
pub const SMALL_STACK_BYTES: usize = 64 * 1024;
/// Stack of the training worker and of threads that choose none (the learner's): the learner
/// keeps its tables on the heap and touches about 20 KiB of stack.
pub const WORKER_STACK_BYTES: usize = 256 * 1024;
/// The variable in which Rust's standard library takes the default stack size of new threads.
const MIN_STACK_VARIABLE: &str = "RUST_MIN_STACK";
/// Blocks from this size on are mapped on their own and returned to the system when freed.
const MMAP_THRESHOLD_BYTES: libc::c_int = 128 * 1024;

/// Tunes glibc's malloc for a process that locks its memory; call it before the process starts
/// threads. One arena: under `mlockall(MCL_FUTURE)` each further arena's 64 MiB reservation
/// counts as locked memory (docs/decisions.md, Storage). A fixed mmap threshold: glibc would
/// raise it after the first large free, and large buffers (an upload, a training, a recording)
/// would then stay in the locked heap after they are freed.
pub fn tune_malloc() {
    #[cfg(target_env = "gnu")]
    // SAFETY: mallopt takes two integers and only changes glibc malloc's tuning; called before any
    // other thread exists, so no allocation runs concurrently.
    unsafe {
        libc::mallopt(libc::M_ARENA_MAX, 1);
        libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES);
    }
}

/// Gives threads that choose no stack size (the learner's workers) [`WORKER_STACK_BYTES`]
/// instead of 2 MiB, unless `RUST_MIN_STACK` is set: under `mlockall(MCL_FUTURE)` each stack is
/// locked whole, and glibc keeps the stacks of ended threads mapped for reuse (4 MiB locked
/// after a training on two cores). Call it before the process starts threads.
pub fn small_default_stacks() {
    if std::env::var_os(MIN_STACK_VARIABLE).is_none() {
        // SAFETY: no other thread exists yet (the caller's contract), so nothing reads the
        // environment concurrently.
        unsafe { std::env::set_var(MIN_STACK_VARIABLE, WORKER_STACK_BYTES.to_string()) };
    }
}

/// Applies `config` to the calling thread (and, for mlockall, the process); the warning says
/// that `what` (for example "the control loop") runs with the normal scheduler.
pub fn apply_to_current_thread(config: &RtRequest, what: &str) -> RtReport {
    let mut report = RtReport::default();
    let mut refused = Vec::new();
    // 1 ns: the kernel wakes absolute-deadline sleeps as close to the deadline as it can.
    crate::time::set_timer_slack(1);
    if let Some(cpu) = config.cpu {
        match pin_to_cpu(cpu) {
            Ok(()) => report.pinned = true,
            Err(error) => refused.push(format!("CPU pinning to {cpu} ({error})")),
        }
    }
    if config.mlockall {
        // SAFETY: mlockall takes flags only; it locks current and future pages of the process.
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if rc == 0 {
            report.mlocked = true;
        } else {
            refused.push(format!("mlockall ({})", std::io::Error::last_os_error()));
        }
    }
    if config.fifo_priority > 0 {
        let result = ThreadPriorityValue::try_from(config.fifo_priority)
            .map_err(|error| error.to_string())
            .and_then(|priority| {
                set_thread_priority_and_policy(
                    thread_native_id(),
                    ThreadPriority::Crossplatform(priority),
                    ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
                )
                .map_err(|error| format!("{error:?}"))
            });
        match result {
            Ok(()) => report.fifo = true,
            Err(error) => refused.push(format!(
                "SCHED_FIFO priority {} ({error})",
                config.fifo_priority
            )),
        }
    }
    if !refused.is_empty() {
        report.warning = Some(format!(
            "real-time set-up refused: {}; {what} runs with the normal scheduler and blocking \
             sleeps",
            refused.join(", ")
        ));
    }
    report
}

fn pin_to_cpu(cpu: usize) -> Result<(), std::io::Error> {
    if cpu >= libc::CPU_SETSIZE as usize {
        return Err(std::io::Error::from_raw_os_error(libc::EINVAL));
    }
    // SAFETY: cpu_set_t is plain data (all-zero is the empty set); CPU_SET is given an index
    // checked against CPU_SETSIZE above; sched_setaffinity(0, ..) applies to the calling thread
    // and reads exactly size_of::<cpu_set_t>() bytes from a valid set.
    let rc = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_configured_means_nothing_refused() {
        let config = RtRequest::default();
        let report = std::thread::spawn(move || apply_to_current_thread(&config, "the test"))
            .join()
            .expect("thread");
        assert_eq!(report, RtReport::default());
        assert_eq!(report.bits(), 0);
    }

    #[test]
    fn an_impossible_cpu_is_one_warning_not_an_error() {
        let config = RtRequest {
            cpu: Some(100_000),
            ..RtRequest::default()
        };
        let report = std::thread::spawn(move || apply_to_current_thread(&config, "the test"))
            .join()
            .expect("thread");
        assert!(!report.pinned);
        let warning = report.warning.expect("warning");
        assert!(warning.contains("CPU pinning to 100000"), "{warning}");
        assert!(
            warning.contains("the test runs with the normal scheduler"),
            "{warning}"
        );
    }
}

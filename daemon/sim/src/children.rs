//! Child processes of `exoteach sim`, in their own process group (Ctrl-C reaches only `sim`):
//! logs, noticing one that died, stopping them in order (SIGTERM, grace, SIGKILL) and reaping
//! each; each child gets SIGTERM should `sim` itself die (PR_SET_PDEATHSIG).

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// Why a child could not be started, located or stopped.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ChildError {
    /// A stop signal could not be caught (the reason names it).
    #[error(transparent)]
    Signals(#[from] shared_types::signals::SignalError),
    /// The child's log file could not be made.
    #[error("cannot create {}: {source}", path.display())]
    Log {
        /// The log file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The program did not start.
    #[error("cannot start {name} ({program}): {source}")]
    Spawn {
        /// The child.
        name: String,
        /// Its program.
        program: String,
        /// Why.
        source: std::io::Error,
    },
    /// Waiting for the child failed.
    #[error("cannot wait for {name}: {source}")]
    Wait {
        /// The child.
        name: String,
        /// Why.
        source: std::io::Error,
    },
    /// The running program cannot be found (to find its siblings).
    #[error("cannot locate the running program: {0}")]
    Locate(std::io::Error),
    /// A child's program is not next to this one.
    #[error(
        "{} does not exist: build the workspace's programs first (cargo build --release)",
        path.display()
    )]
    Missing {
        /// Where it was looked for.
        path: PathBuf,
    },
    /// `cargo build` of the children did not run or failed.
    #[error("building {programs}: {how}")]
    Build {
        /// The programs built.
        programs: String,
        /// What went wrong.
        how: String,
    },
}

/// Makes SIGINT, SIGTERM and SIGHUP set a flag instead of killing the process, so that `sim` can
/// stop its children and clean up. Returns an error naming the signal that could not be caught.
pub fn catch_stop_signals() -> Result<(), ChildError> {
    shared_types::signals::catch(&[libc::SIGINT, libc::SIGTERM, libc::SIGHUP])
        .map_err(ChildError::Signals)
}

/// The signal that asked `sim` to stop, if one arrived.
pub fn stop_requested() -> Option<i32> {
    shared_types::signals::received()
}

pub use shared_types::signals::signal_name;

/// How a process ended, in words.
pub fn describe(status: ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exited with code {code}"),
        (None, Some(signal)) => format!("was killed by {}", signal_name(signal)),
        _ => format!("ended ({status})"),
    }
}

/// A child that ended while it should have been running.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{name} {how}{}", if tail.is_empty() { String::new() } else { format!("; the end of its log ({log}):\n{tail}", log = log.display()) })]
pub struct ChildDied {
    /// Which child.
    pub name: String,
    /// How it ended.
    pub how: String,
    /// Its log file.
    pub log: PathBuf,
    /// The last lines of its log.
    pub tail: String,
}

struct Managed {
    name: String,
    child: Child,
    log: PathBuf,
    status: Option<ExitStatus>,
}

/// The children of `sim`, stopped in reverse order of start when dropped.
#[derive(Default)]
pub struct Supervisor {
    children: Vec<Managed>,
}

impl Supervisor {
    /// An empty supervisor.
    pub fn new() -> Self {
        Supervisor::default()
    }

    /// Starts `command` as the child `name`, its stdout and stderr going to `log`.
    pub fn spawn(
        &mut self,
        name: &str,
        mut command: Command,
        log: &Path,
    ) -> Result<(), ChildError> {
        let log_error = |source| ChildError::Log {
            path: log.to_path_buf(),
            source,
        };
        let out = File::create(log).map_err(log_error)?;
        let err = out.try_clone().map_err(log_error)?;
        command
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .process_group(0);
        // The parent's pid, taken here: comparing the child's parent with 1 would refuse every
        // child when `sim` itself is pid 1 (in a container).
        let parent = std::process::id() as libc::pid_t;
        // SAFETY: the closure runs in the child between fork and exec, where only
        // async-signal-safe calls are allowed: prctl and getppid are. It asks the kernel to send
        // SIGTERM when the parent dies, then closes the race where the parent died before that.
        // It also sets a 1 us timer slack: the children's short polling sleeps (tens of
        // microseconds in lockstep) would otherwise be stretched by the default 50 us slack.
        unsafe {
            command.pre_exec(move || {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                // Best effort: a refused slack only makes the simulation slower.
                shared_types::time::set_timer_slack(1_000);
                if libc::getppid() != parent {
                    return Err(std::io::Error::other("the parent has already exited"));
                }
                Ok(())
            });
        }
        let child = command.spawn().map_err(|source| ChildError::Spawn {
            name: name.to_owned(),
            program: format!("{:?}", command.get_program()),
            source,
        })?;
        self.children.push(Managed {
            name: name.into(),
            child,
            log: log.into(),
            status: None,
        });
        Ok(())
    }

    /// The process id of child `name`.
    pub fn pid(&self, name: &str) -> Option<u32> {
        self.children
            .iter()
            .find(|c| c.name == name)
            .map(|c| c.child.id())
    }

    /// Checks that every child still runs; the first that ended is reported with its log's end.
    pub fn check(&mut self) -> Result<(), ChildDied> {
        for managed in &mut self.children {
            if managed.status.is_none()
                && let Ok(Some(status)) = managed.child.try_wait()
            {
                managed.status = Some(status);
            }
            if let Some(status) = managed.status {
                return Err(ChildDied {
                    name: managed.name.clone(),
                    how: describe(status),
                    log: managed.log.clone(),
                    tail: tail(&managed.log, 12),
                });
            }
        }
        Ok(())
    }

    /// Stops every child, last started first: SIGTERM, up to `grace` to exit, then SIGKILL; reaps
    /// each. Returns, per child, its name and how it ended.
    pub fn stop_all(&mut self, grace: Duration) -> Vec<(String, String)> {
        let mut ended = Vec::new();
        while let Some(mut managed) = self.children.pop() {
            let status = stop(&mut managed, grace);
            let how = status.map_or_else(|e| e.to_string(), describe);
            ended.push((managed.name, how));
        }
        ended
    }
}

impl Drop for Supervisor {
    fn drop(&mut self) {
        self.stop_all(Duration::from_secs(2));
    }
}

fn stop(managed: &mut Managed, grace: Duration) -> Result<ExitStatus, ChildError> {
    let wait_error = |source| ChildError::Wait {
        name: managed.name.clone(),
        source,
    };
    if let Some(status) = managed.status {
        return Ok(status);
    }
    if let Ok(Some(status)) = managed.child.try_wait() {
        return Ok(status);
    }
    let pid = managed.child.id() as libc::pid_t;
    // SAFETY: kill has no memory-safety preconditions; the pid is our own unreaped child, so it
    // cannot have been recycled for another process.
    unsafe { libc::kill(pid, libc::SIGTERM) };
    let deadline = Instant::now() + grace;
    while Instant::now() < deadline {
        match managed.child.try_wait() {
            Ok(Some(status)) => return Ok(status),
            Ok(None) => std::thread::sleep(Duration::from_millis(5)),
            Err(e) => return Err(wait_error(e)),
        }
    }
    let _ = managed.child.kill(); // SIGKILL
    managed.child.wait().map_err(wait_error)
}

/// The last `lines` lines of a log file (at most its last 8 KiB), or nothing.
pub fn tail(path: &Path, lines: usize) -> String {
    let Ok(mut file) = File::open(path) else {
        return String::new();
    };
    let length = file.metadata().map(|m| m.len()).unwrap_or(0);
    let _ = file.seek(SeekFrom::Start(length.saturating_sub(8192)));
    let mut bytes = Vec::new();
    let _ = file.read_to_end(&mut bytes);
    let text = String::from_utf8_lossy(&bytes);
    let all: Vec<&str> = text.lines().collect();
    all[all.len().saturating_sub(lines)..].join("\n")
}

/// The programs `exoteach sim` starts, next to the running executable.
pub const CHILD_PROGRAMS: [&str; 2] = ["exoteachd", "exoteach-plant"];

/// The program `name` next to the running executable. Started by `cargo run` (which builds only
/// `exoteach`), `sim` first has cargo build [`CHILD_PROGRAMS`] in the same profile, so that they
/// are never missing nor older than the code.
pub fn sibling(name: &str) -> Result<PathBuf, ChildError> {
    let me = std::env::current_exe().map_err(ChildError::Locate)?;
    let folder = me.parent().unwrap_or(Path::new("/"));
    if let Some(cargo) = cargo_run() {
        build_siblings(&cargo, folder)?;
    }
    let path = folder.join(name);
    if path.is_file() {
        Ok(path)
    } else {
        Err(ChildError::Missing { path })
    }
}

/// The cargo that started this program with `cargo run`: it sets `CARGO` and the package's
/// name for the program it runs; its test harnesses also set `CARGO_BIN_EXE_<name>`.
fn cargo_run() -> Option<std::ffi::OsString> {
    let cargo = std::env::var_os("CARGO")?;
    let package = std::env::var("CARGO_PKG_NAME").ok()?;
    (package == "exoteach" && std::env::var_os("CARGO_BIN_EXE_exoteach").is_none()).then_some(cargo)
}

/// `cargo build` of [`CHILD_PROGRAMS`] in the profile of the running executable's folder.
fn build_siblings(cargo: &std::ffi::OsStr, folder: &Path) -> Result<(), ChildError> {
    let build_error = |how: String| ChildError::Build {
        programs: CHILD_PROGRAMS.join(" and "),
        how,
    };
    let profile = match folder.file_name().and_then(|n| n.to_str()) {
        Some("debug") => "dev",
        Some(name) => name,
        None => "release",
    };
    let mut command = Command::new(cargo);
    command.args(["build", "--quiet", "--profile", profile]);
    for name in CHILD_PROGRAMS {
        command.args(["--bin", name]);
    }
    let status = command
        .status()
        .map_err(|e| build_error(format!("cannot run {}: {e}", cargo.to_string_lossy())))?;
    if status.success() {
        Ok(())
    } else {
        Err(build_error(describe(status)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("exoteach-children-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn alive(pid: u32) -> bool {
        // SAFETY: signal 0 only checks that the process exists.
        unsafe { libc::kill(pid as libc::pid_t, 0) == 0 }
    }

    #[test]
    fn a_dead_child_is_named_with_its_exit_and_log() {
        let dir = temp("dead");
        let mut supervisor = Supervisor::new();
        let mut command = Command::new("sh");
        command.args([
            "-c",
            "echo starting; echo 'bad config: field x' >&2; exit 3",
        ]);
        supervisor
            .spawn("plant", command, &dir.join("plant.log"))
            .unwrap();
        let started = Instant::now();
        let died = loop {
            if let Err(died) = supervisor.check() {
                break died;
            }
            assert!(started.elapsed() < Duration::from_secs(10));
            std::thread::sleep(Duration::from_millis(5));
        };
        assert_eq!(died.name, "plant");
        assert_eq!(died.how, "exited with code 3");
        assert!(died.tail.contains("bad config: field x"));
        assert!(
            died.to_string()
                .starts_with("plant exited with code 3; the end of its log")
        );
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn stopping_terminates_then_kills_and_reaps_in_reverse_order() {
        let dir = temp("stop");
        let mut supervisor = Supervisor::new();
        // One child exits on SIGTERM, the other ignores it and must be killed.
        let mut polite = Command::new("sleep");
        polite.arg("30");
        supervisor
            .spawn("polite", polite, &dir.join("a.log"))
            .unwrap();
        let mut stubborn = Command::new("sh");
        stubborn.args(["-c", "trap '' TERM; while true; do sleep 0.05; done"]);
        supervisor
            .spawn("stubborn", stubborn, &dir.join("b.log"))
            .unwrap();
        let pids = [
            supervisor.pid("polite").unwrap(),
            supervisor.pid("stubborn").unwrap(),
        ];
        std::thread::sleep(Duration::from_millis(100)); // let the trap be installed
        assert!(supervisor.check().is_ok());
        let ended = supervisor.stop_all(Duration::from_millis(300));
        assert_eq!(ended[0].0, "stubborn");
        assert_eq!(ended[0].1, "was killed by SIGKILL (9)");
        assert_eq!(
            ended[1],
            (
                "polite".to_string(),
                "was killed by SIGTERM (15)".to_string()
            )
        );
        // Reaped: the pids no longer exist (not even as zombies).
        assert!(pids.iter().all(|pid| !alive(*pid)));
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_stop_signal_sets_the_flag_instead_of_killing() {
        catch_stop_signals().unwrap();
        // SAFETY: raise has no memory-safety preconditions; SIGHUP is caught by the handler above.
        unsafe { libc::raise(libc::SIGHUP) };
        assert_eq!(stop_requested(), Some(libc::SIGHUP));
        assert_eq!(signal_name(libc::SIGHUP), "SIGHUP (1)");
        // Give the test process its default dispositions back (Ctrl-C must still end it).
        for signal in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            // SAFETY: restoring the default disposition has no memory-safety preconditions.
            unsafe { libc::signal(signal, libc::SIG_DFL) };
        }
    }

    #[test]
    fn a_missing_sibling_is_reported_by_path() {
        let error = sibling("no-such-program-here").unwrap_err().to_string();
        assert!(
            error.contains("no-such-program-here does not exist: build"),
            "{error}"
        );
    }
}

//! Helpers for the workspace-level tests that run several exoteach processes together.
//!
//! A [`System`] is one isolated installation: its own instance name (from the test's name and the
//! process id), its own iceoryx2 root path and data folder under a temporary folder, configuration
//! files derived from the shipped ones (lockstep clock, no real-time privileges), and the daemon
//! and plant as child processes. Dropping it kills what still runs, reaps it, removes the
//! instance's shared-memory files and the folder, so tests run in parallel and leave nothing.
#![allow(unsafe_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use shared_types::ipc::{
    CommandSubscriber, Ipc, IpcSettings, StateSubscriber, TrackingSubscriber, remove_instance_files,
};
use shared_types::{JointCommand, JointState, TrackingSample, ValidationError};

/// The exo4 joint names, in URDF order.
pub const EXO4_JOINTS: [&str; 4] = [
    "shoulder_flexion",
    "shoulder_abduction",
    "shoulder_rotation",
    "elbow_flexion",
];

/// The plant's initial posture in the tests (the shipped plant configuration's q0).
pub const Q0: [f64; 4] = [0.0, 0.2, 0.0, 0.5];

/// The workspace's top folder.
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from(".."))
}

/// A binary of the workspace, from the target folder this test runs from (`cargo test
/// --workspace` builds them).
pub fn binary(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test> -> target/<profile>/<name>
    let profile_dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile>");
    let path = profile_dir.join(name);
    assert!(
        path.exists(),
        "{} is missing: build the workspace's binaries first (cargo test --workspace does)",
        path.display()
    );
    path
}

/// One isolated daemon + plant installation.
pub struct System {
    /// The instance name.
    pub instance: String,
    /// The temporary folder (configurations, data, iceoryx2 root, logs).
    pub dir: PathBuf,
    /// The daemon's configuration file.
    pub config: PathBuf,
    /// The plant's configuration file.
    pub plant_config: PathBuf,
    /// The iceoryx2 settings of the instance.
    pub settings: IpcSettings,
    daemon: Option<Child>,
    plant: Option<Child>,
}

fn set(table: &mut toml::Table, path: &[&str], value: toml::Value) {
    let mut table = table;
    for key in &path[..path.len() - 1] {
        table = table
            .entry(key.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .expect("a table");
    }
    table.insert(path[path.len() - 1].to_string(), value);
}

fn read_table(path: &Path) -> toml::Table {
    let text = std::fs::read_to_string(path).expect("shipped configuration");
    toml::from_str(&text).expect("shipped configuration parses")
}

/// Sets `path` to `value` in the TOML file `file` (written back).
pub fn configure(file: &Path, path: &[&str], value: toml::Value) {
    let mut table = read_table(file);
    set(&mut table, path, value);
    std::fs::write(file, toml::to_string(&table).expect("toml")).expect("write configuration");
}

impl System {
    /// A fresh installation for the test `name`, lockstep clock (nothing runs yet).
    pub fn new(name: &str) -> System {
        System::with_clock(name, "lockstep")
    }

    /// A fresh installation for the test `name` with the daemon's and the plant's `clock`
    /// ("lockstep" or "realtime").
    pub fn with_clock(name: &str, clock: &str) -> System {
        let mut short: String = name.chars().filter(|c| c.is_ascii_alphanumeric()).collect();
        short.truncate(24);
        let instance = format!("t{short}-{}", std::process::id());
        let dir = std::env::temp_dir().join(format!("exoteach-{instance}"));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("test folder");
        let root = dir.join("iox2");
        let robot = workspace().join("config/robots/exo4.urdf");
        let root_text = root.display().to_string();

        let mut daemon = read_table(&workspace().join("config/exoteach.toml"));
        let s = |v: &str| toml::Value::String(v.to_string());
        set(&mut daemon, &["instance"], s(&instance));
        set(
            &mut daemon,
            &["data"],
            s(&dir.join("data").display().to_string()),
        );
        set(&mut daemon, &["clock"], s(clock));
        set(&mut daemon, &["robot"], s(&robot.display().to_string()));
        set(&mut daemon, &["ipc", "root_path"], s(&root_text));
        set(
            &mut daemon,
            &["realtime", "fifo_priority"],
            toml::Value::Integer(0),
        );
        set(
            &mut daemon,
            &["realtime", "mlockall"],
            toml::Value::Boolean(false),
        );
        // Parallel tests on two cores can starve a plant for a good fraction of a second; only a
        // plant that is really gone should fault the loop.
        set(
            &mut daemon,
            &["lockstep_timeout_ms"],
            toml::Value::Float(1500.0),
        );
        if clock == "realtime" {
            // The same for the realtime watchdog: a shared, loaded CI machine stalls processes
            // for tens of milliseconds.
            set(
                &mut daemon,
                &["safety", "watchdog_ms"],
                toml::Value::Float(1500.0),
            );
        }
        let config = dir.join("exoteach.toml");
        std::fs::write(&config, toml::to_string(&daemon).expect("toml")).expect("write config");

        let mut plant = read_table(&workspace().join("config/plant.toml"));
        set(&mut plant, &["instance"], s(&instance));
        set(&mut plant, &["urdf"], s(&robot.display().to_string()));
        set(&mut plant, &["clock"], s(clock));
        set(&mut plant, &["ipc", "root_path"], s(&root_text));
        set(
            &mut plant,
            &["q0"],
            toml::Value::Array(Q0.iter().map(|&q| toml::Value::Float(q)).collect()),
        );
        // As the daemon: no SCHED_FIFO or mlockall in parallel tests.
        set(
            &mut plant,
            &["realtime", "fifo_priority"],
            toml::Value::Integer(0),
        );
        set(
            &mut plant,
            &["realtime", "mlockall"],
            toml::Value::Boolean(false),
        );
        let plant_config = dir.join("plant.toml");
        std::fs::write(&plant_config, toml::to_string(&plant).expect("toml")).expect("write");

        let settings = IpcSettings::new(&instance, &root).expect("ipc settings");
        System {
            instance,
            dir,
            config,
            plant_config,
            settings,
            daemon: None,
            plant: None,
        }
    }

    fn log(&self, name: &str) -> Stdio {
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(self.dir.join(name))
            .expect("log file");
        Stdio::from(file)
    }

    /// The daemon's and the plant's stderr so far (for failure messages).
    pub fn logs(&self) -> String {
        let read = |name: &str| std::fs::read_to_string(self.dir.join(name)).unwrap_or_default();
        format!(
            "--- exoteachd ---\n{}--- plant ---\n{}",
            read("daemon.log"),
            read("plant.log")
        )
    }

    /// Sets `path` (a dotted key, as a list) of the daemon's configuration file to `value`
    /// (before the daemon starts).
    pub fn configure_daemon(&self, path: &[&str], value: toml::Value) {
        let mut table = read_table(&self.config);
        set(&mut table, path, value);
        std::fs::write(&self.config, toml::to_string(&table).expect("toml")).expect("write");
    }

    /// The data folder of the daemon's configuration.
    pub fn data_dir(&self) -> PathBuf {
        self.dir.join("data")
    }

    /// The running daemon's process id.
    pub fn daemon_pid(&self) -> Option<u32> {
        self.daemon.as_ref().map(Child::id)
    }

    /// Starts the daemon and waits until it answers.
    pub fn start_daemon(&mut self) {
        self.start_daemon_with_env(&[]);
    }

    /// Starts `exoteachd` with extra environment variables (e.g. systemd's `NOTIFY_SOCKET`) and
    /// waits until it answers.
    pub fn start_daemon_with_env(&mut self, env: &[(&str, &std::ffi::OsStr)]) {
        assert!(self.daemon.is_none(), "the daemon runs already");
        let child = Command::new(binary("exoteachd"))
            .arg("--config")
            .arg(&self.config)
            .envs(env.iter().copied())
            .stdout(self.log("daemon.log"))
            .stderr(self.log("daemon.log"))
            .spawn()
            .expect("spawn exoteachd");
        self.daemon = Some(child);
        let deadline = Instant::now() + Duration::from_secs(20);
        loop {
            if self
                .cli(&["status", "--json", "--timeout-ms", "200"])
                .status
                .success()
            {
                return;
            }
            assert!(
                Instant::now() < deadline,
                "exoteachd did not start:\n{}",
                self.logs()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Runs `exoteachd` (or, with `plant`, `exoteach-plant`) expecting it to refuse to start:
    /// waits up to 20 s for its exit and returns its exit code and what it logged (panics if it
    /// is still running: it started).
    pub fn refused_start(&self, plant: bool) -> (Option<i32>, String) {
        let (name, config, log) = if plant {
            ("exoteach-plant", &self.plant_config, "plant-refused.log")
        } else {
            ("exoteachd", &self.config, "daemon-refused.log")
        };
        let mut command = Command::new(binary(name));
        if plant {
            command.arg("run");
        }
        let mut child = command
            .arg("--config")
            .arg(config)
            .stdout(self.log(log))
            .stderr(self.log(log))
            .spawn()
            .unwrap_or_else(|e| panic!("spawn {name}: {e}"));
        let deadline = Instant::now() + Duration::from_secs(20);
        let status = loop {
            if let Some(status) = child.try_wait().expect("wait") {
                break status;
            }
            if Instant::now() > deadline {
                let _ = child.kill();
                let _ = child.wait();
                panic!("{name} started instead of refusing:\n{}", self.logs());
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        let text = std::fs::read_to_string(self.dir.join(log)).unwrap_or_default();
        let _ = std::fs::remove_file(self.dir.join(log));
        (status.code(), text)
    }

    /// Starts the plant (it waits for the daemon's services); when the daemon runs, waits until
    /// the daemon runs on its fresh states (motion requests are refused before).
    pub fn start_plant(&mut self) {
        assert!(self.plant.is_none(), "the plant runs already");
        let child = Command::new(binary("exoteach-plant"))
            .arg("run")
            .arg("--config")
            .arg(&self.plant_config)
            .stdout(self.log("plant.log"))
            .stderr(self.log("plant.log"))
            .spawn()
            .expect("spawn exoteach-plant");
        self.plant = Some(child);
        if self.daemon.is_some() {
            self.wait_ready(Duration::from_secs(20));
        }
    }

    /// Waits until the daemon's status says it runs on a fresh, valid joint state.
    pub fn wait_ready(&self, timeout: Duration) -> serde_json::Value {
        let deadline = Instant::now() + timeout;
        loop {
            let status = self.status();
            if status["ready"] == true {
                return status;
            }
            assert!(
                Instant::now() < deadline,
                "no fresh joint state: {status}\n{}",
                self.logs()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Kills the plant with SIGKILL (no clean-up: its shared memory stays behind).
    pub fn kill_plant(&mut self) {
        if let Some(mut plant) = self.plant.take() {
            let _ = plant.kill();
            let _ = plant.wait();
        }
    }

    /// Sends `signal` to the daemon and returns its exit code (None: killed by a signal).
    pub fn signal_daemon(&mut self, signal: libc::c_int) -> Option<i32> {
        let daemon = self.daemon.take().expect("the daemon runs");
        self.signal(daemon, signal, "exoteachd")
    }

    /// Sends `signal` to the plant and returns its exit code (None: killed by a signal).
    pub fn signal_plant(&mut self, signal: libc::c_int) -> Option<i32> {
        let plant = self.plant.take().expect("the plant runs");
        self.signal(plant, signal, "exoteach-plant")
    }

    fn signal(&self, mut child: Child, signal: libc::c_int, what: &str) -> Option<i32> {
        // SAFETY: kill(2) on our own child's pid, which is not reaped yet (so not reused).
        unsafe { libc::kill(child.id() as libc::pid_t, signal) };
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            if let Some(status) = child.try_wait().expect("wait") {
                return status.code();
            }
            if Instant::now() > deadline {
                let _ = child.kill();
                let _ = child.wait();
                panic!(
                    "{what} did not exit after signal {signal}:\n{}",
                    self.logs()
                );
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Whether the plant process is still running.
    pub fn plant_alive(&mut self) -> bool {
        match self.plant.as_mut() {
            Some(plant) => plant.try_wait().map(|s| s.is_none()).unwrap_or(false),
            None => false,
        }
    }

    /// Uploads three demonstrations of a reach as the skill `reach` and trains it (the daemon
    /// runs).
    pub fn train_reach(&self) {
        let demos = self.write_demos();
        let paths: Vec<String> = demos.iter().map(|p| p.display().to_string()).collect();
        let mut args = vec!["upload", "reach"];
        args.extend(paths.iter().map(String::as_str));
        self.cli_ok(&args);
        self.cli_ok(&["train-skill", "reach"]);
    }

    /// Whether the daemon process is still running.
    pub fn daemon_alive(&mut self) -> bool {
        match self.daemon.as_mut() {
            Some(daemon) => daemon.try_wait().map(|s| s.is_none()).unwrap_or(false),
            None => false,
        }
    }

    /// Runs `exoteach ARGS --config .. --instance ..`.
    pub fn cli(&self, args: &[&str]) -> Output {
        Command::new(binary("exoteach"))
            .args(args)
            .arg("--config")
            .arg(&self.config)
            .arg("--instance")
            .arg(&self.instance)
            .output()
            .expect("run exoteach")
    }

    /// Runs `exoteach ARGS` and returns its stdout; panics with its stderr when it fails.
    pub fn cli_ok(&self, args: &[&str]) -> String {
        let output = self.cli(args);
        assert!(
            output.status.success(),
            "exoteach {args:?} failed: {}\n{}",
            String::from_utf8_lossy(&output.stderr),
            self.logs()
        );
        String::from_utf8_lossy(&output.stdout).into_owned()
    }

    /// `exoteach status --json`, parsed.
    pub fn status(&self) -> serde_json::Value {
        let text = self.cli_ok(&["status", "--json"]);
        serde_json::from_str(text.trim()).expect("status JSON")
    }

    /// Waits until the status's mode is `mode`.
    pub fn wait_mode(&self, mode: &str, timeout: Duration) -> serde_json::Value {
        let deadline = Instant::now() + timeout;
        loop {
            let status = self.status();
            if status["mode"] == mode {
                return status;
            }
            assert!(
                Instant::now() < deadline,
                "mode {mode} not reached: {status}\n{}",
                self.logs()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Writes three demonstrations of a reach-and-return motion at different speeds, each with
    /// rests before and after; returns their paths.
    pub fn write_demos(&self) -> Vec<PathBuf> {
        [2.0, 2.4, 2.8]
            .iter()
            .enumerate()
            .map(|(r, &duration)| {
                let path = self.dir.join(format!("reach-{r}.csv"));
                std::fs::write(&path, reach_csv(duration, 0.3 + 0.1 * r as f64)).expect("demo");
                path
            })
            .collect()
    }

    /// Opens the tracking stream (create it before the motion to record).
    pub fn tracking(&self) -> Tracking {
        let ipc =
            Ipc::new(&self.settings, &format!("test-{}", std::process::id())).expect("test node");
        let subscriber = ipc
            .open_tracking()
            .and_then(|s| s.subscriber())
            .expect("tracking subscriber");
        Tracking {
            subscriber,
            _ipc: ipc,
        }
    }

    /// Opens the command stream to the plant, as a monitor.
    pub fn commands(&self) -> Commands {
        let ipc = Ipc::new(
            &self.settings,
            &format!("test-commands-{}", std::process::id()),
        )
        .expect("test node");
        let subscriber = ipc
            .open_plant_command()
            .and_then(|s| s.subscriber())
            .expect("command subscriber");
        Commands {
            subscriber,
            _ipc: ipc,
        }
    }

    /// Opens the plant's state stream, as a monitor.
    pub fn states(&self) -> States {
        let ipc = Ipc::new(
            &self.settings,
            &format!("test-states-{}", std::process::id()),
        )
        .expect("test node");
        let subscriber = ipc
            .open_plant_state()
            .and_then(|s| s.subscriber())
            .expect("state subscriber");
        States {
            subscriber,
            _ipc: ipc,
        }
    }
}

/// Receives every message waiting on `receive` (waiting up to `timeout` for at least one);
/// panics on an invalid one.
fn drain_all<T>(
    timeout: Duration,
    mut receive: impl FnMut() -> Option<Result<T, ValidationError>>,
) -> Vec<T> {
    let deadline = Instant::now() + timeout;
    let mut out = Vec::new();
    loop {
        while let Some(msg) = receive() {
            out.push(msg.expect("a valid message"));
        }
        if !out.is_empty() || Instant::now() > deadline {
            return out;
        }
        std::thread::sleep(Duration::from_micros(200));
    }
}

/// The daemon's command stream to the plant, read by the test.
pub struct Commands {
    subscriber: CommandSubscriber,
    _ipc: Ipc,
}

impl Commands {
    /// Every command received since the last call (waiting up to `timeout` for at least one).
    pub fn drain(&self, timeout: Duration) -> Vec<JointCommand> {
        drain_all(timeout, || self.subscriber.receive().expect("receive"))
    }
}

/// The plant's state stream, read by the test.
pub struct States {
    subscriber: StateSubscriber,
    _ipc: Ipc,
}

impl States {
    /// Every state received since the last call (waiting up to `timeout` for at least one);
    /// panics on an invalid state.
    pub fn drain(&self, timeout: Duration) -> Vec<JointState> {
        drain_all(timeout, || self.subscriber.receive().expect("receive"))
    }
}

/// The reach: from Q0 out to a posture and back, `sin^2` shaped, with rests of `rest` s.
pub fn reach_csv(duration: f64, rest: f64) -> String {
    let goal = [0.9, 0.6, 0.3, 1.4];
    let rate = 200.0;
    let total = duration + 2.0 * rest;
    let n = (total * rate) as usize + 1;
    let mut text = format!("t,{}\n", EXO4_JOINTS.join(","));
    for k in 0..n {
        let t = k as f64 / rate;
        let phase = ((t - rest) / duration).clamp(0.0, 1.0);
        let s = (std::f64::consts::PI * phase).sin().powi(2);
        let q: Vec<String> = (0..4)
            .map(|i| format!("{:.9}", Q0[i] + (goal[i] - Q0[i]) * s))
            .collect();
        text.push_str(&format!("{t:.4},{}\n", q.join(",")));
    }
    text
}

/// The daemon's configuration as shipped (`config/exoteach.toml`).
pub fn shipped_config() -> exoteachd::config::DaemonConfig {
    exoteachd::config::DaemonConfig::load(
        &workspace().join("config/exoteach.toml"),
        &exoteachd::config::Overrides::default(),
    )
    .expect("shipped configuration")
}

/// A skill trained on three reaches ([`reach_csv`] of 2.0, 2.4 and 2.8 s).
pub fn reach_skill() -> exoteach_learn::skill::Skill {
    let demos: Vec<exoteach_learn::demo::Demo> = (0..3)
        .map(|r| {
            let csv = reach_csv(2.0 + 0.4 * r as f64, 0.3);
            exoteach_learn::demo::Demo::parse_csv(&csv, &format!("demo {r}")).expect("demo")
        })
        .collect();
    let config = exoteach_learn::config::LearnConfig::default();
    exoteach_learn::train::train(&demos, &config, None, 1, &mut |_| {}).expect("train")
}

impl Drop for System {
    fn drop(&mut self) {
        for child in [self.daemon.take(), self.plant.take()]
            .into_iter()
            .flatten()
        {
            let mut child = child;
            let _ = child.kill();
            let _ = child.wait();
        }
        let _ = remove_instance_files(&self.settings);
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// The daemon's tracking stream, read by the test.
pub struct Tracking {
    subscriber: TrackingSubscriber,
    _ipc: Ipc,
}

impl Tracking {
    /// Reads samples until `done` says so for the last one (or the timeout); panics on an invalid
    /// sample, or when over a tenth of the cycles were lost. A lockstep daemon never waits for a
    /// reader, and the tracking stream drops the oldest samples of one that falls a whole buffer
    /// behind (by design), which a test process descheduled for ~40 ms on a loaded two-core
    /// machine does: the callers use the samples' own cycle numbers and modes, not their count.
    pub fn collect(
        &self,
        timeout: Duration,
        mut done: impl FnMut(&TrackingSample) -> bool,
    ) -> Vec<TrackingSample> {
        let deadline = Instant::now() + timeout;
        let mut samples: Vec<TrackingSample> = Vec::new();
        // Polled like the lockstep processes poll (yield, then sleep): a lockstep daemon writes
        // a sample every ~10 us, and a reader that sleeps on a busy machine can fall a whole
        // buffer (4096 samples on lockstep) behind.
        let mut backoff = shared_types::time::Backoff::new();
        let mut lost = 0;
        loop {
            if self.subscriber.has_samples().expect("poll") {
                backoff.reset();
            }
            while let Some(sample) = self.subscriber.receive().expect("receive") {
                let sample = sample.expect("valid tracking sample");
                if let Some(last) = samples.last() {
                    assert!(sample.seq > last.seq, "tracking went back: {sample:?}");
                    lost += sample.seq - last.seq - 1;
                }
                let stop = done(&sample);
                samples.push(sample);
                if stop {
                    let cycles = samples.len() as u64 + lost;
                    if lost > 0 {
                        eprintln!("tracking: {lost} of {cycles} samples lost by this reader");
                    }
                    assert!(
                        lost * 10 <= cycles,
                        "tracking: {lost} of {cycles} samples lost"
                    );
                    return samples;
                }
            }
            assert!(
                Instant::now() < deadline,
                "tracking: condition not met after {} samples",
                samples.len()
            );
            backoff.wait();
        }
    }
}

/// RMS of `q_des - q` over `samples`, per joint, in degrees.
pub fn rms_error_deg(samples: &[TrackingSample]) -> [f64; 4] {
    let mut sum = [0.0; 4];
    for s in samples {
        for (i, acc) in sum.iter_mut().enumerate() {
            let e = s.q_des[i] - s.q[i];
            *acc += e * e;
        }
    }
    sum.map(|acc| (acc / samples.len().max(1) as f64).sqrt().to_degrees())
}

//! Helpers of the tests that run the plant process over real iceoryx2 services: a scratch
//! instance that removes its files when dropped, the daemon's side of the plant's services, and a
//! child-process guard so that no plant outlives its test.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use shared_types::ipc::{
    self, CommandPublisher, Ipc, IpcSettings, PlantCommandService, PlantInteractionService,
    PlantStateService, StateSubscriber,
};

/// The plant binary under test.
pub const PLANT: &str = env!("CARGO_BIN_EXE_exoteach-plant");

/// A test's instance, root path and scratch folder; removes everything when dropped (also when
/// the test fails).
pub struct Scratch {
    /// The test's own instance and root path.
    pub settings: IpcSettings,
    /// The test's scratch folder (the root path is inside it).
    pub dir: PathBuf,
}

impl Scratch {
    /// The instance `plant_<test>_<pid>` with its root path in a fresh scratch folder.
    pub fn new(test: &str) -> Scratch {
        let instance = format!("plant_{test}_{}", std::process::id());
        let dir = std::env::temp_dir().join(format!("exoteach-test-{instance}"));
        std::fs::create_dir_all(&dir).unwrap();
        let settings = IpcSettings::new(&instance, dir.join("iceoryx2")).unwrap();
        Scratch { settings, dir }
    }

    /// Writes `plant.toml` with this instance, the robot `urdf`, the top-level keys `body` and
    /// this root path; returns its path.
    pub fn write_config(&self, urdf: &Path, body: &str) -> PathBuf {
        let path = self.dir.join("plant.toml");
        let text = format!(
            "instance = {:?}\nurdf = {:?}\n{body}\n[ipc]\nroot_path = {:?}\n",
            self.settings.instance(),
            urdf.display().to_string(),
            self.settings.root_path().display().to_string(),
        );
        std::fs::write(&path, text).unwrap();
        path
    }

    /// The instance's files other than iceoryx2's node counter (`.global_mgmt`), which may stay
    /// until the scratch is dropped.
    pub fn leftover_files(&self) -> Vec<PathBuf> {
        ipc::instance_files(&self.settings)
            .into_iter()
            .filter(|p| !p.to_string_lossy().ends_with(".global_mgmt"))
            .collect()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = ipc::remove_instance_files(&self.settings);
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// The daemon's side of the plant's services: it creates all three, subscribes to the states
/// and publishes commands (the interaction service is created for the plant to open).
pub struct DaemonSide {
    /// The state subscriber.
    pub states: StateSubscriber,
    /// The command publisher.
    pub commands: CommandPublisher,
    /// The interaction service (for a test that also plays the human).
    pub interaction: PlantInteractionService,
    // Ports before their services before the node: fields drop in declaration order.
    _state: PlantStateService,
    _command: PlantCommandService,
    _ipc: Ipc,
}

impl DaemonSide {
    /// Creates the plant's services on `settings` as node `test-daemon`.
    pub fn new(settings: &IpcSettings) -> DaemonSide {
        let ipc = Ipc::new(settings, "test-daemon").unwrap();
        let state = ipc.create_plant_state().unwrap();
        let command = ipc.create_plant_command().unwrap();
        let interaction = ipc.create_plant_interaction().unwrap();
        DaemonSide {
            states: state.subscriber().unwrap(),
            commands: command.publisher().unwrap(),
            interaction,
            _state: state,
            _command: command,
            _ipc: ipc,
        }
    }
}

/// The plant child process; killed and reaped if a test fails before stopping it, so that no
/// plant outlives its test.
pub struct Plant(pub Child);

impl Plant {
    /// Starts `exoteach-plant run --config CONFIG [--clock CLOCK]` with stderr piped.
    pub fn spawn(config: &Path, clock: Option<&str>) -> Plant {
        let mut command = Command::new(PLANT);
        command.args(["run", "--config"]).arg(config);
        if let Some(clock) = clock {
            command.args(["--clock", clock]);
        }
        Plant(command.stderr(Stdio::piped()).spawn().unwrap())
    }

    /// Everything the plant wrote to stderr (call once it has exited).
    pub fn stderr(&mut self) -> String {
        let mut err = String::new();
        if let Some(mut pipe) = self.0.stderr.take() {
            pipe.read_to_string(&mut err).unwrap();
        }
        err
    }

    /// Stops the plant with `signal`, asserts that it exits 0 and returns its stderr (the report).
    pub fn stop(mut self, signal: libc::c_int) -> String {
        // SAFETY: kill(2) with the pid of a child we spawned and have not reaped yet (so the pid
        // cannot have been reused by another process).
        assert_eq!(unsafe { libc::kill(self.0.id() as libc::pid_t, signal) }, 0);
        let status = self.0.wait().unwrap();
        let err = self.stderr();
        assert!(
            status.success(),
            "the plant must exit 0 on signal {signal}: {status}: {err}"
        );
        eprintln!("{err}");
        err
    }
}

impl Drop for Plant {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

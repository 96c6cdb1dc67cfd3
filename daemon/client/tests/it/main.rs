//! The client against a stand-in daemon on a thread, over real iceoryx2 shared memory on each
//! test's own instance: answers, refusals, resends, timeouts, uploads, status and tracking.

mod client;

use std::path::PathBuf;
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use shared_types::ipc::{
    self, ControlService, DemosService, Ipc, IpcSettings, StatusService, TrackingService,
};

/// A test's own instance; its files are removed when dropped, also when the test fails.
pub struct Instance(pub IpcSettings);

impl Instance {
    /// Unique settings per test and process, so tests run in parallel and never meet.
    pub fn new(test: &str) -> Instance {
        let instance = format!("client_{test}_{}", std::process::id());
        let root: PathBuf = std::env::temp_dir().join(format!("exoteach-test-{instance}"));
        Instance(IpcSettings::new(&instance, root).expect("settings"))
    }

    /// The files of the instance still there (iceoryx2's per-instance counter aside).
    pub fn files_left(&self) -> Vec<PathBuf> {
        ipc::instance_files(&self.0)
            .into_iter()
            .filter(|p| !p.to_string_lossy().ends_with(".global_mgmt"))
            .collect()
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        let _ = ipc::remove_instance_files(&self.0);
        let _ = std::fs::remove_dir_all(self.0.root_path());
    }
}

/// The services a daemon creates, on the stand-in's own node.
pub struct Services {
    /// The node.
    pub ipc: Ipc,
    /// `control`.
    pub control: ControlService,
    /// `demos`.
    pub demos: DemosService,
    /// `status`.
    pub status: StatusService,
    /// `tracking`.
    pub tracking: TrackingService,
}

/// A stand-in daemon: `serve` runs on its own thread once every service exists.
pub fn stand_in<T: Send + 'static>(
    settings: &IpcSettings,
    serve: impl FnOnce(&Services) -> T + Send + 'static,
) -> JoinHandle<T> {
    let settings = settings.clone();
    let (ready, created) = mpsc::channel();
    let handle = std::thread::spawn(move || {
        let ipc = Ipc::new(&settings, "stand-in-daemon").expect("node");
        let services = Services {
            control: ipc.create_control().expect("control"),
            demos: ipc.create_demos().expect("demos"),
            status: ipc.create_status().expect("status"),
            tracking: ipc.create_tracking().expect("tracking"),
            ipc,
        };
        ready.send(()).expect("the test waits");
        serve(&services)
    });
    created
        .recv_timeout(Duration::from_secs(20))
        .expect("the stand-in created its services");
    handle
}

/// Calls `f` every 100 us until it yields, for at most 10 s.
pub fn poll<T>(what: &str, mut f: impl FnMut() -> Option<T>) -> T {
    let started = Instant::now();
    loop {
        if let Some(value) = f() {
            return value;
        }
        assert!(
            started.elapsed() < Duration::from_secs(10),
            "no {what} within 10 s"
        );
        std::thread::sleep(Duration::from_micros(100));
    }
}

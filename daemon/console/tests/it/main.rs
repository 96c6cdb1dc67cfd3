//! The console against a real daemon and the simulated plant (lockstep, each test on its own
//! instance and folder): the API, the stream and the security rules over HTTP, and the page in
//! headless Chromium.

mod api;
mod browser;
mod http;

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use exoteach_console::{Gateway, Settings, Token, daemon_joints};
use exoteach_system_tests::System;
use exoteachd::config::{DaemonConfig, Overrides};

/// The token of the tests' gateways.
pub const TOKEN: &str = "console-test-token-0123456789";

/// A daemon, its plant and a gateway with [`TOKEN`]. The gateway goes first (fields drop in
/// order): its nodes are closed before the system removes the instance's files.
pub struct Console {
    /// The gateway.
    pub gateway: Gateway,
    /// The daemon and the plant.
    pub system: System,
}

/// A gateway to `system`'s daemon on a free loopback port, with `token` if given, knowing the
/// daemon's configuration as `exoteach console --config` does.
pub fn gateway(system: &System, token: Option<&str>) -> Gateway {
    let config = DaemonConfig::load(&system.config, &Overrides::default()).expect("the config");
    Gateway::start(Settings {
        ipc: system.settings.clone(),
        data_dir: Some(system.dir.join("data")),
        joints: daemon_joints(&config).expect("the robot's joints"),
        listen: SocketAddr::from(([127, 0, 0, 1], 0)),
        token: token.map(|t| Token::new(t).expect("a valid token")),
        timeout: Duration::from_secs(5),
    })
    .expect("the gateway starts")
}

impl Console {
    /// Starts the daemon, the plant and the gateway for the test `name`. Lockstep: on a loaded
    /// machine a realtime loop is late, and a late loop may fault a fast motion.
    pub fn start(name: &str) -> Console {
        Console::start_with(name, |_| {})
    }

    /// Like [`Console::start`], with `prepare` run on the system's folder before the daemon
    /// starts (to leave files in its data folder).
    pub fn start_with(name: &str, prepare: impl FnOnce(&System)) -> Console {
        let mut system = System::new(name);
        prepare(&system);
        system.start_daemon();
        system.start_plant();
        let gateway = gateway(&system, Some(TOKEN));
        Console { gateway, system }
    }

    /// The gateway's address.
    pub fn address(&self) -> SocketAddr {
        self.gateway.address()
    }

    /// `GET path` with the token.
    pub fn get(&self, path: &str) -> http::Answer {
        http::request(
            self.address(),
            "GET",
            path,
            &[("Authorization", &bearer())],
            b"",
        )
    }

    /// `POST path` with the token and a JSON `body`.
    pub fn post(&self, path: &str, body: &str) -> http::Answer {
        let headers = [
            ("Authorization", bearer()),
            ("Content-Type", "application/json".into()),
        ];
        let headers: Vec<(&str, &str)> = headers.iter().map(|(n, v)| (*n, v.as_str())).collect();
        http::request(self.address(), "POST", path, &headers, body.as_bytes())
    }

    /// The daemon's mode, as `exoteach status --json` tells it.
    pub fn mode(&self) -> String {
        self.system.status()["mode"]
            .as_str()
            .expect("a mode")
            .to_owned()
    }

    /// Waits up to 30 s until `check` holds for the daemon's status document.
    pub fn wait_status(
        &self,
        what: &str,
        check: impl Fn(&serde_json::Value) -> bool,
    ) -> serde_json::Value {
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            let status = self.system.status();
            if check(&status) {
                return status;
            }
            assert!(
                Instant::now() < deadline,
                "{what} not reached: {status}\n{}",
                self.system.logs()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

/// The `Authorization` header's value.
pub fn bearer() -> String {
    format!("Bearer {TOKEN}")
}

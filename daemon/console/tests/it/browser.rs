//! The page in headless Chromium over WebDriver (chromedriver): it shows the mode, refuses a
//! wrong token, holds, uploads through the picker and by drag and drop, labels the joints by
//! name, trains with progress and shows the training time, plays while the plot moves, and STOP
//! (the button, Escape and the space bar) stops the daemon. Skipped with a
//! message only when Chromium is missing outside CI (with `CI` set it fails instead).

use std::net::{SocketAddr, TcpListener};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use base64::Engine;
use exoteach_client::{Client, Mode};
use exoteach_system_tests::{EXO4_JOINTS, reach_csv, reach_skill};
use exoteach_test_support::TempDir;
use serde_json::{Value, json};

use super::http;
use super::{Console, TOKEN};

/// The WebDriver key of Escape.
const ESCAPE: &str = "\u{E00C}";
/// How the browser starts: headless, no sandbox (root in CI), nothing from the network.
const FLAGS: [&str; 9] = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=1280,1500",
];

/// `name` on the `PATH`.
fn on_path(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join(name))
        .find(|p| p.is_file())
}

/// Chromium and chromedriver, or the reason the test cannot run.
fn browser() -> Result<(PathBuf, PathBuf), String> {
    let chromium = on_path("chromium")
        .or_else(|| on_path("chromium-browser"))
        .ok_or("chromium is not installed (apt-get install chromium chromium-driver)")?;
    let driver = on_path("chromedriver")
        .ok_or("chromedriver is not installed (apt-get install chromium-driver)")?;
    Ok((chromium, driver))
}

/// A chromedriver process and one browser session, both ended when dropped.
struct Driver {
    address: SocketAddr,
    session: String,
    process: Child,
    _profile: TempDir,
}

impl Driver {
    fn start(chromium: &Path, driver: &Path) -> Driver {
        let port = TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .expect("a free port")
            .port();
        let process = Command::new(driver)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("chromedriver starts");
        let address = SocketAddr::from(([127, 0, 0, 1], port));
        let deadline = Instant::now() + Duration::from_secs(20);
        while std::net::TcpStream::connect(address).is_err() {
            assert!(Instant::now() < deadline, "chromedriver does not listen");
            std::thread::sleep(Duration::from_millis(50));
        }
        let profile = TempDir::new("exoteach-console-chromium");
        let mut args: Vec<String> = FLAGS.iter().map(|f| f.to_string()).collect();
        args.push(format!("--user-data-dir={}", profile.path().display()));
        let capabilities = json!({ "capabilities": { "alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": { "binary": chromium, "args": args },
        }}});
        let mut driver = Driver {
            address,
            session: String::new(),
            process,
            _profile: profile,
        };
        let created = driver.call("POST", "/session", &capabilities);
        driver.session = created["sessionId"]
            .as_str()
            .unwrap_or_else(|| panic!("no session: {created}"))
            .to_owned();
        driver
    }

    /// A WebDriver call; its `value`.
    fn call(&self, method: &str, path: &str, body: &Value) -> Value {
        let body = body.to_string();
        let headers = [("Content-Type", "application/json")];
        let answer = http::request(self.address, method, path, &headers, body.as_bytes());
        let value = answer.json();
        assert_eq!(answer.status, 200, "{method} {path}: {value}");
        value.get("value").cloned().unwrap_or(value)
    }

    fn session(&self, method: &str, path: &str, body: &Value) -> Value {
        self.call(method, &format!("/session/{}{path}", self.session), body)
    }

    fn open(&self, url: &str) {
        self.session("POST", "/url", &json!({ "url": url }));
    }

    /// The element `css` selects.
    fn element(&self, css: &str) -> String {
        let found = self.session(
            "POST",
            "/element",
            &json!({ "using": "css selector", "value": css }),
        );
        found
            .as_object()
            .and_then(|o| o.values().next())
            .and_then(Value::as_str)
            .unwrap_or_else(|| panic!("no element {css}: {found}"))
            .to_owned()
    }

    fn click(&self, css: &str) {
        let id = self.element(css);
        self.session("POST", &format!("/element/{id}/click"), &json!({}));
    }

    fn type_into(&self, css: &str, text: &str) {
        let id = self.element(css);
        self.session("POST", &format!("/element/{id}/clear"), &json!({}));
        self.session(
            "POST",
            &format!("/element/{id}/value"),
            &json!({ "text": text }),
        );
    }

    /// Clicks the element `css` with the pointer: moves to its middle, presses and releases.
    fn tap(&self, css: &str) {
        let script = format!(
            "const r = document.querySelector({css:?}).getBoundingClientRect(); \
             return [Math.round(r.x + r.width / 2), Math.round(r.y + r.height / 2)]"
        );
        let at = self.script(&script);
        let actions = json!({ "actions": [{ "type": "pointer", "id": "mouse",
            "parameters": { "pointerType": "mouse" }, "actions": [
            { "type": "pointerMove", "origin": "viewport", "x": at[0], "y": at[1] },
            { "type": "pointerDown", "button": 0 }, { "type": "pointerUp", "button": 0 },
        ]}]});
        self.session("POST", "/actions", &actions);
    }

    /// Presses and releases `key` on the page.
    fn press(&self, key: &str) {
        let actions = json!({ "actions": [{ "type": "key", "id": "keyboard", "actions": [
            { "type": "keyDown", "value": key }, { "type": "keyUp", "value": key },
        ]}]});
        self.session("POST", "/actions", &actions);
    }

    /// Runs `script` in the page; its result.
    fn script(&self, script: &str) -> Value {
        self.script_with(script, &[])
    }

    /// Runs `script` in the page with `args` as its `arguments`; its result.
    fn script_with(&self, script: &str, args: &[Value]) -> Value {
        self.session(
            "POST",
            "/execute/sync",
            &json!({ "script": script, "args": args }),
        )
    }

    fn text(&self, id: &str) -> String {
        let script = format!("return document.getElementById({id:?}).textContent");
        self.script(&script).as_str().unwrap_or("").to_owned()
    }

    /// Waits up to 30 s until `check` holds, re-reading with `read`.
    fn wait<T: std::fmt::Debug>(
        &self,
        what: &str,
        read: impl Fn() -> T,
        check: impl Fn(&T) -> bool,
    ) -> T {
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            let value = read();
            if check(&value) {
                return value;
            }
            assert!(Instant::now() < deadline, "{what}: still {value:?}");
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn screenshot(&self) -> Vec<u8> {
        let data = self.session("GET", "/screenshot", &json!({}));
        base64::engine::general_purpose::STANDARD
            .decode(data.as_str().expect("base64"))
            .expect("a PNG in base64")
    }
}

impl Drop for Driver {
    fn drop(&mut self) {
        if !self.session.is_empty() {
            let path = format!("/session/{}", self.session);
            let _ = http::request(self.address, "DELETE", &path, &[], b"");
        }
        let _ = self.process.kill();
        let _ = self.process.wait();
    }
}

/// Reads the daemon's mode as a client sees it every millisecond until it is `mode` (at most
/// 10 s; then fails with what the page says): for a mode that lasts, as hold does.
fn until_mode(driver: &Driver, client: &Client, mode: Mode) {
    let started = Instant::now();
    let mut stream = client.status_stream().expect("status");
    loop {
        let status = stream.newest().expect("status");
        if status.is_some_and(|s| s.mode == mode.as_u32()) {
            return;
        }
        if started.elapsed() > Duration::from_secs(10) {
            let shown = (driver.text("mode"), driver.text("message"));
            panic!("mode {mode} not reached: the page shows {shown:?}, the daemon {status:?}");
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Makes a named pipe at `path` (what the daemon then opens blocks until a writer opens it),
/// with coreutils' `mkfifo`.
fn make_pipe(path: &Path) {
    let made = Command::new("mkfifo")
        .arg(path)
        .status()
        .expect("mkfifo runs");
    assert!(made.success(), "mkfifo {}: {made}", path.display());
}

/// Starts playing `reach` from the page and waits for the daemon's answer there: mode play.
/// Not for a status saying play: in lockstep a play may pass between two statuses.
fn play(driver: &Driver) {
    driver.script("document.getElementById('message').textContent = ''");
    driver.click("#play");
    driver.wait(
        "the daemon's answer to play",
        || driver.text("message"),
        |t| t.starts_with("Play: mode play"),
    );
}

/// Watches the daemon's status on a thread of its own from now on (it returns once watching) and
/// tells when it first showed `mode`: so that a WebDriver call's own time is not counted.
fn watch_for(
    settings: &exoteach_client::IpcSettings,
    mode: Mode,
) -> std::thread::JoinHandle<SystemTime> {
    let settings = settings.clone();
    let (watching, ready) = std::sync::mpsc::channel();
    let watcher = std::thread::spawn(move || {
        let client = Client::builder(settings)
            .node_name("console-browser-watch")
            .create()
            .expect("client");
        let mut stream = client.status_stream().expect("status");
        let _ = stream.newest();
        watching.send(()).expect("the test waits");
        let started = Instant::now();
        loop {
            if stream
                .newest()
                .expect("status")
                .is_some_and(|s| s.mode == mode.as_u32())
            {
                return SystemTime::now();
            }
            assert!(
                started.elapsed() < Duration::from_secs(10),
                "mode {mode} not reached"
            );
            std::thread::sleep(Duration::from_millis(1));
        }
    });
    ready.recv().expect("the watcher started");
    watcher
}

/// From the page's press of STOP (its clock, ms since the epoch) to `seen`.
fn since_stop_pressed(driver: &Driver, seen: SystemTime) -> Duration {
    let pressed = driver.script("return window.exoteachConsole.stopPressed()");
    let pressed = UNIX_EPOCH + Duration::from_millis(pressed.as_u64().expect("a press"));
    seen.duration_since(pressed).unwrap_or_default()
}

#[test]
fn the_page_teaches_trains_plays_and_stops_in_headless_chromium() {
    let (chromium, chromedriver) = match browser() {
        Ok(found) => found,
        Err(reason) if std::env::var_os("CI").is_none() => {
            eprintln!("SKIPPED the browser test: {reason}");
            return;
        }
        Err(reason) => panic!("CI must run the browser test: {reason}"),
    };
    // A skill file from before training times were recorded: its training time is unknown.
    let console = Console::start_with("cbrowser", |system| {
        let skills = system.data_dir().join("skills");
        std::fs::create_dir_all(&skills).expect("skills folder");
        let old = reach_skill().to_toml_string().expect("toml");
        std::fs::write(skills.join("wave.toml"), old).expect("write");
    });
    console.wait_status("ready", |s| s["ready"] == true);
    let client = Client::builder(console.system.settings.clone())
        .node_name("console-browser-test")
        .create()
        .expect("client");
    let driver = Driver::start(&chromium, &chromedriver);
    driver.open(&format!("http://{}/", console.address()));

    // A wrong token is refused, and the buttons change nothing without the right one.
    driver.wait(
        "the login",
        || driver.script("return !document.getElementById('login').hidden"),
        |v| v == &json!(true),
    );
    driver.type_into("#login-token", "console-test-token-wrong-000000");
    driver.click("#login-submit");
    driver.wait(
        "the refusal",
        || driver.text("login-error"),
        |t| t.contains("wrong token"),
    );
    let before = console.mode();
    driver.script("document.getElementById('hold').click()");
    driver.wait(
        "the refusal of hold",
        || driver.text("message"),
        |t| t.contains("unauthorized"),
    );
    assert_eq!(
        console.mode(),
        before,
        "a call without the token changed the mode"
    );
    driver.type_into("#login-token", TOKEN);
    driver.click("#login-submit");

    // The page shows the daemon's mode.
    let mode = console.mode();
    driver.wait("the mode", || driver.text("mode"), |t| t == &mode);

    // Hold sets hold.
    driver.click("#hold");
    until_mode(&driver, &client, Mode::Hold);
    driver.wait("hold on the page", || driver.text("mode"), |t| t == "hold");

    // Three demonstrations through the picker, and one malformed file whose refusal is shown.
    let demos = console.system.write_demos();
    let broken = console.system.dir.join("broken.csv");
    std::fs::write(&broken, "t,shoulder_flexion\n0,0\n0.01,zero\n").expect("write");
    driver.type_into("#upload-skill", "reach");
    let files: Vec<String> = demos
        .iter()
        .chain([&broken])
        .map(|p| p.display().to_string())
        .collect();
    let picker = driver.element("#upload-file");
    driver.session(
        "POST",
        &format!("/element/{picker}/value"),
        &json!({ "text": files.join("\n") }),
    );
    driver.wait(
        "three stored, one refused",
        || driver.script("return [...document.querySelectorAll('#upload-results li')].map(l => l.className + ' ' + l.textContent)"),
        |v| v.as_array().is_some_and(|items| items.len() == 4 && items.iter().all(|i| !i.as_str().unwrap_or("").contains("uploading"))),
    );
    let results = driver.script("return [...document.querySelectorAll('#upload-results li')].map(l => [l.className, l.textContent])");
    let results = results.as_array().expect("results");
    let refused: Vec<&Value> = results.iter().filter(|r| r[0] == "refused").collect();
    assert_eq!(refused.len(), 1, "{results:?}");
    let reason = refused[0][1].as_str().unwrap_or("");
    assert!(
        reason.contains("broken.csv") && reason.contains("line 3"),
        "{reason}"
    );
    assert_eq!(
        results.iter().filter(|r| r[0] == "stored").count(),
        3,
        "{results:?}"
    );
    driver.wait(
        "three demonstrations on the page",
        || driver.script("const r = document.querySelector('#skills tr[data-skill=reach] .demos'); return r && r.textContent"),
        |v| v == &json!("3"),
    );
    assert_eq!(console.system.status()["skills"][0]["demos"], 3);

    // Drag and drop: files built in the page, dropped on the drop zone; the malformed one's
    // refusal is shown next to its name, the good one becomes demonstration 4.
    let dropped = driver.script_with(
        "const [good, bad] = arguments; const files = new DataTransfer();          files.items.add(new File([good], 'dropped.csv', { type: 'text/csv' }));          files.items.add(new File([bad], 'dropped-broken.csv', { type: 'text/csv' }));          const zone = document.getElementById('drop');          for (const type of ['dragenter', 'dragover', 'drop'])            zone.dispatchEvent(new DragEvent(type, { dataTransfer: files, bubbles: true, cancelable: true }));          return files.files.length",
        &[json!(reach_csv(2.2, 0.3)), json!("t,shoulder_flexion\n0,0\n0.01\n")],
    );
    assert_eq!(dropped, json!(2));
    let page = &driver;
    let outcome = |name: &'static str| {
        move || {
            let script = format!(
                "const item = [...document.querySelectorAll('#upload-results li')]                  .find(l => l.textContent.startsWith({name:?} + ':'));                  return item ? [item.className, item.textContent] : null"
            );
            page.script(&script)
        }
    };
    let settled = |v: &Value| v[0] == "stored" || v[0] == "refused";
    let good = driver.wait("the dropped demonstration", outcome("dropped.csv"), settled);
    assert_eq!(good[0], "stored", "{good}");
    let bad = driver.wait(
        "the dropped broken file",
        outcome("dropped-broken.csv"),
        settled,
    );
    assert_eq!(bad[0], "refused", "{bad}");
    assert!(
        bad[1].as_str().is_some_and(|t| t.contains("line 3")),
        "{bad}"
    );
    driver.wait(
        "four demonstrations on the page",
        || driver.script("const r = document.querySelector('#skills tr[data-skill=reach] .demos'); return r && r.textContent"),
        |v| v == &json!("4"),
    );
    assert_eq!(console.system.status()["skills"][0]["demos"], 4);
    assert!(console.system.dir.join("data/demos/reach/4.csv").is_file());

    // The joints are labelled by the daemon's names: the columns of the demonstrations it took.
    let joints = EXO4_JOINTS;
    let labels = driver.wait(
        "the joints' labels",
        || driver.script("return [...document.querySelectorAll('#plots figcaption')].map(c => c.textContent)"),
        |v| v.as_array().is_some_and(|l| l.len() == joints.len() + 1),
    );
    for (label, joint) in labels.as_array().expect("labels").iter().zip(&joints) {
        assert_eq!(label, &json!(format!("{joint}: q and q* (rad)")));
    }
    let legend = labels[joints.len()].as_str().unwrap_or("");
    assert!(joints.iter().all(|j| legend.contains(j)), "{legend}");

    // Train: the progress shows, and it ends trained.
    // The list held `wave` first (the select keeps it): reach is chosen.
    driver.wait(
        "reach to choose",
        || driver.script("const s = document.getElementById('skill-select'); s.value = 'reach'; return s.value"),
        |v| v == &json!("reach"),
    );
    // The training is held at its start, whatever the machine's speed: its last demonstration
    // becomes a pipe that the test fills only once the page shows the training running (a
    // training of a few frames could otherwise pass between two looks at the page).
    let held = console.system.dir.join("data/demos/reach/4.csv");
    let text = std::fs::read(&held).expect("demonstration 4");
    std::fs::remove_file(&held).expect("remove");
    make_pipe(&held);
    driver.click("#train");
    let training = || {
        driver.script(
            "return [document.getElementById('training-state').textContent, document.getElementById('train-progress').value]",
        )
    };
    let running = driver.wait("the training running on the page", training, |v| {
        v[0] == "running"
    });
    assert_eq!(running[1].as_f64(), Some(0.0), "{running}");
    // The write ends once the daemon has read the pipe.
    let release = std::thread::spawn(move || std::fs::write(&held, text));
    let done = driver.wait("the training done on the page", training, |v| {
        v[0] == "done"
    });
    assert_eq!(done[1].as_f64(), Some(1.0), "{done}");
    release
        .join()
        .expect("writer")
        .expect("the daemon read the pipe");
    let row = |skill: &str| {
        let script = format!(
            "const r = document.querySelector('#skills tr[data-skill={skill}]');              return r && [r.querySelector('.trained').textContent, r.querySelector('.training').textContent]"
        );
        move || page.script(&script)
    };
    let shown = driver.wait("trained on the page", row("reach"), |v| v[0] == "yes");
    let training_s = console.system.status()["skills"][0]["training_s"]
        .as_f64()
        .expect("a training time");
    assert_eq!(shown[1], json!(format!("{training_s:.2} s")), "{shown}");
    assert_eq!(row("wave")(), json!(["yes", "unknown"]));

    // Play moves the plotted joints; a screenshot during playback. In lockstep the simulation
    // runs many times faster than the wall clock: the page's 10 s of plot pass in a fraction of
    // a second, between two looks of the test, so the test reads the range of every sample the
    // page received, and plays at a quarter of the taught speed (more frames show the motion).
    driver.script(
        "window.exoteachConsole.mark(); const speed = document.getElementById('speed'); \
         speed.value = '0.25'; speed.dispatchEvent(new Event('input'))",
    );
    assert_eq!(driver.text("speed-value"), "0.25");
    play(&driver);
    let elbow_span = "const e = window.exoteachConsole.extremes()[3]; return e ? e[1] - e[0] : 0";
    driver.wait(
        "the plotted elbow to move",
        || driver.script(elbow_span).as_f64().unwrap_or(0.0),
        |span| *span > 0.5,
    );
    let png = driver.screenshot();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let shot = std::env::var_os("EXOTEACH_CONSOLE_SCREENSHOT")
        .map(PathBuf::from)
        .unwrap_or_else(|| console.system.dir.join("console.png"));
    std::fs::write(&shot, &png).expect("write the screenshot");

    // STOP: the button (pressed with the pointer), Escape and the space bar each stop the
    // daemon. The latency runs from the page's press to the daemon's status saying idle (which
    // it publishes every 20 ms); it is reported, not asserted.
    let mut latencies = Vec::new();
    let settings = console.system.settings.clone();
    let watch = watch_for(&settings, Mode::Idle);
    driver.tap("#stop");
    let seen = watch.join().expect("idle");
    latencies.push(("button", since_stop_pressed(&driver, seen)));
    for (name, key) in [("Escape", ESCAPE), ("space", " ")] {
        play(&driver);
        let watch = watch_for(&settings, Mode::Idle);
        driver.press(key);
        let seen = watch.join().expect("idle");
        latencies.push((name, since_stop_pressed(&driver, seen)));
    }
    eprintln!("STOP, from the press to idle in the daemon's status: {latencies:?}");
    // Idle it stays: the space bar did not also press the focused Play button.
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(console.mode(), "idle");

    // The page says plainly when the daemon is gone, and then when the gateway is.
    let Console {
        gateway,
        mut system,
    } = console;
    system.signal_daemon(libc::SIGTERM);
    let connection = || driver.text("connection");
    driver.wait("the daemon gone", connection, |t| {
        t.contains("daemon is gone")
    });
    let banner = "return document.getElementById('banner').hidden ? '' : document.getElementById('banner').textContent";
    assert!(
        driver
            .script(banner)
            .as_str()
            .is_some_and(|b| b.contains("Not connected"))
    );
    drop(gateway);
    driver.wait("the gateway gone", connection, |t| t.contains("gateway"));
}

//! The HTTP API and the stream against a real daemon and plant.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use exoteach_console::{ConsoleError, Gateway, Settings, Token};
use exoteach_system_tests::{EXO4_JOINTS, System, reach_csv, reach_skill};
use serde_json::Value;

use super::http::{self, Events};
use super::{Console, TOKEN, bearer, gateway};

/// The daemon is ready (its plant connected): motion requests are taken.
fn ready(console: &Console) -> Value {
    console.wait_status("ready", |s| s["ready"] == true)
}

/// The keys of a JSON object, sorted.
fn keys(value: &Value) -> Vec<String> {
    let mut keys: Vec<String> = value
        .as_object()
        .map(|o| o.keys().cloned().collect())
        .unwrap_or_default();
    keys.sort();
    keys
}

#[test]
fn the_status_is_the_document_of_exoteach_status_json() {
    let console = Console::start("cstatus");
    ready(&console);
    let answer = console.get("/api/status");
    assert_eq!(answer.status, 200, "{}", answer.text());
    let ours = answer.json();
    let cli = console.system.status();
    assert_eq!(keys(&ours), keys(&cli));
    assert_eq!(keys(&ours["lateness_ns"]), keys(&cli["lateness_ns"]));
    assert_eq!(keys(&ours["training"]), keys(&cli["training"]));
    for field in [
        "mode", "fault", "skills", "ready", "sched", "clock", "training",
    ] {
        assert_eq!(ours[field], cli[field], "{field}");
    }
    // The cycles only grow: the document is the daemon's, read a moment earlier.
    assert!(ours["cycles"].as_u64() <= cli["cycles"].as_u64());
    assert_eq!(console.get("/api/skills").json(), cli["skills"]);
}

#[test]
fn a_wrong_or_missing_token_gets_401_and_changes_nothing() {
    let console = Console::start("ctoken");
    ready(&console);
    let before = console.mode();
    assert_ne!(before, "hold");
    let address = console.address();
    let wrong = [
        vec![],
        vec![("Authorization", "Bearer console-test-token-012345678X")],
        vec![("Cookie", "exoteach_console=console-test-token-012345678X")],
    ];
    for headers in &wrong {
        for (method, path) in [
            ("POST", "/api/hold"),
            ("POST", "/api/stop"),
            ("GET", "/api/status"),
            ("GET", "/api/skills"),
            ("POST", "/api/skills/reach/demos"),
        ] {
            let answer = http::request(address, method, path, headers, b"");
            assert_eq!(answer.status, 401, "{method} {path} {headers:?}");
            assert_eq!(answer.json()["error"], "unauthorized");
        }
        assert_eq!(
            Events::open(address, "/api/stream", headers).err(),
            Some(401)
        );
    }
    // A wrong login sets no cookie.
    let login = |token: &str| {
        let body = serde_json::json!({ "token": token }).to_string();
        http::request(address, "POST", "/api/login", &[], body.as_bytes())
    };
    let refused = login("console-test-token-012345678X");
    assert_eq!(refused.status, 401);
    assert_eq!(refused.header("set-cookie"), None);
    assert_eq!(console.mode(), before, "a refused call changed the mode");
    let demo = reach_csv(2.0, 0.3);
    let refused = http::request(
        address,
        "POST",
        "/api/skills/reach/demos",
        &[],
        demo.as_bytes(),
    );
    assert_eq!(refused.status, 401);
    assert_eq!(console.system.status()["skills"], serde_json::json!([]));

    // The right login's HttpOnly cookie opens every call, the stream too.
    let accepted = login(TOKEN);
    assert_eq!(accepted.status, 200);
    let cookie = accepted.header("set-cookie").expect("a cookie").to_owned();
    assert!(
        cookie.contains("HttpOnly") && cookie.contains("SameSite=Strict"),
        "{cookie}"
    );
    let pair = cookie.split(';').next().expect("name=value");
    let held = http::request(address, "POST", "/api/hold", &[("Cookie", pair)], b"");
    assert_eq!(held.status, 200, "{}", held.text());
    assert_eq!(held.json()["mode"], "hold");
    console.wait_status("hold", |s| s["mode"] == "hold");
    let mut events = Events::open(address, "/api/stream", &[("Cookie", pair)]).expect("stream");
    assert_eq!(events.next()["daemon"], true);
}

#[test]
fn a_cross_site_request_is_refused_and_changes_nothing() {
    let console = Console::start("corigin");
    ready(&console);
    let before = console.mode();
    let address = console.address();
    let token = bearer();
    for foreign in [
        vec![
            ("Authorization", token.as_str()),
            ("Origin", "http://evil.example"),
        ],
        vec![
            ("Authorization", token.as_str()),
            ("Sec-Fetch-Site", "cross-site"),
        ],
    ] {
        let answer = http::request(address, "POST", "/api/hold", &foreign, b"");
        assert_eq!(answer.status, 403, "{foreign:?}");
        assert_eq!(answer.json()["error"], "cross_origin");
    }
    assert_eq!(console.mode(), before);
    let own = format!("http://{address}");
    let headers = [("Authorization", token.as_str()), ("Origin", own.as_str())];
    let answer = http::request(address, "POST", "/api/hold", &headers, b"");
    assert_eq!(answer.status, 200, "{}", answer.text());
    console.wait_status("hold", |s| s["mode"] == "hold");
}

#[test]
fn bad_input_gets_4xx_with_its_reason_and_changes_nothing() {
    let console = Console::start("cbad");
    ready(&console);
    let before = console.system.status();
    let csv = |body: &[u8]| {
        let headers = [("Authorization", bearer())];
        let headers: Vec<(&str, &str)> = headers.iter().map(|(n, v)| (*n, v.as_str())).collect();
        http::request(
            console.address(),
            "POST",
            "/api/skills/reach/demos",
            &headers,
            body,
        )
    };
    let good = reach_csv(2.0, 0.3);
    let mut short_row: Vec<&str> = good.lines().collect();
    short_row[5] = "0.0250,0.1,0.2";
    let short_row = short_row.join("\n");
    let cases: Vec<(&str, http::Answer, u16, &str)> = vec![
        ("not JSON", console.post("/api/teach", "teach reach"), 400, "not the JSON"),
        (
            "unknown field",
            console.post("/api/train", r#"{"skill":"reach","now":true}"#),
            400,
            "unknown field",
        ),
        ("no skill", console.post("/api/train", "{}"), 400, "missing field `skill`"),
        (
            "argument to hold",
            console.post("/api/hold", r#"{"posture":[1,2]}"#),
            400,
            "unknown field",
        ),
        (
            "speed too high",
            console.post("/api/play", r#"{"skill":"reach","speed":9}"#),
            400,
            "from 0.05 to 4",
        ),
        (
            "speed too low",
            console.post("/api/play", r#"{"skill":"reach","speed":0.01}"#),
            400,
            "from 0.05 to 4",
        ),
        (
            "bad skill name",
            console.post("/api/teach", r#"{"skill":"../etc"}"#),
            400,
            "A-Z a-z 0-9 _ -",
        ),
        (
            "unknown skill",
            console.post("/api/play", r#"{"skill":"wave"}"#),
            404,
            "wave",
        ),
        ("binary upload", csv(b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR\xff"), 400, "not text"),
        ("short row", csv(short_row.as_bytes()), 400, "line 6"),
        ("empty upload", csv(b""), 400, "uploaded demonstration"),
        (
            "joints of another robot",
            csv(b"t,knee,ankle\n0,0,0\n0.01,0.1,0.1\n0.02,0.2,0.2\n0.03,0.3,0.3\n0.04,0.4,0.4\n0.05,0.5,0.5\n"),
            0,
            "",
        ),
        ("no skill file", console.get("/api/skills/reach"), 404, "no trained skill"),
        ("bad name download", console.get("/api/skills/a.b"), 400, "A-Z a-z 0-9 _ -"),
        ("no such call", console.get("/api/nothing"), 404, "no such"),
    ];
    for (what, answer, status, reason) in &cases {
        let body = answer.json();
        let text = body["reason"].as_str().unwrap_or("");
        if *status == 0 {
            // The daemon's own refusal: a 4xx with its code and reason.
            assert!(
                (400..500).contains(&answer.status),
                "{what}: {}",
                answer.status
            );
            assert!(
                !text.is_empty() && body["error"] != "bad_request",
                "{what}: {body}"
            );
        } else {
            assert_eq!(answer.status, *status, "{what}: {body}");
            assert!(text.contains(reason), "{what}: {text:?} lacks {reason:?}");
        }
    }
    let after = console.system.status();
    for field in ["mode", "skills", "training", "active_skill"] {
        assert_eq!(after[field], before[field], "{field} changed");
    }
    assert!(
        !console.system.dir.join("data/demos/reach").exists()
            || std::fs::read_dir(console.system.dir.join("data/demos/reach"))
                .map(|d| d.count() == 0)
                .unwrap_or(true),
        "a refused upload left a demonstration"
    );
}

/// Reads frames until `check` holds on one (at most 30 s).
fn frame_where(events: &mut Events, what: &str, check: impl Fn(&Value) -> bool) -> Value {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let frame = events.next();
        if check(&frame) {
            return frame;
        }
        assert!(Instant::now() < deadline, "no frame with {what}: {frame}");
    }
}

#[test]
fn upload_train_download_and_play_through_the_api_the_stream_shows_the_motion() {
    let console = Console::start("cflow");
    ready(&console);
    for (k, demo) in console.system.write_demos().iter().enumerate() {
        let body = std::fs::read(demo).expect("demo");
        let headers = [("Authorization", bearer())];
        let headers: Vec<(&str, &str)> = headers.iter().map(|(n, v)| (*n, v.as_str())).collect();
        let answer = http::request(
            console.address(),
            "POST",
            "/api/skills/reach/demos",
            &headers,
            &body,
        );
        assert_eq!(answer.status, 200, "{}", answer.text());
        let lines = String::from_utf8_lossy(&body).lines().count() - 1;
        assert_eq!(answer.json()["samples"], lines);
        let skills = console.get("/api/skills").json();
        assert_eq!(skills[0]["name"], "reach");
        assert_eq!(skills[0]["demos"], k + 1);
        // Exactly as `exoteach upload` stores it: the daemon's demonstration file is there.
        assert!(
            console
                .system
                .dir
                .join(format!("data/demos/reach/{}.csv", k + 1))
                .is_file()
        );
    }

    let mut events = Events::open(
        console.address(),
        "/api/stream",
        &[("Authorization", &bearer())],
    )
    .expect("stream");
    let (asked, asked_utc) = (Instant::now(), utc_now());
    let train = console.post("/api/train", r#"{"skill":"reach"}"#);
    assert_eq!(train.status, 200, "{}", train.text());
    let trained = frame_where(&mut events, "training done", |f| {
        f["status"]["training"]["state"] == "done"
    });
    let (waited, done_utc) = (asked.elapsed(), utc_now());
    assert_eq!(trained["status"]["training"]["progress"], 1.0);
    let skills = console.get("/api/skills").json();
    assert_eq!(skills[0]["trained"], true, "{skills}");
    let duration = skills[0]["duration_s"].as_f64().expect("duration");
    assert!(duration > 1.0, "{duration}");

    let download = console.get("/api/skills/reach");
    assert_eq!(download.status, 200);
    assert_eq!(download.header("content-type"), Some("application/toml"));
    let stored = std::fs::read(console.system.dir.join("data/skills/reach.toml")).expect("file");
    assert_eq!(download.body, stored);

    // The training time: what the skill file records, within the time from the request to the
    // frame that said done; it ended, in UTC, between the two as `date -u` tells them.
    let file: toml::Table = toml::from_str(&download.text()).expect("a skill file");
    let record = &file["training"];
    let training_s = skills[0]["training_s"].as_f64().expect("a training time");
    assert_eq!(record["seconds"].as_float(), Some(training_s), "{record}");
    assert!(
        training_s > 0.0 && training_s <= waited.as_secs_f64(),
        "{training_s} s of {waited:?}"
    );
    let finished = record["finished"]
        .as_datetime()
        .expect("a date")
        .to_string();
    assert!(
        asked_utc <= finished && finished <= done_utc,
        "{asked_utc} <= {finished} <= {done_utc}"
    );

    // Play: the plotted joints move from the rest posture towards the goal and back.
    // In lockstep the simulation runs many times faster than the stream, which drops what a
    // browser cannot use: a slow play leaves more of the motion in the plotted samples.
    let play = console.post("/api/play", r#"{"skill":"reach","speed":0.5}"#);
    assert_eq!(play.status, 200, "{}", play.text());
    assert_eq!(play.json()["mode"], "play");
    let mut elbow: Vec<f64> = Vec::new();
    let mut times: Vec<f64> = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(30);
    // The demonstrations take the elbow from 0.5 to 1.4 rad: the plot must show it well on its
    // way (the stream may drop the samples of the very top).
    while elbow.iter().cloned().fold(f64::MIN, f64::max) < 0.8 {
        let frame = events.next();
        for sample in frame["tracking"].as_array().expect("samples") {
            assert_eq!(sample["q"].as_array().map(Vec::len), Some(4));
            elbow.push(sample["q"][3].as_f64().expect("q"));
            times.push(sample["t"].as_f64().expect("t"));
        }
        assert!(
            Instant::now() < deadline,
            "the elbow did not pass 0.8 rad: {} samples, highest {:?}",
            elbow.len(),
            elbow.iter().cloned().fold(f64::MIN, f64::max)
        );
    }
    // Decimated: no two plotted samples closer than the plot's period.
    assert!(times.windows(2).all(|w| w[1] - w[0] >= 0.0099), "{times:?}");
    let stop = console.post("/api/stop", "");
    assert_eq!(stop.status, 200, "{}", stop.text());
    assert_eq!(stop.json()["mode"], "idle");
    console.wait_status("idle", |s| s["mode"] == "idle");
}

/// Now in UTC to the second, as GNU `date -u` writes it (the skill file's form).
fn utc_now() -> String {
    let out = std::process::Command::new("date")
        .args(["-u", "+%Y-%m-%dT%H:%M:%SZ"])
        .output()
        .expect("date runs");
    String::from_utf8_lossy(&out.stdout).trim().to_owned()
}

#[test]
fn a_skill_file_from_before_training_times_loads_and_its_training_time_is_unknown() {
    let console = Console::start_with("cold", |system| {
        let skills = system.data_dir().join("skills");
        std::fs::create_dir_all(&skills).expect("skills folder");
        let old = reach_skill();
        assert_eq!(old.training, None);
        let text = old.to_toml_string().expect("toml");
        std::fs::write(skills.join("reach.toml"), text).expect("write");
    });
    let skills = console.get("/api/skills").json();
    assert_eq!(skills[0]["name"], "reach", "{skills}");
    assert_eq!(skills[0]["trained"], true, "{skills}");
    assert_eq!(skills[0]["training_s"], Value::Null, "{skills}");
    let listed = console.system.cli_ok(&["skills"]);
    assert!(
        listed.contains("reach  demos 0  trained (") && listed.contains("training time unknown"),
        "{listed}"
    );
}

#[test]
fn without_a_daemon_calls_get_503_and_the_stream_says_it_is_gone() {
    let system = System::with_clock("cnodaemon", "realtime");
    let gateway = gateway(&system, None);
    let answer = http::request(gateway.address(), "POST", "/api/hold", &[], b"");
    assert_eq!(answer.status, 503, "{}", answer.text());
    assert_eq!(answer.json()["error"], "no_daemon");
    let mut events = Events::open(gateway.address(), "/api/stream", &[]).expect("stream");
    let frame = events.next();
    assert_eq!(frame["daemon"], false, "{frame}");
    assert!(
        frame["reason"]
            .as_str()
            .is_some_and(|r| r.contains("no exoteachd")),
        "{frame}"
    );
    drop(events);
    drop(gateway);
    let left = shared_types::ipc::instance_files(&system.settings);
    assert!(
        left.iter()
            .all(|p| p.to_string_lossy().ends_with(".global_mgmt")),
        "{left:?}"
    );
}

#[test]
fn the_stream_tells_when_the_daemon_goes_away() {
    let mut console = Console::start("cgone");
    ready(&console);
    let mut events = Events::open(
        console.address(),
        "/api/stream",
        &[("Authorization", &bearer())],
    )
    .expect("stream");
    let live = frame_where(&mut events, "a daemon", |f| f["daemon"] == true);
    // Every frame names the daemon's joints: the columns of the demonstrations it takes.
    assert_eq!(live["joints"], serde_json::json!(EXO4_JOINTS), "{live}");
    console.system.signal_daemon(libc::SIGTERM);
    let gone = frame_where(&mut events, "no daemon", |f| f["daemon"] == false);
    assert!(gone["reason"].as_str().is_some(), "{gone}");
}

#[test]
fn anything_but_loopback_needs_a_token_file() {
    let system = System::with_clock("cnotoken", "realtime");
    let settings = Settings {
        ipc: system.settings.clone(),
        data_dir: None,
        joints: Vec::new(),
        listen: SocketAddr::from(([0, 0, 0, 0], 0)),
        token: None,
        timeout: Duration::from_secs(1),
    };
    let error = Gateway::start(settings).err().expect("refused");
    assert!(
        matches!(error, ConsoleError::TokenRequired { .. }),
        "{error}"
    );
    assert!(error.to_string().contains("needs --token-file"), "{error}");

    let file = system.dir.join("token");
    std::fs::write(&file, "short\n").expect("write");
    let error = Token::read(&file).expect_err("too short");
    let text = error.to_string();
    assert!(
        text.contains(&file.display().to_string()) && text.contains("at least 16"),
        "{text}"
    );
    std::fs::write(&file, format!("{TOKEN}\n")).expect("write");
    assert!(Token::read(&file).expect("read").matches(TOKEN));
    let missing = Token::read(&system.dir.join("none")).expect_err("missing");
    assert!(missing.to_string().contains("cannot read"), "{missing}");
}

#[test]
fn the_gateway_stops_while_a_browser_streams_and_the_stream_ends() {
    let system = System::new("cstopgw");
    let gateway = gateway(&system, None);
    let mut events = Events::open(gateway.address(), "/api/stream", &[]).expect("stream");
    events.next();
    let (stopped, told) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        drop(gateway);
        let _ = stopped.send(());
    });
    // Not a timing: a bound, so that a gateway waiting forever for its streams fails the test.
    told.recv_timeout(Duration::from_secs(30))
        .expect("the gateway stopped although a stream was open");
    events.until_end();
}

//! Each call of the client against a stand-in daemon that answers as the test scripts it.

use std::sync::mpsc;
use std::time::Duration;

use exoteach_client::{
    Client, ClientError, DaemonStatus, Demonstration, Mode, RESEND_AFTER, Request, ResponseCode,
    SkillInfo, TrackingSample,
};
use shared_types::demo::UploadTracker;
use shared_types::ipc::ControlActiveRequest;
use shared_types::text::write_text;
use shared_types::time::monotonic_ns;
use shared_types::{ControlResponse, DemoAck, PlayOptions, RequestKind};

use super::{Instance, Services, poll, stand_in};

/// The answer `code` to `active`, echoing its sequence number plus `seq_offset`.
fn answer(active: &ControlActiveRequest, seq_offset: u64, code: ResponseCode, reason: &str) {
    let request = active.request().expect("a valid request");
    let response = ControlResponse::new(
        1,
        monotonic_ns(),
        request.seq + seq_offset,
        code,
        Mode::Hold,
        reason,
    );
    active.respond(&response).expect("respond");
}

/// The next request the stand-in's server receives.
fn next_request(server: &shared_types::ipc::ControlServer) -> ControlActiveRequest {
    poll("request", || server.receive().expect("receive"))
}

fn client(instance: &Instance, timeout_ms: u64) -> Client {
    Client::builder(instance.0.clone())
        .node_name("test-client")
        .timeout(Duration::from_millis(timeout_ms))
        .create()
        .expect("client")
}

#[test]
fn a_request_gets_its_answer_and_a_refusal_names_the_daemons_reason() {
    let instance = Instance::new("answer");
    let daemon = stand_in(&instance.0, |services: &Services| {
        let server = services.control.server().expect("server");
        let hold = next_request(&server);
        assert_eq!(hold.request().unwrap().kind, RequestKind::Hold.as_u32());
        answer(&hold, 0, ResponseCode::Ok, "");
        let play = next_request(&server);
        answer(&play, 0, ResponseCode::NotFound, "no skill \"wave\"");
    });
    let mut client = client(&instance, 5000);
    let held = client.request(&Request::Hold).expect("hold");
    assert_eq!(held.mode, Mode::Hold.as_u32());
    let error = client
        .request(&Request::Play {
            skill: "wave",
            options: PlayOptions::fixed(1.0),
        })
        .expect_err("refused");
    assert_eq!(
        error,
        ClientError::Refused {
            request: RequestKind::Play,
            code: ResponseCode::NotFound,
            reason: "no skill \"wave\"".into(),
        }
    );
    assert_eq!(error.to_string(), "play not_found: no skill \"wave\"");
    daemon.join().expect("stand-in");
    drop(client);
    assert!(
        instance.files_left().is_empty(),
        "{:?}",
        instance.files_left()
    );
}

#[test]
fn an_answer_to_another_request_is_skipped() {
    let instance = Instance::new("foreign");
    let daemon = stand_in(&instance.0, |services: &Services| {
        let server = services.control.server().expect("server");
        let active = next_request(&server);
        answer(&active, 7, ResponseCode::Refused, "not yours");
        answer(&active, 0, ResponseCode::Ok, "yours");
    });
    let mut client = client(&instance, 5000);
    let response = client.ask(&Request::Stop).expect("stop");
    assert_eq!(response.reason_text(), Ok("yours"));
    daemon.join().expect("stand-in");
}

#[test]
fn a_request_that_reached_no_server_is_sent_again_once_one_serves() {
    let instance = Instance::new("late");
    let (start_serving, serve) = mpsc::channel::<()>();
    let daemon = stand_in(&instance.0, move |services: &Services| {
        serve.recv().expect("the test says when");
        let server = services.control.server().expect("server");
        let active = next_request(&server);
        answer(&active, 0, ResponseCode::Ok, "");
        // Anything sent twice would be here by now: the client has its answer.
        std::thread::sleep(10 * RESEND_AFTER);
        server.receive().expect("receive").is_none()
    });
    let mut requests = client(&instance, 5000).requester().expect("requester");
    let mut pending = requests.send(&Request::Hold).expect("send");
    // No server yet: nothing answers, however long the client looks.
    for _ in 0..5 {
        assert_eq!(pending.poll().expect("poll"), None);
        std::thread::sleep(RESEND_AFTER);
    }
    start_serving.send(()).expect("the stand-in waits");
    let response = poll("answer", || pending.poll().expect("poll"));
    assert_eq!(response.response_code(), Ok(ResponseCode::Ok));
    assert!(
        daemon.join().expect("stand-in"),
        "the request arrived twice"
    );
}

#[test]
fn a_request_a_server_holds_is_never_sent_again_and_times_out_unanswered() {
    let instance = Instance::new("held");
    let (release, released) = mpsc::channel::<()>();
    let daemon = stand_in(&instance.0, move |services: &Services| {
        let server = services.control.server().expect("server");
        let held = next_request(&server);
        released.recv().expect("the test says when");
        let again = server.receive().expect("receive").is_some();
        drop(held);
        again
    });
    let mut client = client(&instance, 50);
    let error = client.ask(&Request::Reset).expect_err("no answer");
    assert!(matches!(error, ClientError::Timeout { .. }), "{error:?}");
    let message = error.to_string();
    assert!(
        message.starts_with("no exoteachd answers on instance \"client_held_")
            && message.ends_with("no answer within 50 ms"),
        "{message}"
    );
    release.send(()).expect("the stand-in waits");
    assert!(
        !daemon.join().expect("stand-in"),
        "the request was sent again"
    );
}

#[test]
fn without_a_daemon_each_call_names_the_missing_service() {
    let instance = Instance::new("none");
    let mut client = client(&instance, 100);
    let error = client.ask(&Request::Status).expect_err("no daemon");
    assert!(error.is_no_daemon(), "{error:?}");
    let message = error.to_string();
    assert!(
        message.starts_with("no exoteachd runs instance \"client_none_")
            && message.ends_with("its control service does not exist (is it running?)"),
        "{message}"
    );
    let error = client.tracking().expect_err("no daemon");
    assert!(
        error.to_string().contains("its tracking service"),
        "{error}"
    );
    let error = client.status().expect_err("no daemon");
    assert!(error.to_string().contains("its status service"), "{error}");
    drop(client);
    // The client closed its node and removed what iceoryx2 keeps for the last node.
    assert!(
        shared_types::ipc::instance_files(&instance.0).is_empty(),
        "{:?}",
        shared_types::ipc::instance_files(&instance.0)
    );
}

#[test]
fn a_bad_skill_name_is_refused_before_anything_is_sent() {
    let instance = Instance::new("badname");
    let (checked, check) = mpsc::channel::<()>();
    let daemon = stand_in(&instance.0, move |services: &Services| {
        let server = services.control.server().expect("server");
        check.recv().expect("the test says when");
        std::thread::sleep(10 * RESEND_AFTER);
        server.receive().expect("receive").is_none()
    });
    let mut client = client(&instance, 100);
    // A leading '-' or '_' breaks the storage's rule too: refused here, not after an upload.
    for bad in ["a/b", "-x", "_x"] {
        let error = client
            .request(&Request::Teach { skill: bad })
            .expect_err("bad name");
        assert!(matches!(error, ClientError::Invalid(_)), "{error:?}");
        assert!(error.to_string().contains("skill"), "{error}");
    }
    let demo = Demonstration {
        joints: vec!["j".into()],
        t: (0..10).map(|k| k as f64 * 0.01).collect(),
        q: vec![vec![0.0]; 10],
    };
    let error = client.upload("-x", &demo).expect_err("bad name");
    assert!(
        matches!(error, ClientError::Invalid(_)) && error.to_string().contains("start with"),
        "{error:?}"
    );
    checked.send(()).expect("the stand-in waits");
    assert!(daemon.join().expect("stand-in"), "a request went out");
}

#[test]
fn skills_are_asked_one_index_after_the_other_until_not_found() {
    let instance = Instance::new("skills");
    let daemon = stand_in(&instance.0, |services: &Services| {
        let server = services.control.server().expect("server");
        for (index, name) in ["lift", "reach"].iter().enumerate() {
            let active = next_request(&server);
            let request = active.request().expect("valid");
            assert_eq!(request.kind, RequestKind::SkillInfo.as_u32());
            assert_eq!(request.arg, index as u64);
            let mut response =
                ControlResponse::new(1, 0, request.seq, ResponseCode::Ok, Mode::Idle, "");
            response.skill = write_text(name, "skill").expect("name");
            response.skill_demos = 3 + index as u32;
            response.skill_trained = index as u32;
            response.value = 2.5 * index as f64;
            active.respond(&response).expect("respond");
        }
        let last = next_request(&server);
        answer(&last, 0, ResponseCode::NotFound, "no skill 2");
    });
    let mut client = client(&instance, 5000);
    let skills = client.skills().expect("skills");
    assert_eq!(
        skills,
        vec![
            SkillInfo {
                name: "lift".into(),
                demos: 3,
                trained: false,
                duration_s: 0.0
            },
            SkillInfo {
                name: "reach".into(),
                demos: 4,
                trained: true,
                duration_s: 2.5
            },
        ]
    );
    daemon.join().expect("stand-in");
}

/// A demonstration of `n` samples of two joints.
fn demonstration(n: usize) -> Demonstration {
    Demonstration {
        joints: vec!["shoulder".into(), "elbow".into()],
        t: (0..n).map(|i| i as f64 * 1e-3).collect(),
        q: (0..n)
            .map(|i| vec![(i as f64 * 1e-3).sin(), -(i as f64) * 1e-4])
            .collect(),
    }
}

#[test]
fn an_upload_goes_chunk_by_chunk_and_arrives_whole() {
    let instance = Instance::new("upload");
    let demo = demonstration(1000);
    let daemon = stand_in(&instance.0, |services: &Services| {
        let server = services.demos.server().expect("server");
        let mut tracker: Option<UploadTracker> = None;
        let mut t = Vec::new();
        let mut chunks = 0;
        loop {
            let active = poll("chunk", || server.receive().expect("receive"));
            let chunk = active.request().expect("a valid chunk");
            chunks += 1;
            let done = match tracker.as_mut() {
                Some(tracker) => tracker.accept(&chunk).expect("in order"),
                None => {
                    let (started, done) = UploadTracker::start(&chunk).expect("first chunk");
                    tracker = Some(started);
                    done
                }
            };
            t.extend_from_slice(&chunk.t[..chunk.n_samples as usize]);
            let received = tracker.as_ref().map_or(0, UploadTracker::received);
            let reason = if done {
                "stored as demonstration 1"
            } else {
                ""
            };
            let ack = DemoAck::new(&chunk, ResponseCode::Ok, received, reason);
            active.respond(&ack).expect("respond");
            if done {
                return (chunks, t);
            }
        }
    });
    let mut client = client(&instance, 5000);
    let stored = client.upload("reach", &demo).expect("upload");
    assert_eq!(stored, "stored as demonstration 1");
    let (chunks, t) = daemon.join().expect("stand-in");
    assert_eq!(chunks, 1000usize.div_ceil(shared_types::DEMO_CHUNK_SAMPLES));
    assert_eq!(t, demo.t);
}

#[test]
fn a_refused_chunk_ends_the_upload_with_the_daemons_reason() {
    let instance = Instance::new("refused");
    let daemon = stand_in(&instance.0, |services: &Services| {
        let server = services.demos.server().expect("server");
        let active = poll("chunk", || server.receive().expect("receive"));
        let chunk = active.request().expect("valid");
        let ack = DemoAck::new(
            &chunk,
            ResponseCode::Refused,
            0,
            "joints are not the robot's",
        );
        active.respond(&ack).expect("respond");
        // No further chunk comes.
        std::thread::sleep(10 * RESEND_AFTER);
        server.receive().expect("receive").is_none()
    });
    let mut client = client(&instance, 5000);
    let error = client
        .upload("reach", &demonstration(2000))
        .expect_err("refused");
    assert_eq!(
        error.to_string(),
        "upload refused (refused): joints are not the robot's"
    );
    assert!(
        daemon.join().expect("stand-in"),
        "a chunk followed a refusal"
    );
}

#[test]
fn the_status_is_the_newest_and_after_waits_for_a_newer_one() {
    let instance = Instance::new("status");
    let (go, next) = mpsc::channel::<u64>();
    let daemon = stand_in(&instance.0, move |services: &Services| {
        let publisher = services.status.publisher().expect("publisher");
        let publish = |cycles| {
            let status = DaemonStatus {
                stamp_ns: monotonic_ns(),
                cycles,
                ..DaemonStatus::default()
            };
            publisher.send(&status).expect("send");
        };
        publish(10);
        publish(20);
        // As the daemon's publisher does on each send, hand the last one to new subscribers.
        loop {
            match next.recv_timeout(Duration::from_millis(1)) {
                Ok(cycles) => publish(cycles),
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    publisher.update_connections().expect("update")
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => return,
            }
        }
    });
    let client = client(&instance, 5000);
    // History 1: a new subscriber gets the last one at once.
    assert_eq!(client.status().expect("status").cycles, 20);
    let mut stream = client.status_stream().expect("stream");
    let after = monotonic_ns();
    go.send(30).expect("the stand-in waits");
    assert_eq!(stream.after(&client, after).expect("newer").cycles, 30);
    assert_eq!(stream.newest().expect("newest").map(|s| s.cycles), Some(30));
    drop(go);
    daemon.join().expect("stand-in");
}

#[test]
fn tracking_samples_arrive_in_order_and_invalid_ones_say_why() {
    let instance = Instance::new("tracking");
    let (subscribed, wait) = mpsc::channel::<()>();
    let (published, sent) = mpsc::channel::<()>();
    let daemon = stand_in(&instance.0, move |services: &Services| {
        let publisher = services.tracking.publisher().expect("publisher");
        wait.recv().expect("the test subscribed");
        for seq in 0..5 {
            let sample = TrackingSample {
                seq,
                count: if seq == 3 { 0 } else { 2 },
                ..TrackingSample::default()
            };
            publisher.send(&sample).expect("send");
        }
        published.send(()).expect("the test waits");
        // Keep the publisher until the test has read.
        wait.recv().ok();
    });
    let client = client(&instance, 5000);
    let tracking = client.tracking().expect("tracking");
    subscribed.send(()).expect("the stand-in waits");
    sent.recv().expect("published");
    let mut seen = Vec::new();
    while let Some(sample) = tracking.receive().expect("receive") {
        seen.push(sample.map(|s| s.seq).map_err(|e| e.to_string()));
    }
    drop(subscribed);
    daemon.join().expect("stand-in");
    assert_eq!(seen.len(), 5);
    assert_eq!(&seen[..3], &[Ok(0), Ok(1), Ok(2)]);
    assert!(
        seen[3].as_ref().is_err_and(|e| e.contains("count")),
        "{seen:?}"
    );
    assert_eq!(seen[4], Ok(4));
}

#[test]
fn the_client_moves_to_another_thread_and_works_there() {
    fn send<T: Send>(value: T) -> T {
        value
    }
    let instance = Instance::new("send");
    let daemon = stand_in(&instance.0, |services: &Services| {
        let server = services.control.server().expect("server");
        answer(&next_request(&server), 0, ResponseCode::Ok, "moved");
    });
    let mut client = send(client(&instance, 5000));
    let answer = std::thread::spawn(move || {
        client
            .request(&Request::Hold)
            .map(|r| r.reason_text().map(str::to_owned))
    })
    .join()
    .expect("thread");
    assert_eq!(answer, Ok(Ok("moved".to_string())));
    daemon.join().expect("stand-in");
}

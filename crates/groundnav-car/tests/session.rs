//! The session against a small fake `/v1/stream` server, on tokio's paused clock: every time
//! below is virtual, so the assertions on the watchdog's timing are exact, not timed.

mod common;

use common::*;
use groundnav_car::{ClientError, LogActuator, RunEnd, RunReport, run};
use groundnav_protocol::Command;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::net::TcpListener;
use tokio::sync::Notify;

// ---------------------------------------------------------------- tests

/// Runs a session against `server` with `frames` frames and the log actuator; the report and
/// the log.
async fn run_logged(server: &FakeServer, frames: u64) -> (RunReport, SharedLog) {
    let log = SharedLog::default();
    let report = run(
        config(server.url()),
        hello(),
        CountingSource::finite(frames),
        Box::new(LogActuator::new(Box::new(log.clone()))),
        std::future::pending(),
    )
    .await
    .unwrap();
    (report, log)
}

#[tokio::test(flavor = "current_thread", start_paused = true)]
async fn commands_are_applied_in_order_and_frames_carry_seq_and_pose() {
    let server = FakeServer::start("127.0.0.1:0", Behaviour::Answer, u64::MAX).await;
    let (report, log) = run_logged(&server, 5).await;
    assert_eq!(report.end, Some(RunEnd::SourceEnded));
    assert_eq!(report.connections, 1);
    assert_eq!(report.frames_sent, 5);
    assert_eq!(report.commands_applied, 5);
    assert_eq!(report.watchdog_stops, 0);

    // The server reads the bye after the client has gone: give it (virtual) time.
    for _ in 0..100 {
        if server.seen.lock().unwrap().byes > 0 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let seen = server.kill();
    let seen = seen.lock().unwrap();
    assert_eq!(seen.auth, vec![Some(format!("Bearer {TOKEN}"))]);
    // The upgrade names the car for sticky routing, with the hello's car id.
    assert_eq!(seen.car_ids, vec![Some(seen.hellos[0].car_id.clone())]);
    assert_eq!(seen.hellos, vec![hello()]);
    let seqs: Vec<u64> = seen.frames.iter().map(|(h, _)| h.seq).collect();
    assert_eq!(seqs, [1, 2, 3, 4, 5]);
    assert_eq!(seen.frames[2].0.pose.x_m, 1.5);
    assert_eq!(seen.frames[2].0.captured_ms, Some(300));
    assert_eq!(
        seen.frames[2].0.pose_source, None,
        "a source's own poses go untagged, as before pose_source"
    );
    assert_eq!(seen.frames[0].1, b"\x89PNG fake");
    assert_eq!(seen.byes, 1, "a finished source says bye");

    let log = log.lines();
    assert_eq!(log[0]["event"], "stop");
    assert_eq!(log[0]["reason"], "startup");
    let applied = events(&log, "apply");
    let applied_seqs: Vec<u64> = applied.iter().map(|l| l["seq"].as_u64().unwrap()).collect();
    assert_eq!(applied_seqs, [1, 2, 3, 4, 5]);
    assert_eq!(applied[3]["steering_rad"], 0.04);
    assert_eq!(applied[3]["speed_m_s"], 0.3);
    assert_eq!(log.last().unwrap()["reason"], "source_ended");
    // One frame in flight: each frame waits for the previous answer (20 ms server time) and
    // the 100 ms frame interval, so frames are 100 ms apart, each applied 20 ms after.
    let t: Vec<f64> = applied
        .iter()
        .map(|l| l["t_ms"].as_f64().unwrap())
        .collect();
    for w in t.windows(2) {
        assert!((w[1] - w[0] - 100.0).abs() < 1.0, "{t:?}");
    }
}

/// What [`Observed`] kept: the `seq` of every command seen, and every frame error.
#[derive(Clone, Default)]
struct ObservedLog {
    commands: Vec<u64>,
    errors: Vec<(u64, String)>,
}

/// An actuator that keeps what the session tells it: commands seen and frame errors.
#[derive(Clone, Default)]
struct Observed(Arc<Mutex<ObservedLog>>);
impl groundnav_car::Actuator for Observed {
    fn apply(
        &mut self,
        _: &groundnav_car::DriveCommand,
    ) -> Result<(), groundnav_car::ActuatorError> {
        Ok(())
    }
    fn stop(&mut self, _: &groundnav_car::StopReason) -> Result<(), groundnav_car::ActuatorError> {
        Ok(())
    }
    fn observe(&mut self, c: &Command) {
        self.0.lock().unwrap().commands.push(c.seq);
    }
    fn observe_error(&mut self, seq: u64, code: &str) {
        self.0.lock().unwrap().errors.push((seq, code.to_string()));
    }
}

#[tokio::test(flavor = "current_thread", start_paused = true)]
async fn a_server_error_about_a_frame_reaches_the_actuator_and_the_next_frame_follows() {
    let server = FakeServer::start("127.0.0.1:0", Behaviour::FailEven, u64::MAX).await;
    let seen = Observed::default();
    let report = run(
        config(server.url()),
        hello(),
        CountingSource::finite(5),
        Box::new(seen.clone()),
        std::future::pending(),
    )
    .await
    .unwrap();
    assert_eq!(report.frames_sent, 5);
    assert_eq!(report.commands_applied, 3);
    let log = seen.0.lock().unwrap().clone();
    assert_eq!(log.commands, [1, 3, 5]);
    assert_eq!(
        log.errors,
        [(2, "bad_image".to_string()), (4, "bad_image".to_string())]
    );
}

#[tokio::test(flavor = "current_thread", start_paused = true)]
async fn a_commanded_pan_points_the_camera_and_the_next_frames_carry_it() {
    let server = FakeServer::start("127.0.0.1:0", Behaviour::Pan, u64::MAX).await;
    let (_, log) = run_logged(&server, 4).await;
    let seen = server.kill();
    let seen = seen.lock().unwrap();
    // The first frame goes before any command; each later one carries the pan of the
    // command answering the frame before it (seq / 10 radians).
    let pans: Vec<Option<f64>> = seen.frames.iter().map(|(h, _)| h.camera_pan_rad).collect();
    assert_eq!(pans, [None, Some(0.1), Some(0.2), Some(0.3)]);
    let log = log.lines();
    let pointed: Vec<f64> = events(&log, "pan")
        .iter()
        .map(|l| l["pan_rad"].as_f64().unwrap())
        .collect();
    assert_eq!(pointed, [0.1, 0.2, 0.3, 0.4]);
}

#[tokio::test(flavor = "current_thread", start_paused = true)]
async fn a_slow_server_is_sent_the_newest_frame_and_older_ones_are_dropped() {
    // Frames every 100 ms, answers 230 ms after each frame: frame n=1 goes at t=0, its answer
    // comes at 230 when n=2 (t=100) was replaced by n=3 (t=200), so n=3 goes next; then n=5
    // (answer at 460), n=7 (690).
    let server = FakeServer::start("127.0.0.1:0", Behaviour::Slow(230), 4).await;
    let log = SharedLog::default();
    let answered = server.answered.clone();
    let shutdown = async move {
        answered.notified().await;
        tokio::time::sleep(Duration::from_millis(10)).await;
    };
    let report = run(
        config(server.url()),
        hello(),
        CountingSource::endless(),
        Box::new(LogActuator::new(Box::new(log.clone()))),
        shutdown,
    )
    .await
    .unwrap();
    let seen = server.kill();
    let n: Vec<u64> = seen
        .lock()
        .unwrap()
        .frames
        .iter()
        .map(|(h, _)| (h.pose.x_m * 2.0) as u64)
        .collect();
    assert_eq!(n[..4], [1, 3, 5, 7], "{n:?}");
    let seqs: Vec<u64> = seen
        .lock()
        .unwrap()
        .frames
        .iter()
        .map(|(h, _)| h.seq)
        .collect();
    assert_eq!(
        seqs[..4],
        [1, 2, 3, 4],
        "seq counts frames sent, not frames read"
    );
    assert!(report.frames_dropped >= 3, "{report:?}");
    assert_eq!(
        report.watchdog_stops, 0,
        "an answer every 230 ms is within 300 ms"
    );
    assert_eq!(report.commands_applied, 4);
}

// On the real clock: with the paused clock, a socket wake-up that comes with two queued
// messages can be seen only after tokio auto-advances to the next timer (tokio's time driver
// advances when nothing woke it from outside, even if I/O readied a task in the same park).
// Nothing here depends on timing; the long deadline keeps a loaded machine from mattering.
#[tokio::test(flavor = "current_thread")]
async fn a_command_older_than_the_last_applied_is_ignored() {
    let server = FakeServer::start("127.0.0.1:0", Behaviour::ResendOld, u64::MAX).await;
    let log = SharedLog::default();
    let mut c = config(server.url());
    c.deadline = Duration::from_secs(5);
    c.link_timeout = Duration::from_secs(10);
    let report = run(
        c,
        hello(),
        CountingSource::finite(4),
        Box::new(LogActuator::new(Box::new(log.clone()))),
        std::future::pending(),
    )
    .await
    .unwrap();
    // Frames 2, 3, 4 are each followed by a repeat of the previous command: 3 ignored.
    let lines = log.lines();
    assert_eq!(report.commands_applied, 4, "{report:?} {lines:?}");
    assert_eq!(report.commands_ignored, 3);
    let seqs: Vec<u64> = events(&log.lines(), "apply")
        .iter()
        .map(|l| l["seq"].as_u64().unwrap())
        .collect();
    assert_eq!(seqs, [1, 2, 3, 4]);
    server.kill();
}

#[tokio::test(flavor = "current_thread", start_paused = true)]
async fn a_silent_server_gets_the_car_stopped_within_the_deadline() {
    let server = FakeServer::start("127.0.0.1:0", Behaviour::GoSilentAfter(3), u64::MAX).await;
    let log = SharedLog::default();
    let shutdown = tokio::time::sleep(Duration::from_secs(2));
    let report = run(
        config(server.url()),
        hello(),
        CountingSource::endless(),
        Box::new(LogActuator::new(Box::new(log.clone()))),
        shutdown,
    )
    .await
    .unwrap();
    assert_eq!(report.end, Some(RunEnd::Shutdown));
    assert_eq!(report.commands_applied, 3);
    assert_eq!(report.watchdog_stops, 1, "one silence, one stop");
    assert_eq!(
        report.connections, 1,
        "2 s of silence is below the 3 s link timeout"
    );

    let log = log.lines();
    let last_apply = events(&log, "apply").last().unwrap()["t_ms"]
        .as_f64()
        .unwrap();
    let stops = events(&log, "stop");
    let wd: Vec<_> = stops.iter().filter(|l| l["reason"] == "watchdog").collect();
    assert_eq!(wd.len(), 1);
    assert_eq!(wd[0]["deadline_ms"], 300);
    let gap = wd[0]["t_ms"].as_f64().unwrap() - last_apply;
    assert!(
        (300.0..330.0).contains(&gap),
        "stop {gap} ms after the last command"
    );
    // After the silence starts, frames keep going out one per deadline (no answer to wait for).
    let seen = server.kill();
    let sent = seen.lock().unwrap().frames.len();
    assert!((6..=12).contains(&sent), "{sent} frames in 2 s");
}

#[tokio::test(flavor = "current_thread", start_paused = true)]
async fn the_client_reconnects_to_a_restarted_server_and_drives_again() {
    let first = FakeServer::start("127.0.0.1:0", Behaviour::DropAfter(3), u64::MAX).await;
    let addr = first.addr;
    let log = SharedLog::default();
    let restarted = Arc::new(Notify::new());
    let second_seen: Arc<Mutex<Option<Arc<Mutex<Seen>>>>> = Arc::default();
    // The server dies after 3 answers (first connection dropped, listener closed), stays down
    // for 1 s, then comes back on the same port; the run ends after 3 answers from it.
    let orchestrate = {
        let (restarted, second_seen) = (restarted.clone(), second_seen.clone());
        async move {
            loop {
                tokio::time::sleep(Duration::from_millis(50)).await;
                if first.seen.lock().unwrap().frames.len() >= 4 {
                    break;
                }
            }
            let first_seen = first.kill();
            tokio::time::sleep(Duration::from_secs(1)).await;
            let second = FakeServer::start(&addr.to_string(), Behaviour::Answer, 3).await;
            *second_seen.lock().unwrap() = Some(second.seen.clone());
            second.answered.notified().await;
            // Let the client apply the third answer before it is told to stop.
            tokio::time::sleep(Duration::from_millis(10)).await;
            restarted.notify_one();
            (first_seen, second)
        }
    };
    let orchestrator = tokio::spawn(orchestrate);
    let shutdown = async move { restarted.notified().await };
    let report = run(
        config(format!("ws://{addr}/v1/stream")),
        hello(),
        CountingSource::endless(),
        Box::new(LogActuator::new(Box::new(log.clone()))),
        shutdown,
    )
    .await
    .unwrap();
    let (first_seen, second) = orchestrator.await.unwrap();
    assert_eq!(report.connections, 2);
    assert!(report.commands_applied >= 6, "{report:?}");
    assert!(report.link_down_stops >= 1);

    let log = log.lines();
    let down = log
        .iter()
        .position(|l| l["reason"] == "link_down")
        .expect("a link_down stop");
    let applied_after = log[down..].iter().filter(|l| l["event"] == "apply").count();
    assert!(applied_after >= 3, "commands applied after the restart");
    // Sequence numbers keep increasing across the reconnection.
    let seqs: Vec<u64> = events(&log, "apply")
        .iter()
        .map(|l| l["seq"].as_u64().unwrap())
        .collect();
    assert!(seqs.windows(2).all(|w| w[1] > w[0]), "{seqs:?}");
    // The hello went out again, with the token.
    let second_seen = second.seen.lock().unwrap();
    assert_eq!(second_seen.hellos, vec![hello()]);
    assert_eq!(second_seen.auth[0], Some(format!("Bearer {TOKEN}")));
    let first_last = first_seen.lock().unwrap().frames.last().unwrap().0.seq;
    assert!(second_seen.frames[0].0.seq > first_last);
}

#[tokio::test(flavor = "current_thread", start_paused = true)]
async fn a_wrong_token_and_a_rejected_hello_are_fatal_and_leave_the_car_stopped() {
    let server = FakeServer::start("127.0.0.1:0", Behaviour::Answer, u64::MAX).await;
    let mut c = config(server.url());
    c.token = Some("wrong".into());
    let log = SharedLog::default();
    let err = run(
        c,
        hello(),
        CountingSource::endless(),
        Box::new(LogActuator::new(Box::new(log.clone()))),
        std::future::pending(),
    )
    .await
    .unwrap_err();
    assert!(matches!(err, ClientError::Unauthorized(401)), "{err}");
    let lines = log.lines();
    assert_eq!(lines.last().unwrap()["event"], "stop");
    assert!(events(&lines, "apply").is_empty());

    let server = FakeServer::start("127.0.0.1:0", Behaviour::RejectHello, u64::MAX).await;
    let err = run(
        config(server.url()),
        hello(),
        CountingSource::endless(),
        Box::new(LogActuator::new(Box::new(SharedLog::default()))),
        std::future::pending(),
    )
    .await
    .unwrap_err();
    match err {
        ClientError::HelloRejected { code, message } => {
            assert_eq!(code, "bad_hello");
            assert_eq!(message, "no such region");
        }
        other => panic!("expected a rejected hello, got {other}"),
    }
}

#[tokio::test(flavor = "current_thread", start_paused = true)]
async fn no_server_at_all_gives_up_after_max_attempts_with_backoff() {
    // Bind then drop a listener to get a port nobody listens on.
    let port = TcpListener::bind("127.0.0.1:0")
        .await
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let mut c = config(format!("ws://127.0.0.1:{port}/v1/stream"));
    c.max_attempts = Some(4);
    let start = tokio::time::Instant::now();
    let err = run(
        c,
        hello(),
        CountingSource::endless(),
        Box::new(LogActuator::new(Box::new(SharedLog::default()))),
        std::future::pending(),
    )
    .await
    .unwrap_err();
    assert!(
        matches!(err, ClientError::GaveUp { attempts: 4, .. }),
        "{err}"
    );
    // Three backoff delays between four attempts: ceilings 200 + 400 + 800 ms, each at least
    // half its ceiling.
    let waited = start.elapsed();
    assert!(
        waited >= Duration::from_millis(700) && waited <= Duration::from_millis(1400),
        "{waited:?}"
    );
}

#[tokio::test(flavor = "current_thread", start_paused = true)]
async fn bad_urls_are_refused_before_connecting() {
    for url in ["http://127.0.0.1:1/v1/stream", "127.0.0.1:1"] {
        let err = run(
            config(url.into()),
            hello(),
            CountingSource::endless(),
            Box::new(LogActuator::new(Box::new(SharedLog::default()))),
            std::future::pending(),
        )
        .await
        .unwrap_err();
        assert!(matches!(err, ClientError::BadUrl { .. }), "{url}: {err}");
    }
}

//! The server's log lines, captured: a request's lines carry its `request_id` (the client's
//! `x-request-id` when given), a stream session's lines carry the hello's `car_id`.

mod support;

use futures_util::{SinkExt, StreamExt};
use groundnav_protocol::{ClientMessage, ServerMessage};
use groundnav_server::ServerConfig;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio_tungstenite::connect_async;
use tokio_tungstenite::tungstenite::Message;

/// Log output shared with the subscriber.
#[derive(Clone, Default)]
struct Captured(Arc<Mutex<Vec<u8>>>);

impl std::io::Write for Captured {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Captured {
    fn text(&self) -> String {
        String::from_utf8_lossy(&self.0.lock().unwrap()).into_owned()
    }
    /// Waits up to 5 s for a line containing every one of `parts`; returns it.
    async fn line_with(&self, parts: &[&str]) -> String {
        for _ in 0..500 {
            if let Some(l) = self
                .text()
                .lines()
                .find(|l| parts.iter().all(|p| l.contains(p)))
            {
                return l.to_string();
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        panic!("no line with {parts:?} in\n{}", self.text());
    }
}

/// One test, as the subscriber is process-wide.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn request_lines_carry_the_request_id_and_session_lines_the_car_id() {
    let captured = Captured::default();
    let writer = captured.clone();
    tracing_subscriber::fmt()
        .with_ansi(false)
        .with_max_level(tracing::Level::INFO)
        .with_writer(move || writer.clone())
        .init();
    let server = support::start(ServerConfig::default()).await;

    // The client's id is kept on the request's line; another request gets another id.
    let r = support::request(
        server.addr,
        "GET",
        "/healthz",
        &[("x-request-id", "req-from-client-1")],
        b"",
    )
    .await;
    assert_eq!(r.header("x-request-id"), Some("req-from-client-1"));
    let line = captured
        .line_with(&[
            "request_id=req-from-client-1",
            "route=/healthz",
            "status=200",
        ])
        .await;
    assert!(line.contains("request"), "{line}");
    let r = support::request(server.addr, "GET", "/nowhere", &[], b"").await;
    let id = r.header("x-request-id").unwrap().to_string();
    assert_ne!(id, "req-from-client-1");
    captured
        .line_with(&[&format!("request_id={id}"), "status=404"])
        .await;

    // A stream session: its opened and closed lines name the car.
    let (mut ws, _) = connect_async(format!("ws://{}/v1/stream", server.addr))
        .await
        .unwrap();
    let hello = serde_json::to_string(&ClientMessage::Hello(Box::new(support::small_hello(
        "car-log-7",
    ))))
    .unwrap();
    ws.send(Message::text(hello)).await.unwrap();
    let ready = tokio::time::timeout(Duration::from_secs(20), ws.next())
        .await
        .unwrap()
        .unwrap()
        .unwrap();
    let ready: ServerMessage = serde_json::from_str(ready.to_text().unwrap()).unwrap();
    assert!(matches!(ready, ServerMessage::Ready { .. }), "{ready:?}");
    captured
        .line_with(&["car_id=car-log-7", "stream session opened"])
        .await;
    ws.close(None).await.unwrap();
    captured
        .line_with(&["car_id=car-log-7", "stream session closed"])
        .await;
    server.stop().await;
}

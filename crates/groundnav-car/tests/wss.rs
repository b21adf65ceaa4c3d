//! `wss://` against a TLS fake server whose certificate is signed by a test CA
//! (`tests/tls/ca.pem`, leaf for `localhost` and 127.0.0.1, valid until 2126): trusted with
//! `ca_file`, refused without it. Runs on the real clock (a TLS handshake over real sockets on
//! tokio's paused clock can see its connect timeout fire first, as virtual time jumps while the
//! runtime waits for the socket), with a deadline so it can never hang.
#![cfg(feature = "tls")]

use futures_util::{SinkExt, StreamExt};
use groundnav_car::{
    ClientError, Frame, FrameSource, LogActuator, SessionConfig, SourceError, run,
};
use groundnav_protocol::{ClientMessage, PROTOCOL_VERSION, Pose, ServerMessage, decode_frame};
use rustls_pki_types::pem::PemObject;
use rustls_pki_types::{CertificateDer, PrivateKeyDer};
use std::io::Write;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use tokio::net::TcpListener;
use tokio::sync::Notify;
use tokio_tungstenite::tungstenite::Message;

fn tls_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/tls")
}

/// Endless frames.
struct Frames;
impl FrameSource for Frames {
    fn next_frame(&mut self) -> Result<Option<Frame>, SourceError> {
        Ok(Some(Frame {
            image: b"\xFF\xD8\xFFjpeg".to_vec(),
            pose: Pose {
                x_m: 0.0,
                y_m: 0.0,
                yaw_rad: 0.0,
            },
            captured_ms: 0,
            camera_pan_rad: None,
        }))
    }
}

#[derive(Clone, Default)]
struct SharedLog(Arc<Mutex<Vec<u8>>>);
impl Write for SharedLog {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(b);
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Serves TLS WebSocket connections: ready to the hello, a command per frame. Returns the
/// bearer tokens seen and a notification after the third answer.
async fn tls_server(listener: TcpListener) -> (Arc<Mutex<Vec<String>>>, Arc<Notify>) {
    let certs: Vec<CertificateDer<'static>> =
        CertificateDer::pem_file_iter(tls_dir().join("server.pem"))
            .unwrap()
            .map(|c| c.unwrap())
            .collect();
    let key = PrivateKeyDer::from_pem_file(tls_dir().join("server.key")).unwrap();
    #[allow(deprecated)]
    let provider = Arc::new(rustls::crypto::ring::default_provider());
    let config = rustls::ServerConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()
        .unwrap()
        .with_no_client_auth()
        .with_single_cert(certs, key)
        .unwrap();
    let acceptor = tokio_rustls::TlsAcceptor::from(Arc::new(config));
    let tokens = Arc::new(Mutex::new(Vec::new()));
    let seen = tokens.clone();
    let third = Arc::new(Notify::new());
    let notify = third.clone();
    tokio::spawn(async move {
        while let Ok((tcp, _)) = listener.accept().await {
            let (acceptor, seen, notify) = (acceptor.clone(), seen.clone(), notify.clone());
            tokio::spawn(async move {
                let mut answered = 0;
                let Ok(tls) = acceptor.accept(tcp).await else {
                    return; // the client refused our certificate
                };
                let check = |req: &tokio_tungstenite::tungstenite::handshake::server::Request,
                             resp| {
                    let auth = req.headers().get("authorization");
                    seen.lock()
                        .unwrap()
                        .push(auth.and_then(|v| v.to_str().ok()).unwrap_or("").to_string());
                    Ok(resp)
                };
                let Ok(mut ws) = tokio_tungstenite::accept_hdr_async(tls, check).await else {
                    return;
                };
                while let Some(Ok(msg)) = ws.next().await {
                    let reply = match msg {
                        Message::Text(t) => match serde_json::from_str::<ClientMessage>(t.as_str())
                        {
                            Ok(ClientMessage::Hello(_)) => {
                                serde_json::to_string(&ServerMessage::Ready {
                                    session: "tls".into(),
                                    protocol: PROTOCOL_VERSION,
                                    models_version: "t".into(),
                                })
                                .unwrap()
                            }
                            _ => continue,
                        },
                        Message::Binary(b) => {
                            let (h, _) = decode_frame(&b).unwrap();
                            serde_json::json!({"type":"command","seq":h.seq,"steering_rad":0.1,
                                "speed_m_s":0.2,"stop":false,"reason":"tracking","goals_reached":[],
                                "plan_version":1,"frames_dropped":0,"server_ms":1.0})
                            .to_string()
                        }
                        _ => continue,
                    };
                    let is_command = reply.contains("\"command\"");
                    if ws.send(Message::text(reply)).await.is_err() {
                        return;
                    }
                    if is_command {
                        answered += 1;
                        if answered == 3 {
                            notify.notify_one();
                        }
                    }
                }
            });
        }
    });
    (tokens, third)
}

#[tokio::test(flavor = "current_thread")]
async fn wss_with_the_servers_ca_drives_and_an_unknown_ca_is_refused() {
    tokio::time::timeout(std::time::Duration::from_secs(60), wss_checks())
        .await
        .expect("the wss checks finish within 60 s");
}

async fn wss_checks() {
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let port = listener.local_addr().unwrap().port();
    let (tokens, third) = tls_server(listener).await;
    let url = format!("wss://127.0.0.1:{port}/v1/stream");

    let mut config = SessionConfig::new(url.clone());
    config.token = Some("tls-token".into());
    config.ca_file = Some(tls_dir().join("ca.pem"));
    let log = SharedLog::default();
    let shutdown = async move {
        third.notified().await;
        tokio::time::sleep(std::time::Duration::from_millis(10)).await;
    };
    let report = run(
        config,
        hello(),
        Box::new(Frames),
        Box::new(LogActuator::new(Box::new(log.clone()))),
        shutdown,
    )
    .await
    .unwrap();
    assert_eq!(report.commands_applied, 3, "{report:?}");
    assert_eq!(tokens.lock().unwrap()[0], "Bearer tls-token");
    let text = String::from_utf8(log.0.lock().unwrap().clone()).unwrap();
    assert_eq!(text.lines().filter(|l| l.contains("\"apply\"")).count(), 3);

    // Without the CA the certificate is unknown: the attempt fails (and gives up at 1).
    let mut config = SessionConfig::new(url);
    config.max_attempts = Some(1);
    let err = run(
        config,
        hello(),
        Box::new(Frames),
        Box::new(LogActuator::new(Box::new(SharedLog::default()))),
        std::future::pending(),
    )
    .await
    .unwrap_err();
    match err {
        ClientError::GaveUp { last, .. } => {
            assert!(last.to_lowercase().contains("certificate"), "{last}")
        }
        other => panic!("expected a refused certificate, got {other}"),
    }

    // A CA file that is not PEM is a clear, immediate error.
    let mut config = SessionConfig::new(format!("wss://127.0.0.1:{port}/v1/stream"));
    config.ca_file = Some(tls_dir().join("missing.pem"));
    let err = run(
        config,
        hello(),
        Box::new(Frames),
        Box::new(LogActuator::new(Box::new(SharedLog::default()))),
        std::future::pending(),
    )
    .await
    .unwrap_err();
    assert!(matches!(err, ClientError::Tls(_)), "{err}");
}

fn hello() -> groundnav_protocol::Hello {
    let text = r#"{"protocol":1,"car_id":"car-tls",
        "camera":{"width":640,"height":480,"fx":532,"fy":532,"cx":320,"cy":240,"height_m":0.1,"pitch_rad":0.1},
        "mission":{"formula":"<>g1","regions":{"g1":{"min_x_m":1,"min_y_m":1,"max_x_m":1.5,"max_y_m":1.5}},
                   "area":{"min_x_m":0,"min_y_m":0,"max_x_m":4,"max_y_m":3}}}"#;
    serde_json::from_str(text).unwrap()
}

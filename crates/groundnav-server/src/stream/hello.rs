//! The session's hello: read within [`HELLO_TIMEOUT`], then parsed and checked and the session
//! built on the CPU pool ([`open_session`]); a refused hello gets its `error` and a close.

use super::{HELLO_TIMEOUT, error, text};
use axum::extract::ws::{CloseFrame, Message, Utf8Bytes, WebSocket};
use groundnav_nav::{HelloError, HelloLimits, Session, SessionConfig};
use groundnav_protocol::{ClientMessage, Hello};

/// A session opened from a checked hello.
pub(super) struct Opened {
    pub session: Session,
    pub max_pan_rad: f64,
    /// The session's car id, mission and area, as observers are told them (its id is set
    /// when it opens).
    pub info: crate::observe::SessionInfo,
    /// The hello as the car sent it (a recording keeps it).
    pub hello: Hello,
}

/// Reads the hello's text within [`HELLO_TIMEOUT`].
pub(super) async fn read_hello(socket: &mut WebSocket) -> Result<Utf8Bytes, HelloError> {
    let deadline = tokio::time::Instant::now() + HELLO_TIMEOUT;
    loop {
        let msg = match tokio::time::timeout_at(deadline, socket.recv()).await {
            Err(_) => {
                return Err(HelloError {
                    code: "hello_timeout",
                    message: format!("no hello within {} s", HELLO_TIMEOUT.as_secs()),
                });
            }
            Ok(None) | Ok(Some(Err(_))) | Ok(Some(Ok(Message::Close(_)))) => {
                return Err(HelloError::bad("the connection closed before the hello"));
            }
            Ok(Some(Ok(m))) => m,
        };
        match msg {
            Message::Text(t) => return Ok(t),
            Message::Binary(_) => {
                return Err(HelloError::bad(
                    "the first message must be a text hello, not a frame",
                ));
            }
            _ => {}
        }
    }
}

/// Parses and checks the hello and builds its session (the mission's translation, the map
/// and the world): work proportional to the hello, run on the CPU pool.
pub(super) fn open_session(
    text: &str,
    limits: &HelloLimits,
    config: SessionConfig,
) -> Result<Opened, HelloError> {
    let hello = match serde_json::from_str::<ClientMessage>(text) {
        Ok(ClientMessage::Hello(h)) => h,
        Ok(ClientMessage::Bye) => return Err(HelloError::bad("bye before hello")),
        Err(e) => {
            return Err(HelloError::bad(format!(
                "the first message is not a hello: {e}"
            )));
        }
    };
    let setup = groundnav_nav::validate_hello(&hello, limits)?;
    let max_pan_rad = setup.max_pan_rad;
    let info = crate::observe::SessionInfo::new("", &hello.car_id, &setup);
    Ok(Opened {
        session: Session::new(setup, config)?,
        max_pan_rad,
        info,
        hello: *hello,
    })
}

/// Answers a refused hello with its `error` and closes the connection (1008).
pub(super) async fn refuse(socket: &mut WebSocket, e: HelloError) {
    let _ = socket.send(text(&error(e.code, e.message, None))).await;
    let _ = socket
        .send(Message::Close(Some(CloseFrame {
            code: 1008,
            reason: e.code.into(),
        })))
        .await;
}

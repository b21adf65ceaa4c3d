//! `GET /v1/observe/{session}`: a read-only WebSocket that shows one session live, and
//! `GET /v1/sessions`: the sessions in service.
//!
//! # The observer protocol
//!
//! 1. The upgrade names a session in service (else 404 `unknown_session`, before the
//!    upgrade) that has fewer than [`MAX_OBSERVERS`] observers (else 503
//!    `too_many_observers` with `Retry-After`). When the server has a token, the observer proves it either with the upgrade's
//!    `Authorization: Bearer TOKEN` (a wrong one is 401 before the upgrade) or, since a
//!    browser's WebSocket cannot send headers, with its first text message
//!    `{"token": "TOKEN"}` within [`AUTH_TIMEOUT`] (a wrong or missing one is answered
//!    `{"type": "error", "code": "unauthorized"}` and the connection is closed with 1008).
//!    The token is never put in the URL, so it does not reach access logs.
//! 2. The server sends `{"type": "session", ...}` (the session's id, car id, mission, area,
//!    regions, cell size, frames so far, uptime), then one `{"type": "observation", ...}` per
//!    answered frame, at most [`MAX_UPDATES_PER_S`] a second: frames that come faster are
//!    skipped and the newest is sent (see [`super::encode::observation_message`] for the
//!    fields; the map is sent only when it changed since this observer's last one).
//! 3. When the session ends the server sends `{"type": "ended"}` and closes with 1000.
//!    Messages from the observer after the first are ignored; the observer can close at any
//!    time. Nothing an observer does reaches the car's session: it only reads the tap's
//!    channel, which holds the newest observation (see [`super`]).
//!
//! Each update is encoded on the CPU pool when a worker is idle
//! ([`crate::pool::CpuPool::run_if_idle`]); when none is, the update waits for the next
//! frame or a retry [`BUSY_RETRY`] later, and never takes a car's slot.

use super::SessionTap;
use super::encode::{observation_message, session_message};
use crate::AppState;
use crate::error::ApiError;
use axum::Json;
use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::extract::ws::{CloseFrame, Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Path, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use std::sync::Arc;
use std::time::Duration;

/// The most observers one session may have at once; one more is answered 503
/// `too_many_observers` before the upgrade.
pub const MAX_OBSERVERS: usize = 8;
/// The most observation messages one observer receives per second.
pub const MAX_UPDATES_PER_S: u32 = 10;
/// How long an observer has to send its token (when the upgrade carried none).
pub const AUTH_TIMEOUT: Duration = Duration::from_secs(5);
/// How soon an update skipped because every worker was busy is tried again.
pub const BUSY_RETRY: Duration = Duration::from_millis(20);
/// An observer that takes longer than this to accept one message is disconnected.
pub const SEND_TIMEOUT: Duration = Duration::from_secs(30);
/// Largest message an observer may send (its token), bytes.
const MAX_OBSERVER_MESSAGE: usize = 4096;

/// `GET /v1/sessions`: the sessions in service (`{"sessions": [...]}`, ordered by id).
pub async fn sessions(State(state): State<AppState>) -> Response {
    Json(serde_json::json!({ "sessions": state.observers.list() })).into_response()
}

/// `GET /v1/observe/{session}` (see the module documentation). The `/v1` token layer lets
/// this route through: it checks the token itself, in the header or the first message.
pub async fn handler(
    State(state): State<AppState>,
    Path(id): Path<String>,
    headers: HeaderMap,
    ws: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> Response {
    let Some(tap) = state.observers.get(&id) else {
        let shown: String = id.chars().take(64).collect();
        return ApiError::new(
            StatusCode::NOT_FOUND,
            "unknown_session",
            format!("no session {shown:?} is in service (see GET /v1/sessions)"),
        )
        .into_response();
    };
    if tap.observers() >= MAX_OBSERVERS {
        return ApiError {
            retry_after_s: Some(5),
            ..ApiError::new(
                StatusCode::SERVICE_UNAVAILABLE,
                "too_many_observers",
                format!("this session has {MAX_OBSERVERS} observers, the most it takes"),
            )
        }
        .into_response();
    }
    let given = headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .map(|v| crate::bearer_token(v).unwrap_or(""));
    let authorized = match (&state.config.token, given) {
        (None, _) => true,
        (Some(expected), Some(given)) if crate::token_matches(given, expected) => true,
        (Some(_), Some(_)) => return ApiError::unauthorized().into_response(),
        (Some(_), None) => false,
    };
    let ws = match ws {
        Ok(ws) => ws,
        Err(rejection) => {
            return ApiError::not_a_websocket_upgrade("/v1/observe/{session}", &rejection)
                .into_response();
        }
    };
    ws.max_message_size(MAX_OBSERVER_MESSAGE)
        .on_upgrade(move |socket| observe(state, socket, tap, authorized))
}

fn close(code: u16, reason: &'static str) -> Message {
    Message::Close(Some(CloseFrame {
        code,
        reason: reason.into(),
    }))
}

/// Waits for the observer's `{"token": ...}` and checks it.
async fn read_token(state: &AppState, socket: &mut WebSocket) -> bool {
    let Some(expected) = &state.config.token else {
        return true;
    };
    let deadline = tokio::time::Instant::now() + AUTH_TIMEOUT;
    loop {
        match tokio::time::timeout_at(deadline, socket.recv()).await {
            Ok(Some(Ok(Message::Text(t)))) => {
                let given = serde_json::from_str::<serde_json::Value>(t.as_str())
                    .ok()
                    .and_then(|v| v.get("token").and_then(|t| t.as_str()).map(String::from))
                    .unwrap_or_default();
                return crate::token_matches(&given, expected);
            }
            Ok(Some(Ok(Message::Ping(_) | Message::Pong(_)))) => {}
            _ => return false,
        }
    }
}

/// One observer, from the upgrade until it or the session ends.
async fn observe(state: AppState, mut socket: WebSocket, tap: Arc<SessionTap>, authorized: bool) {
    if !authorized && !read_token(&state, &mut socket).await {
        let refusal = serde_json::json!({
            "type": "error",
            "code": "unauthorized",
            "message": "send {\"token\": \"TOKEN\"} first (the server's --token)",
        });
        let _ = socket.send(Message::Text(refusal.to_string().into())).await;
        let _ = socket.send(close(1008, "unauthorized")).await;
        return;
    }
    let mut rx = tap.subscribe();
    if socket
        .send(Message::Text(session_message(&tap).into()))
        .await
        .is_err()
    {
        return;
    }
    // Drop the tap: the session's end must close the channel.
    drop(tap);
    let interval = Duration::from_secs(1) / MAX_UPDATES_PER_S;
    let mut last_map: Option<u64> = None;
    rx.mark_changed();
    loop {
        tokio::select! {
            changed = rx.changed() => if changed.is_err() {
                let ended = serde_json::json!({"type": "ended"}).to_string();
                let _ = socket.send(Message::Text(ended.into())).await;
                let _ = socket.send(close(1000, "session ended")).await;
                return;
            },
            msg = socket.recv() => match msg {
                Some(Ok(Message::Close(_))) | None | Some(Err(_)) => return,
                Some(Ok(_)) => continue,
            },
        }
        let Some(obs) = rx.borrow_and_update().clone() else {
            continue;
        };
        let map_version = obs.map.as_ref().map(|(v, _)| *v);
        let with_map = map_version.is_some() && map_version != last_map;
        let job = move || observation_message(&obs, with_map);
        let text = match state.pool.run_if_idle(job).await {
            Some(Ok(text)) => text,
            Some(Err(e)) => {
                tracing::warn!(error = %e, "an observation could not be encoded");
                continue;
            }
            None => {
                // Every worker is busy: try again soon with whatever is newest then.
                tokio::time::sleep(BUSY_RETRY).await;
                rx.mark_changed();
                continue;
            }
        };
        let sent_at = tokio::time::Instant::now();
        match tokio::time::timeout(SEND_TIMEOUT, socket.send(Message::Text(text.into()))).await {
            Ok(Ok(())) => {}
            // Gone, or reading nothing for SEND_TIMEOUT: let it go.
            _ => return,
        }
        if with_map {
            last_map = map_version;
        }
        tokio::time::sleep_until(sent_at + interval).await;
    }
}

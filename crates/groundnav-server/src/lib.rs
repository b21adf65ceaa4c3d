//! The groundnav service: HTTP and WebSocket endpoints over the library's pipeline.
//!
//! The server only translates requests into library calls and results into responses. It keeps
//! models loaded and shared, runs CPU work in a bounded pool ([`pool`]) that sheds load with 503
//! instead of queueing without bound, answers every error in one JSON shape ([`error`]), counts
//! what it does ([`metrics`]) and stops gracefully, finishing requests in flight.
//!
//! Middleware: request ids and CORS are tower-http's layers. The deadline and the declared-size
//! refusal are two small axum middlewares here instead of tower-http's `TimeoutLayer` and
//! `RequestBodyLimitLayer`, because those answer with bodies of their own (an empty 408, a
//! plain-text 413) and every answer of this API carries the JSON error; the body limit while
//! reading is axum's `DefaultBodyLimit`.
#![warn(missing_docs)]

pub mod config;
pub mod error;
pub mod metrics;
/// The models in service (moved to `groundnav-pipeline`, shared with the replay).
pub use groundnav_pipeline::models;
pub mod observe;
pub mod outlet;
pub mod pool;
mod routes;
pub mod stream;
mod web;

pub use config::ServerConfig;
pub use error::ApiError;
pub use groundnav_pipeline::{RoomLearning, room};
pub use models::{ModelSource, ModelStore};

use axum::Router;
use axum::extract::{MatchedPath, Request, State};
use axum::http::{HeaderValue, Method, header};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use metrics::Metrics;
use pool::CpuPool;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;
use tower_http::cors::{AllowOrigin, CorsLayer};
use tower_http::request_id::{
    MakeRequestId, PropagateRequestIdLayer, RequestId, SetRequestIdLayer,
};
use tracing::Instrument;

/// The request id header: kept when the client sends one, else made by the server; echoed on
/// every response.
pub const REQUEST_ID: axum::http::HeaderName = axum::http::HeaderName::from_static("x-request-id");

/// What every handler shares.
#[derive(Debug, Clone)]
pub struct AppState {
    /// The configuration.
    pub config: Arc<ServerConfig>,
    /// The metrics registry.
    pub metrics: Arc<Metrics>,
    /// The CPU pool.
    pub pool: CpuPool,
    /// Set when the server starts shutting down (readiness turns 503).
    pub draining: Arc<AtomicBool>,
    /// The segmentation models in service (reloadable).
    pub models: Arc<ModelStore>,
    /// Admission of stream sessions (at most `config.max_sessions` open).
    pub sessions: Arc<stream::SessionSlots>,
    /// The observation taps of the sessions in service (the web page's live view).
    pub observers: Arc<observe::Observers>,
    /// Where sessions' frames go besides the car: recordings and the Foxglove live view.
    pub outlets: Arc<outlet::Outlets>,
}

/// A request's deadline, handed to its CPU job: the search, the flow and the cuts poll
/// [`at`](Self::at) and stop once it has passed.
#[derive(Debug, Clone)]
pub struct RequestDeadline {
    /// When the request times out (`request_timeout` after its handler started).
    pub at: groundnav_core::Deadline,
    limit: std::time::Duration,
    metrics: Arc<Metrics>,
}

impl RequestDeadline {
    /// The answer of a job that stopped at the deadline: 503 `timeout`, counted in
    /// `groundnav_jobs_stopped_at_deadline_total`.
    pub fn stopped(&self) -> ApiError {
        self.metrics.count_stopped_at_deadline();
        ApiError::timeout(self.limit)
    }
}

impl AppState {
    /// The deadline of a request whose handler starts now.
    pub fn request_deadline(&self) -> RequestDeadline {
        RequestDeadline {
            at: groundnav_core::Deadline::after(self.config.request_timeout),
            limit: self.config.request_timeout,
            metrics: self.metrics.clone(),
        }
    }

    /// State for a configuration and the loaded models.
    pub fn new(config: ServerConfig, models: ModelStore) -> Self {
        let pool = CpuPool::with_lone_jobs(config.workers, config.queue, config.lone_jobs);
        let sessions = Arc::new(stream::SessionSlots::new(config.max_sessions));
        let metrics = Arc::new(Metrics::default());
        let outlets = outlet::Outlets::new(config.record.clone(), metrics.outlet().clone());
        Self {
            sessions,
            config: Arc::new(config),
            metrics,
            outlets: Arc::new(outlets),
            pool,
            draining: Arc::new(AtomicBool::new(false)),
            models: Arc::new(models),
            observers: Arc::new(observe::Observers::default()),
        }
    }
}

/// Counts requests, their latency and those in flight, by matched route, and logs one line
/// per request; everything logged while the request is served carries its `request_id`.
async fn track(State(state): State<AppState>, req: Request, next: Next) -> Response {
    let request_id = req
        .headers()
        .get(REQUEST_ID)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("-")
        .to_string();
    let span = tracing::info_span!("request", request_id = %request_id);
    let route = req
        .extensions()
        .get::<MatchedPath>()
        .map(|p| p.as_str().to_string())
        .unwrap_or_else(|| "unmatched".into());
    let method = req.method().to_string();
    let start = Instant::now();
    state.metrics.add_in_flight(1);
    let resp = next.run(req).instrument(span.clone()).await;
    state.metrics.add_in_flight(-1);
    let seconds = start.elapsed().as_secs_f64();
    let status = resp.status().as_u16();
    state
        .metrics
        .record_request(&method, &route, status, seconds);
    // One structured line per request; headers (and so tokens) are never logged.
    let _entered = span.enter();
    if status >= 500 {
        tracing::warn!(%method, %route, status, ms = seconds * 1e3, "request");
    } else {
        tracing::info!(%method, %route, status, ms = seconds * 1e3, "request");
    }
    resp
}

/// Answers 503 `timeout` when a request takes longer than the configured timeout. The CPU job
/// of a timed-out request stops too: each route hands its job the same deadline
/// ([`AppState::deadline`]), which the search, the flow and the cuts poll.
async fn deadline(State(state): State<AppState>, req: Request, next: Next) -> Response {
    match tokio::time::timeout(state.config.request_timeout, next.run(req)).await {
        Ok(resp) => resp,
        Err(_) => ApiError::timeout(state.config.request_timeout).into_response(),
    }
}

/// Answers 413 at once when the declared `Content-Length` exceeds the body limit, before a byte
/// of the body is read: without it a client that claims 100 MB and sends less would hold the
/// request open until the deadline (the body limit only trips once the limit's worth arrived).
async fn refuse_oversized(State(state): State<AppState>, req: Request, next: Next) -> Response {
    let declared = req
        .headers()
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().parse::<u64>().ok());
    if let Some(len) = declared
        && len > state.config.max_body_bytes as u64
    {
        return ApiError::payload_too_large(state.config.max_body_bytes).into_response();
    }
    next.run(req).await
}

/// How long a graceful shutdown waits for the sessions' recordings to be finished.
const SHUTDOWN_OUTLETS_WAIT: std::time::Duration = std::time::Duration::from_secs(10);

/// The admin route: it takes the admin token instead of the ordinary one when one is set.
const ADMIN_ROUTE: &str = "/v1/models/reload";

/// The observer route's prefix: [`observe::socket::handler`] checks the token itself (in the
/// upgrade's header or the first message).
const OBSERVE_PREFIX: &str = "/v1/observe/";

/// Requires the bearer token on `/v1` routes when one is configured, and on
/// [`ADMIN_ROUTE`] the admin token when one is configured (the ordinary token is then not
/// enough there). See [`token_matches`] for the comparison.
async fn require_token(State(state): State<AppState>, req: Request, next: Next) -> Response {
    // An observer's browser cannot send the header: its route checks the token itself.
    if req.uri().path().starts_with(OBSERVE_PREFIX) {
        return next.run(req).await;
    }
    let admin = req.uri().path() == ADMIN_ROUTE && state.config.admin_token.is_some();
    let expected = if admin {
        &state.config.admin_token
    } else {
        &state.config.token
    };
    if let Some(expected) = expected {
        let given = req
            .headers()
            .get(header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(bearer_token)
            .unwrap_or("");
        if !token_matches(given, expected) {
            return if admin {
                ApiError::new(
                    axum::http::StatusCode::UNAUTHORIZED,
                    "unauthorized",
                    "this route needs the admin token (Authorization: Bearer ADMIN_TOKEN)",
                )
                .into_response()
            } else {
                ApiError::unauthorized().into_response()
            };
        }
    }
    next.run(req).await
}

/// The token of an `Authorization` value in the `Bearer` scheme, the scheme's name matched
/// case-insensitively (`bearer x` and `BEARER x` give `x`); `None` for another scheme.
pub(crate) fn bearer_token(value: &str) -> Option<&str> {
    let (scheme, token) = value.trim().split_once(' ')?;
    scheme.eq_ignore_ascii_case("bearer").then(|| token.trim())
}

/// Whether `given` is the token `expected`, leaking neither content nor length through its
/// timing: both are hashed with SHA-256 and the two 32-byte digests are compared in constant
/// time (every byte XORed and OR-ed together, no early exit). An empty `given` never matches
/// a non-empty `expected` (its digest differs).
pub fn token_matches(given: &str, expected: &str) -> bool {
    use sha2::{Digest, Sha256};
    let a: [u8; 32] = Sha256::digest(given.as_bytes()).into();
    let b: [u8; 32] = Sha256::digest(expected.as_bytes()).into();
    let diff = a
        .iter()
        .zip(b.iter())
        .fold(0u8, |acc, (x, y)| acc | (x ^ y));
    std::hint::black_box(diff) == 0
}

/// Answers 405 `method_not_allowed` in the JSON error shape (axum keeps the `Allow` header).
async fn method_not_allowed(method: Method) -> Response {
    let shown: String = method.as_str().chars().take(32).collect();
    ApiError::new(
        axum::http::StatusCode::METHOD_NOT_ALLOWED,
        "method_not_allowed",
        format!("method {shown} is not allowed on this route (see the Allow header)"),
    )
    .into_response()
}

/// Makes `x-request-id` values for requests that come without one: a per-process counter
/// after a prefix drawn from the start time, e.g. `6f1c2a9b-42`.
#[derive(Debug, Clone)]
struct MakeCounterId {
    prefix: Arc<str>,
    next: Arc<AtomicU64>,
}

impl MakeCounterId {
    fn new() -> Self {
        let t = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0);
        Self {
            prefix: format!("{:08x}", (t ^ (t >> 32)) as u32).into(),
            next: Arc::new(AtomicU64::new(1)),
        }
    }
}

impl MakeRequestId for MakeCounterId {
    fn make_request_id<B>(&mut self, _: &axum::http::Request<B>) -> Option<RequestId> {
        let n = self.next.fetch_add(1, Ordering::Relaxed);
        HeaderValue::from_str(&format!("{}-{n}", self.prefix))
            .ok()
            .map(RequestId::new)
    }
}

/// The application: every route with its middleware, over `state`.
pub fn app(state: AppState) -> Router {
    let v1 = routes::v1()
        .route("/v1/stream", axum::routing::get(stream::handler))
        .route(
            "/v1/sessions",
            axum::routing::get(observe::socket::sessions),
        )
        .route(
            "/v1/observe/{session}",
            axum::routing::get(observe::socket::handler),
        )
        .layer(middleware::from_fn_with_state(state.clone(), deadline))
        .layer(middleware::from_fn_with_state(state.clone(), require_token));
    let mut router = Router::new()
        .merge(routes::ops())
        .merge(web::routes())
        .merge(v1)
        .fallback(|| async {
            ApiError::new(
                axum::http::StatusCode::NOT_FOUND,
                "not_found",
                "no such route",
            )
            .into_response()
        })
        // After every route is in: it is set on the routes registered so far.
        .method_not_allowed_fallback(method_not_allowed)
        .layer(middleware::from_fn_with_state(
            state.clone(),
            refuse_oversized,
        ))
        .layer(middleware::from_fn_with_state(state.clone(), track))
        .layer(axum::extract::DefaultBodyLimit::max(
            state.config.max_body_bytes,
        ))
        // Outermost: the id is set (or the client's kept) before `track` logs it, and copied
        // onto every response, errors included.
        .layer(PropagateRequestIdLayer::new(REQUEST_ID))
        .layer(SetRequestIdLayer::new(REQUEST_ID, MakeCounterId::new()));
    if !state.config.cors_origins.is_empty() {
        let origins: Vec<HeaderValue> = state
            .config
            .cors_origins
            .iter()
            .filter_map(|o| HeaderValue::from_str(o).ok())
            .collect();
        router = router.layer(
            CorsLayer::new()
                .allow_origin(AllowOrigin::list(origins))
                .allow_methods([Method::GET, Method::POST])
                .allow_headers([header::AUTHORIZATION, header::CONTENT_TYPE, header::ACCEPT]),
        );
    }
    router.with_state(state)
}

/// Serves `state`'s application on `listener` until `shutdown` resolves, then stops accepting,
/// turns readiness off and finishes the requests in flight.
pub async fn serve(
    listener: tokio::net::TcpListener,
    state: AppState,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    let draining = state.draining.clone();
    let outlets = state.outlets.clone();
    let router = app(state);
    axum::serve(listener, router)
        .with_graceful_shutdown(async move {
            shutdown.await;
            draining.store(true, Ordering::SeqCst);
            tracing::info!("shutting down: finishing requests in flight");
        })
        .await?;
    // Stream sessions close themselves within a drain poll, and their outlets' threads then
    // finish their recordings (summary and footer): those are waited for. Without a
    // recording or a live view there is none, and nothing waits.
    let finished =
        tokio::task::spawn_blocking(move || outlets.wait_finished(SHUTDOWN_OUTLETS_WAIT))
            .await
            .unwrap_or(false);
    if !finished {
        tracing::warn!("shutting down before every recording was finished");
    }
    Ok(())
}

//! The groundnav service: HTTP and WebSocket endpoints over the library's pipeline.
//!
//! The server only translates requests into library calls and results into responses. It keeps
//! models loaded and shared, runs CPU work in a bounded pool ([`pool`]) that sheds load with 503
//! instead of queueing without bound, answers every error in one JSON shape ([`error`]), counts
//! what it does ([`metrics`]) and stops gracefully, finishing requests in flight.
#![warn(missing_docs)]

pub mod config;
pub mod error;
pub mod metrics;
pub mod models;
pub mod pool;
mod routes;
pub mod stream;

pub use config::ServerConfig;
pub use error::ApiError;
pub use models::{ModelSource, ModelStore};

use axum::Router;
use axum::extract::{MatchedPath, Request, State};
use axum::http::{HeaderValue, Method, header};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use metrics::Metrics;
use pool::CpuPool;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;
use tower_http::cors::{AllowOrigin, CorsLayer};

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
}

impl AppState {
    /// State for a configuration and the loaded models.
    pub fn new(config: ServerConfig, models: ModelStore) -> Self {
        let pool = CpuPool::with_lone_jobs(config.workers, config.queue, config.lone_jobs);
        Self {
            config: Arc::new(config),
            metrics: Arc::new(Metrics::default()),
            pool,
            draining: Arc::new(AtomicBool::new(false)),
            models: Arc::new(models),
        }
    }
}

/// Counts requests, their latency and those in flight, by matched route.
async fn track(State(state): State<AppState>, req: Request, next: Next) -> Response {
    let route = req
        .extensions()
        .get::<MatchedPath>()
        .map(|p| p.as_str().to_string())
        .unwrap_or_else(|| "unmatched".into());
    let method = req.method().to_string();
    let start = Instant::now();
    state.metrics.add_in_flight(1);
    let resp = next.run(req).await;
    state.metrics.add_in_flight(-1);
    let seconds = start.elapsed().as_secs_f64();
    let status = resp.status().as_u16();
    state
        .metrics
        .record_request(&method, &route, status, seconds);
    // One structured line per request; headers (and so tokens) are never logged.
    if status >= 500 {
        tracing::warn!(%method, %route, status, ms = seconds * 1e3, "request");
    } else {
        tracing::info!(%method, %route, status, ms = seconds * 1e3, "request");
    }
    resp
}

/// Answers 503 `timeout` when a request takes longer than the configured timeout.
async fn deadline(State(state): State<AppState>, req: Request, next: Next) -> Response {
    match tokio::time::timeout(state.config.request_timeout, next.run(req)).await {
        Ok(resp) => resp,
        Err(_) => ApiError {
            retry_after_s: Some(1),
            ..ApiError::new(
                axum::http::StatusCode::SERVICE_UNAVAILABLE,
                "timeout",
                format!(
                    "the request took longer than {:.1} s",
                    state.config.request_timeout.as_secs_f64()
                ),
            )
        }
        .into_response(),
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

/// Requires the bearer token on `/v1` routes when one is configured. The comparison takes the
/// same time whatever the token's content.
async fn require_token(State(state): State<AppState>, req: Request, next: Next) -> Response {
    if let Some(expected) = &state.config.token {
        let given = req
            .headers()
            .get(header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.strip_prefix("Bearer "))
            .unwrap_or("");
        if !constant_time_eq(given.as_bytes(), expected.as_bytes()) {
            return ApiError::unauthorized().into_response();
        }
    }
    next.run(req).await
}

fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// The application: every route with its middleware, over `state`.
pub fn app(state: AppState) -> Router {
    let v1 = routes::v1()
        .route("/v1/stream", axum::routing::get(stream::handler))
        .layer(middleware::from_fn_with_state(state.clone(), deadline))
        .layer(middleware::from_fn_with_state(state.clone(), require_token));
    let mut router = Router::new()
        .merge(routes::ops())
        .merge(v1)
        .fallback(|| async {
            ApiError::new(
                axum::http::StatusCode::NOT_FOUND,
                "not_found",
                "no such route",
            )
            .into_response()
        })
        .layer(middleware::from_fn_with_state(
            state.clone(),
            refuse_oversized,
        ))
        .layer(middleware::from_fn_with_state(state.clone(), track))
        .layer(axum::extract::DefaultBodyLimit::max(
            state.config.max_body_bytes,
        ));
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
    let router = app(state);
    axum::serve(listener, router)
        .with_graceful_shutdown(async move {
            shutdown.await;
            draining.store(true, Ordering::SeqCst);
            tracing::info!("shutting down: finishing requests in flight");
        })
        .await
}

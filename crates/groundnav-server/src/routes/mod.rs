//! Routes: operations (`/healthz`, `/readyz`, `/metrics`) and the versioned API (`/v1`).

pub mod body;
mod depth;
pub mod encode;
mod models;
mod ops;
mod plan;
mod segment;
mod segment_pair;

use crate::AppState;
use axum::Router;
use axum::routing::{get, post};

/// Routes that need no token: probes and metrics.
pub fn ops() -> Router<AppState> {
    Router::new()
        .route("/healthz", get(ops::healthz))
        .route("/readyz", get(ops::readyz))
        .route("/metrics", get(ops::metrics))
}

/// The versioned API; the token layer is added by the caller.
pub fn v1() -> Router<AppState> {
    Router::new()
        .route("/v1/status", get(ops::status))
        .route("/v1/plan", post(plan::plan))
        .route("/v1/segment", post(segment::segment))
        .route("/v1/depth", post(depth::depth))
        .route("/v1/models", get(models::models))
        .route("/v1/models/reload", post(models::reload))
}

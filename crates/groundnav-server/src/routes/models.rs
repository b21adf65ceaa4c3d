//! `GET /v1/models` and `POST /v1/models/reload`.

use crate::AppState;
use crate::error::ApiError;
use axum::Json;
use axum::extract::State;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use serde_json::json;

/// `GET /v1/models`: the segmentation models in service.
pub async fn models(State(state): State<AppState>) -> impl IntoResponse {
    Json(json!({"segmentation": state.models.current().info()}))
}

/// `POST /v1/models/reload`: re-reads the model source and swaps the models in; requests in
/// flight finish with the models they started with. Needs a configured token (the token layer
/// checks it): the admin token when one is set (`admin_token`; the ordinary token is then not
/// enough), else the ordinary `/v1` token. With neither the route is disabled (403), so an open
/// server cannot be made to reload by anyone. A broken file is a 422 and the old models stay in
/// service.
pub async fn reload(State(state): State<AppState>) -> Response {
    if state.config.token.is_none() && state.config.admin_token.is_none() {
        return ApiError::new(
            StatusCode::FORBIDDEN,
            "admin_disabled",
            "model reload over HTTP needs a token (--admin-token or --token); use SIGHUP instead",
        )
        .into_response();
    }
    let store = state.models.clone();
    match tokio::task::spawn_blocking(move || store.reload()).await {
        Ok(Ok(info)) => {
            tracing::info!(version = %info.version, "models reloaded (admin route)");
            Json(json!({"reloaded": true, "segmentation": info})).into_response()
        }
        Ok(Err(e)) => ApiError::unprocessable("invalid_models", e.to_string()).into_response(),
        Err(e) => ApiError::internal(format!("the reload task failed: {e}")).into_response(),
    }
}

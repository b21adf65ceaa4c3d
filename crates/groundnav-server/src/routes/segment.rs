//! `POST /v1/segment`: the floor mask of one frame.
//!
//! The body is a JPEG or PNG, or `multipart/form-data` with the frame, the frame before it
//! and optionally the motion between them and the camera: then the plane cue of the pair is
//! fused too ([`super::segment_pair`]). The answer is JSON (mask as a base64 PNG at the input size,
//! free-space boundary per column, ground fraction, per-stage timings, model version); with
//! `Accept: image/png` the mask PNG itself (255 = floor, 0 = not); with `?overlay=1` a JPEG of
//! the frame with the floor tinted green.

use crate::AppState;
use crate::error::ApiError;
use crate::routes::body::{Body, bytes, content_type, decode_image, require_image_type};
use crate::routes::encode::{bytes_response, jpeg, json_response, png};
use crate::routes::segment_pair::{PairRequest, plane_json, read_pair};
use axum::extract::{FromRequest, Multipart, Query, Request, State};
use axum::http::{HeaderMap, HeaderValue, header};
use axum::response::{IntoResponse, Response};
use base64::Engine;
use groundnav_segment::{SegmentError, Segmentation, StageTimings, tint_mask};
use image::GrayImage;
use serde_json::json;
use std::collections::HashMap;

/// What the client asked for.
enum Output {
    Json,
    MaskPng,
    OverlayJpeg,
}

fn wanted(headers: &HeaderMap, query: &HashMap<String, String>) -> Result<Output, ApiError> {
    match query.get("overlay").map(String::as_str) {
        None | Some("0") | Some("false") => {}
        Some("1") | Some("true") => return Ok(Output::OverlayJpeg),
        Some(other) => {
            return Err(ApiError::bad_request(
                "invalid_query",
                format!("overlay: expected 1 or 0, got {other:?}"),
            ));
        }
    }
    if let Some(unknown) = query.keys().find(|k| k.as_str() != "overlay") {
        return Err(ApiError::bad_request(
            "invalid_query",
            format!("{unknown}: unknown query parameter (only overlay is accepted)"),
        ));
    }
    let accept = headers
        .get(header::ACCEPT)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("");
    Ok(
        if accept.contains("image/png") && !accept.contains("application/json") {
            Output::MaskPng
        } else {
            Output::Json
        },
    )
}

/// Stage timings of the pipeline into the metrics, seconds.
fn record_stages(state: &AppState, t: &StageTimings, decode_ms: f64) {
    let m = &state.metrics;
    m.record_stage("decode", decode_ms / 1e3);
    m.record_stage("resize", t.resize_ms / 1e3);
    m.record_stage("slic", t.slic_ms / 1e3);
    m.record_stage("features", t.features_ms / 1e3);
    m.record_stage("svm_kde", t.svm_kde_ms / 1e3);
    m.record_stage("geometry", t.geometry_ms / 1e3);
    m.record_stage("fusion", t.fusion_ms / 1e3);
    m.record_stage("gmm", t.gmm_ms.iter().sum::<f64>() / 1e3);
    m.record_stage("cut", t.cut_ms.iter().sum::<f64>() / 1e3);
    m.record_stage("segment_total", t.total_ms / 1e3);
}

/// `POST /v1/segment`.
pub async fn segment(
    State(state): State<AppState>,
    headers: HeaderMap,
    query: Result<Query<HashMap<String, String>>, axum::extract::rejection::QueryRejection>,
    request: Request,
) -> Response {
    match segment_inner(state, headers, query, request).await {
        Ok(resp) => resp,
        Err(e) => e.into_response(),
    }
}

/// What a request gives: one frame, or a frame with the frame before it.
enum Input {
    One(axum::body::Bytes),
    Pair(PairRequest),
}

async fn segment_inner(
    state: AppState,
    headers: HeaderMap,
    query: Result<Query<HashMap<String, String>>, axum::extract::rejection::QueryRejection>,
    request: Request,
) -> Result<Response, ApiError> {
    let Query(query) = query.map_err(|e| ApiError::bad_request("invalid_query", e.body_text()))?;
    let output = wanted(&headers, &query)?;
    let input = if content_type(&headers) == "multipart/form-data" {
        let multipart = Multipart::from_request(request, &state)
            .await
            .map_err(|e| ApiError::bad_request("invalid_multipart", e.body_text()))?;
        Input::Pair(read_pair(multipart).await?)
    } else {
        require_image_type(&headers)?;
        let body: Body = axum::body::Bytes::from_request(request, &state).await;
        Input::One(bytes(body)?)
    };
    let limits = state.config.decode_limits;
    let models = state.models.current();
    let version = models.info().version.clone();
    let job_version = version.clone();
    let deadline = state.request_deadline();
    // Decoding, segmentation and the answer's encoding (PNG, JPEG, base64, JSON) all run in
    // the pool: nothing proportional to the image runs on the async runtime.
    let (resp, timings, decode_ms) = state
        .pool
        .run(&state.metrics, move || -> Result<_, ApiError> {
            let t = std::time::Instant::now();
            let (frame, previous) = match &input {
                Input::One(bytes) => (decode_image("body", bytes, &limits)?, None),
                Input::Pair(pair) => (
                    decode_image("frame", &pair.frame, &limits)?,
                    Some(decode_image("previous", &pair.previous, &limits)?),
                ),
            };
            let decode_ms = t.elapsed().as_secs_f64() * 1e3;
            let plane = match (&input, &previous) {
                (Input::Pair(pair), Some(previous)) => Some(pair.plane_cue(&frame, previous)?),
                _ => None,
            };
            let evidence = plane.as_ref().map(|p| &p.evidence);
            let seg = models
                .with_segmenter(|s| s.segment_with(&frame, deadline.at, evidence, None))
                .map_err(ApiError::internal)?
                .map_err(|e| match e {
                    SegmentError::DeadlinePassed { .. } => deadline.stopped(),
                    e => ApiError::unprocessable("segmentation_failed", e.to_string()),
                })?;
            let plane = plane.as_ref().map(plane_json);
            let resp = answer(output, frame, &seg, decode_ms, &job_version, plane)?;
            Ok((resp, seg.timings, decode_ms))
        })
        .await??;
    record_stages(&state, &timings, decode_ms);
    let mut resp = resp;
    if let Ok(v) = HeaderValue::from_str(&version) {
        resp.headers_mut().insert("x-model-version", v);
    }
    Ok(resp)
}

/// The encoded answer of one segmented frame, as `output` asks.
fn answer(
    output: Output,
    mut frame: image::RgbImage,
    seg: &Segmentation,
    decode_ms: f64,
    version: &str,
    plane: Option<serde_json::Value>,
) -> Result<Response, ApiError> {
    let mask = || {
        GrayImage::from_fn(seg.width, seg.height, |x, y| {
            image::Luma([if seg.mask[(y * seg.width + x) as usize] {
                255
            } else {
                0
            }])
        })
    };
    Ok(match output {
        Output::MaskPng => bytes_response("image/png", png(&mask())?),
        Output::OverlayJpeg => {
            tint_mask(&mut frame, &seg.mask, [40, 220, 60], 0.45);
            bytes_response("image/jpeg", jpeg(&frame, 85)?)
        }
        Output::Json => {
            let mut body = json!({
                "width": seg.width,
                "height": seg.height,
                "ground_fraction": seg.ground_fraction,
                "free_space_rows": seg.free_space_rows,
                "mask_png_base64": base64::engine::general_purpose::STANDARD.encode(png(&mask())?),
                "working_size": seg.working_size,
                "timings_ms": {
                    "decode": decode_ms,
                    "stages": seg.timings,
                },
                "model_version": version,
            });
            if let Some(p) = plane {
                body["plane_cue"] = p;
            }
            json_response(&body)?
        }
    })
}

//! Reading request bodies: the media type, the size limit, JSON and images, each failure a
//! clear [`ApiError`].

use crate::error::ApiError;
use axum::extract::Multipart;
use axum::extract::rejection::BytesRejection;
use axum::http::{HeaderMap, StatusCode, header};
use groundnav_core::image_io::{DecodeError, DecodeLimits, decode};
use image::RgbImage;
use serde_json::Value;
use std::collections::HashMap;

/// The raw body, or why it could not be read (too large, cut off).
pub type Body = Result<axum::body::Bytes, BytesRejection>;

/// The request's `Content-Type` without parameters, lower case (`""` when absent).
pub fn content_type(headers: &HeaderMap) -> String {
    headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("")
        .split(';')
        .next()
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase()
}

/// The body's bytes: 413 when over the limit, 400 when unreadable or empty.
pub fn bytes(body: Body) -> Result<axum::body::Bytes, ApiError> {
    let bytes = body.map_err(|rejection| {
        if rejection.status() == axum::http::StatusCode::PAYLOAD_TOO_LARGE {
            ApiError::new(
                rejection.status(),
                "payload_too_large",
                rejection.body_text(),
            )
        } else {
            ApiError::bad_request("unreadable_body", rejection.body_text())
        }
    })?;
    if bytes.is_empty() {
        return Err(ApiError::bad_request(
            "empty_body",
            "the request body is empty",
        ));
    }
    Ok(bytes)
}

/// The body's bytes after checking that its media type is JSON and its size; parse them with
/// [`parse_json`] (inside a pool job: the parse is proportional to the body).
pub fn json_bytes(headers: &HeaderMap, body: Body) -> Result<axum::body::Bytes, ApiError> {
    let ctype = content_type(headers);
    if ctype != "application/json" {
        return Err(ApiError::unsupported_media_type(format!(
            "expected Content-Type: application/json, got {:?}",
            if ctype.is_empty() { "nothing" } else { &ctype }
        )));
    }
    bytes(body)
}

/// Parses a JSON body: 400 `malformed_json` when it is not JSON.
pub fn parse_json(bytes: &[u8]) -> Result<Value, ApiError> {
    serde_json::from_slice(bytes).map_err(|e| {
        ApiError::bad_request("malformed_json", format!("the body is not valid JSON: {e}"))
    })
}

/// Media types an image body may be sent as.
pub const IMAGE_TYPES: [&str; 3] = ["image/jpeg", "image/png", "application/octet-stream"];

/// Checks that `headers` announce an image (JPEG, PNG, or octet-stream with the format read
/// from the bytes): 415 otherwise.
pub fn require_image_type(headers: &HeaderMap) -> Result<(), ApiError> {
    let ctype = content_type(headers);
    if IMAGE_TYPES.contains(&ctype.as_str()) {
        Ok(())
    } else {
        Err(ApiError::unsupported_media_type(format!(
            "expected Content-Type image/jpeg or image/png, got {:?}",
            if ctype.is_empty() { "nothing" } else { &ctype }
        )))
    }
}

/// Decodes an image with the server's limits; the field name goes into the message.
/// Too large → 413 `image_too_large`; not JPEG/PNG → 415; corrupt or truncated → 400.
/// Run it on a CPU worker: decoding a large image takes milliseconds.
pub fn decode_image(
    field: &str,
    bytes: &[u8],
    limits: &DecodeLimits,
) -> Result<RgbImage, ApiError> {
    match decode(bytes, limits) {
        Ok(img) => Ok(img.to_rgb8()),
        Err(e @ DecodeError::TooLarge { .. }) => Err(ApiError::new(
            axum::http::StatusCode::PAYLOAD_TOO_LARGE,
            "image_too_large",
            format!("{field}: {e}"),
        )),
        Err(e @ DecodeError::UnsupportedFormat) => {
            Err(ApiError::unsupported_media_type(format!("{field}: {e}")))
        }
        Err(e) => Err(ApiError::bad_request(
            "invalid_image",
            format!("{field}: {e}"),
        )),
    }
}

/// The parts of a `multipart/form-data` body by name, each one of `names` at most once.
/// A part of another name or a repeated one is 400 `invalid_multipart` (the message lists
/// `expected`); a body over the limit is 413 `payload_too_large`.
pub async fn multipart_parts(
    mut multipart: Multipart,
    names: &[&'static str],
    expected: &str,
) -> Result<HashMap<&'static str, Vec<u8>>, ApiError> {
    let mut parts = HashMap::new();
    loop {
        let field = match multipart.next_field().await {
            Ok(Some(f)) => f,
            Ok(None) => break,
            Err(e) => return Err(multipart_error(e.status(), e.body_text())),
        };
        let name = field.name().unwrap_or("").to_string();
        let Some(&known) = names.iter().find(|n| **n == name) else {
            return Err(ApiError::bad_request(
                "invalid_multipart",
                format!("unknown part {name:?}: expected {expected}"),
            ));
        };
        let data = field
            .bytes()
            .await
            .map_err(|e| multipart_error(e.status(), format!("part {name:?}: {}", e.body_text())))?
            .to_vec();
        if parts.insert(known, data).is_some() {
            return Err(ApiError::bad_request(
                "invalid_multipart",
                format!("part {name:?} is given twice"),
            ));
        }
    }
    Ok(parts)
}

/// A multipart body's failure: 413 `payload_too_large` over the limit, else 400
/// `invalid_multipart`.
pub fn multipart_error(status: StatusCode, text: String) -> ApiError {
    if status == StatusCode::PAYLOAD_TOO_LARGE {
        ApiError::new(status, "payload_too_large", text)
    } else {
        ApiError::bad_request("invalid_multipart", text)
    }
}

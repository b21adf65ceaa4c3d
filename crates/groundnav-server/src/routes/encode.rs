//! Encoding answers: response images and JSON bodies, done inside the CPU pool's jobs.

use crate::error::ApiError;
use axum::http::header;
use axum::response::{IntoResponse, Response};
use image::codecs::jpeg::JpegEncoder;
use image::codecs::png::PngEncoder;
use image::{
    EncodableLayout, ExtendedColorType, ImageBuffer, ImageEncoder, PixelWithColorType, RgbImage,
};

/// Any 8- or 16-bit image as PNG bytes (16-bit samples are handed over in native order, which
/// the encoder expects).
pub fn png<P: PixelWithColorType>(
    img: &ImageBuffer<P, Vec<P::Subpixel>>,
) -> Result<Vec<u8>, ApiError>
where
    [P::Subpixel]: EncodableLayout,
{
    let mut out = Vec::new();
    PngEncoder::new(&mut out)
        .write_image(
            img.as_raw().as_bytes(),
            img.width(),
            img.height(),
            P::COLOR_TYPE,
        )
        .map_err(|e| ApiError::internal(format!("encoding a PNG: {e}")))?;
    Ok(out)
}

/// An RGB image as JPEG bytes of the given quality (1–100).
pub fn jpeg(img: &RgbImage, quality: u8) -> Result<Vec<u8>, ApiError> {
    let mut out = Vec::new();
    JpegEncoder::new_with_quality(&mut out, quality)
        .write_image(
            img.as_raw(),
            img.width(),
            img.height(),
            ExtendedColorType::Rgb8,
        )
        .map_err(|e| ApiError::internal(format!("encoding a JPEG: {e}")))?;
    Ok(out)
}

/// A JSON answer serialised to its bytes: called inside CPU pool jobs, so that large answers
/// (base64 images, trajectories) are not serialised on the async runtime.
pub fn json_response(value: &serde_json::Value) -> Result<Response, ApiError> {
    let bytes = serde_json::to_vec(value)
        .map_err(|e| ApiError::internal(format!("encoding the answer as JSON: {e}")))?;
    Ok(([(header::CONTENT_TYPE, "application/json")], bytes).into_response())
}

/// An image answer of the given media type.
pub fn bytes_response(content_type: &'static str, bytes: Vec<u8>) -> Response {
    ([(header::CONTENT_TYPE, content_type)], bytes).into_response()
}

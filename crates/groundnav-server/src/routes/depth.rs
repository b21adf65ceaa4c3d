//! `POST /v1/depth`: depth of the first frame of a pair with a known camera motion.
//!
//! The body is `multipart/form-data` with the parts
//! - `frame0`, `frame1`: the two frames (JPEG or PNG, same size);
//! - either `meta`: a DATASET.md `meta.json` (intrinsics, camera height and pitch, `baseline_m`
//!   and `direction`), or `camera` (`{"intrinsics": {"width", "height", "fx", "fy", "cx",
//!   "cy", "distortion"}, "mount": {"height_m", "pitch_rad"}}`, mount and distortion optional)
//!   together with `motion`
//!   (`{"translation_m": [right, down, forward], "rotation_rad": [rx, ry, rz]}`: the second
//!   camera in the first camera's frame, metres and a rotation vector in radians);
//! - the lens: `distortion` in the intrinsics or the meta.json, `{"model": "radial_tangential",
//!   "k1", "k2", "p1", "p2", "k3"}` or `{"model": "fisheye", "k1", "k2", "k3", "k4"}`
//!   (`groundnav_core::lens`); absent, the camera is taken for a pinhole. Pixels are undistorted
//!   where they are back-projected (flow, depth, floor distances), the frames not resampled;
//! - optionally `floor`: the first frame's floor mask (PNG, 255 = floor). Without it, and with a
//!   mount, the server segments `frame0` with its models.
//!
//! The answer is JSON: depth as a base64 16-bit PNG (millimetres along the optical axis,
//! 0 = invalid), confidence as a base64 8-bit PNG (255 = 1), the share of valid pixels and the
//! distance to the floor's boundary per column. `Accept: image/png` returns the depth PNG itself.
//!
//! Depth is computed at a bounded size: frames of more than [`MAX_DEPTH_PIXELS`] pixels (640 x
//! 480) are scaled down, keeping their aspect, with the floor mask and the intrinsics, and the
//! answer (`width`, `height` and the images) is at that working size. The prior check of
//! `groundnav depth` is on (pixels whose flow the floor prior rather than the frames decides
//! are invalid), so the served depth is the one the project's depth bar measures
//! (docs/experiments/depth.md).

use crate::AppState;
use crate::error::ApiError;
use crate::routes::body::{decode_image, multipart_parts};
use crate::routes::encode::{bytes_response, json_response, png};
use axum::extract::multipart::MultipartRejection;
use axum::extract::{Multipart, State};
use axum::http::{HeaderMap, header};
use axum::response::{IntoResponse, Response};
use base64::Engine;
use groundnav_core::Plane;
use groundnav_core::camera::{CameraMount, Intrinsics};
use groundnav_core::dataset::SceneMeta;
use groundnav_depth::floor_geometry::FloorMask;
use groundnav_depth::flow::{FarnebackParams, FlowError};
use groundnav_depth::motion::CameraMotion;
use groundnav_depth::pair::{
    PairError, PairInput, PairParams, PairResult, PriorCheck, depth_from_pair,
};
use groundnav_segment::SegmentError;
use serde::Deserialize;
use serde_json::json;
use std::time::Instant;

/// Most pixels of a frame depth is computed at (640 x 480); larger frames are scaled down.
pub const MAX_DEPTH_PIXELS: u64 = 640 * 480;

/// The working size of a `w` x `h` frame: itself when it has at most [`MAX_DEPTH_PIXELS`]
/// pixels, else the largest size of the same aspect within that (each side at least 1).
fn working_size(w: u32, h: u32) -> (u32, u32) {
    let pixels = w as u64 * h as u64;
    if pixels <= MAX_DEPTH_PIXELS {
        return (w, h);
    }
    let s = (MAX_DEPTH_PIXELS as f64 / pixels as f64).sqrt();
    let fit = |v: u32| ((v as f64 * s).floor() as u32).max(1);
    (fit(w), fit(h))
}

/// The `camera` part.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraPart {
    intrinsics: Intrinsics,
    #[serde(default)]
    mount: Option<CameraMount>,
}

/// The `motion` part.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MotionPart {
    translation_m: [f64; 3],
    #[serde(default)]
    rotation_rad: Option<[f64; 3]>,
}

/// The parts of a request, as bytes.
#[derive(Default)]
struct Parts {
    frame0: Option<Vec<u8>>,
    frame1: Option<Vec<u8>>,
    meta: Option<Vec<u8>>,
    camera: Option<Vec<u8>>,
    motion: Option<Vec<u8>>,
    floor: Option<Vec<u8>>,
}

async fn read_parts(multipart: Multipart) -> Result<Parts, ApiError> {
    let mut parts = multipart_parts(
        multipart,
        &["frame0", "frame1", "meta", "camera", "motion", "floor"],
        "frame0, frame1, meta or camera and motion, floor",
    )
    .await?;
    Ok(Parts {
        frame0: parts.remove("frame0"),
        frame1: parts.remove("frame1"),
        meta: parts.remove("meta"),
        camera: parts.remove("camera"),
        motion: parts.remove("motion"),
        floor: parts.remove("floor"),
    })
}

fn json_part<T: for<'de> Deserialize<'de>>(name: &str, bytes: &[u8]) -> Result<T, ApiError> {
    serde_json::from_slice(bytes)
        .map_err(|e| ApiError::unprocessable("invalid_camera", format!("{name}: {e}")))
}

/// The camera and its motion from the parts.
fn camera_and_motion(
    parts: &Parts,
) -> Result<(Intrinsics, Option<CameraMount>, CameraMotion), ApiError> {
    let (k, mount, motion) = match (&parts.meta, &parts.camera, &parts.motion) {
        (Some(meta), None, motion) => {
            let text = std::str::from_utf8(meta)
                .map_err(|_| ApiError::unprocessable("invalid_camera", "meta: not UTF-8 text"))?;
            let meta = SceneMeta::from_json(text)
                .map_err(|e| ApiError::unprocessable("invalid_camera", format!("meta: {e}")))?;
            let motion = match motion {
                Some(m) => motion_from(json_part::<MotionPart>("motion", m)?)?,
                None => CameraMotion::translation(meta.translation_m().ok_or_else(|| {
                    ApiError::unprocessable(
                        "invalid_camera",
                        "meta: baseline_m is missing and no motion part was given",
                    )
                })?),
            };
            (meta.intrinsics(), Some(meta.mount()), motion)
        }
        (None, Some(camera), Some(motion)) => {
            let camera: CameraPart = json_part("camera", camera)?;
            camera.intrinsics.validate().map_err(|e| {
                ApiError::unprocessable("invalid_camera", format!("camera.intrinsics: {e}"))
            })?;
            if let Some(m) = &camera.mount {
                check_mount(m)?;
            }
            let motion = motion_from(json_part::<MotionPart>("motion", motion)?)?;
            (camera.intrinsics, camera.mount, motion)
        }
        (Some(_), Some(_), _) => {
            return Err(ApiError::bad_request(
                "invalid_multipart",
                "give either meta or camera, not both",
            ));
        }
        (None, Some(_), None) => {
            return Err(ApiError::bad_request(
                "invalid_multipart",
                "part \"motion\" is required with \"camera\"",
            ));
        }
        (None, None, _) => {
            return Err(ApiError::bad_request(
                "invalid_multipart",
                "part \"meta\" or \"camera\" is required",
            ));
        }
    };
    Ok((k, mount, motion))
}

/// A request's camera mount: 422 `invalid_camera` unless its height is positive and its
/// pitch within ±π/2.
pub(super) fn check_mount(m: &CameraMount) -> Result<(), ApiError> {
    if m.height_m.is_finite()
        && m.height_m > 0.0
        && m.pitch_rad.is_finite()
        && m.pitch_rad.abs() < std::f64::consts::FRAC_PI_2
    {
        Ok(())
    } else {
        Err(ApiError::unprocessable(
            "invalid_camera",
            "camera.mount: height_m must be positive and |pitch_rad| below pi/2",
        ))
    }
}

fn motion_from(m: MotionPart) -> Result<CameraMotion, ApiError> {
    let finite = |v: &[f64; 3]| v.iter().all(|x| x.is_finite());
    if !finite(&m.translation_m) {
        return Err(ApiError::unprocessable(
            "invalid_camera",
            "motion.translation_m: must be three finite numbers (metres)",
        ));
    }
    let motion = CameraMotion::translation(m.translation_m);
    if motion.baseline_m() < 1e-4 {
        return Err(ApiError::unprocessable(
            "invalid_camera",
            "motion.translation_m: the camera must move (at least 0.1 mm) for depth from flow",
        ));
    }
    Ok(match m.rotation_rad {
        Some(r) if finite(&r) => motion.with_rotation_vector(r),
        Some(_) => {
            return Err(ApiError::unprocessable(
                "invalid_camera",
                "motion.rotation_rad: must be three finite numbers (radians)",
            ));
        }
        None => motion,
    })
}

/// `POST /v1/depth`.
pub async fn depth(
    State(state): State<AppState>,
    headers: HeaderMap,
    multipart: Result<Multipart, MultipartRejection>,
) -> Response {
    match depth_inner(state, headers, multipart).await {
        Ok(r) => r,
        Err(e) => e.into_response(),
    }
}

async fn depth_inner(
    state: AppState,
    headers: HeaderMap,
    multipart: Result<Multipart, MultipartRejection>,
) -> Result<Response, ApiError> {
    let multipart = multipart.map_err(|e| {
        ApiError::unsupported_media_type(format!(
            "expected Content-Type: multipart/form-data with parts frame0, frame1, meta or camera and motion: {}",
            e.body_text()
        ))
    })?;
    let want_png = headers
        .get(header::ACCEPT)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|a| a.contains("image/png") && !a.contains("application/json"));
    let parts = read_parts(multipart).await?;
    let (k, mount, motion) = camera_and_motion(&parts)?;
    let (Some(f0), Some(f1)) = (parts.frame0.clone(), parts.frame1.clone()) else {
        return Err(ApiError::bad_request(
            "invalid_multipart",
            "parts \"frame0\" and \"frame1\" are required",
        ));
    };
    let floor = parts.floor.clone();
    let limits = state.config.decode_limits;
    let models = state.models.current();
    let metrics = state.metrics.clone();
    let deadline = state.request_deadline();
    let result = state
        .pool
        .run(&state.metrics, move || -> Result<_, ApiError> {
            let t = Instant::now();
            let img0 = decode_image("frame0", &f0, &limits)?;
            let img1 = decode_image("frame1", &f1, &limits)?;
            if img0.dimensions() != img1.dimensions() {
                return Err(ApiError::unprocessable(
                    "size_mismatch",
                    format!(
                        "frame0 is {}x{} pixels, frame1 {}x{}",
                        img0.width(),
                        img0.height(),
                        img1.width(),
                        img1.height()
                    ),
                ));
            }
            let (in_w, in_h) = img0.dimensions();
            if in_w < 32 || in_h < 32 {
                return Err(ApiError::unprocessable(
                    "image_too_small",
                    format!("frame0: {in_w}x{in_h} pixels; depth needs at least 32x32"),
                ));
            }
            let (w, h) = working_size(in_w, in_h);
            let (img0, img1) = if (w, h) == (in_w, in_h) {
                (img0, img1)
            } else {
                let fit = |i: &image::RgbImage| {
                    image::imageops::resize(i, w, h, image::imageops::FilterType::Triangle)
                };
                (fit(&img0), fit(&img1))
            };
            let k = k.scaled_to(w, h);
            let decode_ms = t.elapsed().as_secs_f64() * 1e3;
            let t = Instant::now();
            let mask = match (floor, mount) {
                (Some(bytes), _) => {
                    let m = decode_image("floor", &bytes, &limits)?;
                    if m.dimensions() != (in_w, in_h) {
                        return Err(ApiError::unprocessable(
                            "size_mismatch",
                            format!(
                                "floor is {}x{} pixels, the frames {in_w}x{in_h}",
                                m.width(),
                                m.height()
                            ),
                        ));
                    }
                    let grey = image::DynamicImage::ImageRgb8(m).to_luma8();
                    let grey = if (w, h) == (in_w, in_h) {
                        grey
                    } else {
                        image::imageops::resize(&grey, w, h, image::imageops::FilterType::Nearest)
                    };
                    Some(FloorMask::from_gray(&grey))
                }
                (None, Some(_)) => {
                    let seg = models
                        .with_segmenter(|s| s.segment_within(&img0, deadline.at))
                        .map_err(ApiError::internal)?
                        .map_err(|e| match e {
                            SegmentError::DeadlinePassed { .. } => deadline.stopped(),
                            e => ApiError::unprocessable("segmentation_failed", e.to_string()),
                        })?;
                    Some(FloorMask::from_fn(w as usize, h as usize, |x, y| {
                        seg.mask[y * w as usize + x]
                    }))
                }
                (None, None) => None,
            };
            let segment_ms = t.elapsed().as_secs_f64() * 1e3;
            let t = Instant::now();
            let (p0, p1) = (Plane::from_rgb(&img0), Plane::from_rgb(&img1));
            let input = PairInput {
                frame0: &p0,
                frame1: &p1,
                intrinsics: k,
                motion,
                mount,
                floor: mask.as_ref(),
            };
            let defaults = PairParams::default();
            let params = PairParams {
                prior_check: Some(PriorCheck::default()),
                farneback: FarnebackParams {
                    deadline: deadline.at,
                    ..defaults.farneback
                },
                ..defaults
            };
            let pair = depth_from_pair(&input, &params).map_err(|e| match e {
                PairError::Flow(FlowError::DeadlinePassed) => deadline.stopped(),
                e => ApiError::unprocessable("depth_failed", e.to_string()),
            })?;
            let depth_ms = t.elapsed().as_secs_f64() * 1e3;
            // The answer is encoded here, in the pool, like the work that made it.
            let resp = answer(&pair, want_png, [decode_ms, segment_ms, depth_ms], &models)?;
            Ok((resp, decode_ms, segment_ms, depth_ms))
        })
        .await??;
    let (resp, decode_ms, segment_ms, depth_ms) = result;
    metrics.record_stage("decode", decode_ms / 1e3);
    metrics.record_stage("depth_floor_mask", segment_ms / 1e3);
    metrics.record_stage("depth_flow", depth_ms / 1e3);
    Ok(resp)
}

/// The encoded answer: the depth PNG alone (`want_png`) or the JSON with both images in
/// base64; `ms` is the decode, floor-mask and depth time.
fn answer(
    pair: &PairResult,
    want_png: bool,
    ms: [f64; 3],
    models: &crate::models::LoadedModels,
) -> Result<Response, ApiError> {
    let depth_png = png(&pair.depth.to_millimetres())?;
    if want_png {
        return Ok(bytes_response("image/png", depth_png));
    }
    let d = &pair.depth;
    let confidence = image::GrayImage::from_fn(d.width() as u32, d.height() as u32, |x, y| {
        image::Luma([(d.confidence(x as usize, y as usize).clamp(0.0, 1.0) * 255.0).round() as u8])
    });
    let b64 = |bytes: Vec<u8>| base64::engine::general_purpose::STANDARD.encode(bytes);
    json_response(&json!({
        "width": d.width(),
        "height": d.height(),
        "valid_fraction": d.valid_fraction(),
        "depth_png_base64": b64(depth_png),
        "confidence_png_base64": b64(png(&confidence)?),
        "columns": pair.columns,
        "timings_ms": {"decode": ms[0], "floor_mask": ms[1], "depth": ms[2]},
        "model_version": models.info().version,
    }))
}

#[cfg(test)]
mod tests {
    use super::working_size;

    #[test]
    fn frames_above_the_pixel_bound_are_scaled_to_it_keeping_their_aspect() {
        assert_eq!(working_size(640, 480), (640, 480));
        assert_eq!(working_size(320, 240), (320, 240));
        assert_eq!(working_size(1280, 960), (640, 480));
        assert_eq!(working_size(4096, 3072), (640, 480));
        let (w, h) = working_size(1920, 1080);
        assert!(w as u64 * h as u64 <= super::MAX_DEPTH_PIXELS);
        assert!(
            (w as f64 / h as f64 - 1920.0 / 1080.0).abs() < 0.01,
            "{w}x{h}"
        );
        assert!(
            w as u64 * h as u64 > super::MAX_DEPTH_PIXELS * 99 / 100,
            "{w}x{h}"
        );
    }
}

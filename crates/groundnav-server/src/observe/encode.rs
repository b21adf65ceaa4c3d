//! The observer protocol's messages as JSON text (see [`super::socket`] for the protocol).
//! Encoding runs in the server's CPU pool ([`crate::pool::CpuPool::run_if_idle`]).

use super::{MaskSeen, Observation, SessionTap};
use base64::Engine;
use image::{GrayAlphaImage, LumaA};
use serde_json::{Value, json};

fn b64(bytes: &[u8]) -> String {
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

/// The media type of an image by its first bytes (JPEG or PNG, as frames are).
pub fn media_type(image: &[u8]) -> &'static str {
    if image.starts_with(b"\x89PNG") {
        "image/png"
    } else {
        "image/jpeg"
    }
}

/// The mask as a grey-and-alpha PNG: floor opaque white, the rest transparent, so that a page
/// can tint it in any colour by compositing.
fn mask_png(mask: &MaskSeen) -> Result<Vec<u8>, String> {
    let img = GrayAlphaImage::from_fn(mask.width, mask.height, |x, y| {
        let floor = mask
            .floor
            .get((y * mask.width + x) as usize)
            .copied()
            .unwrap_or(false);
        if floor {
            LumaA([255, 255])
        } else {
            LumaA([0, 0])
        }
    });
    crate::routes::encode::png(&img).map_err(|e| e.message)
}

/// The first message to an observer: the session's fixed description, its frames and uptime.
pub fn session_message(tap: &SessionTap) -> String {
    let mut v = serde_json::to_value(tap.info()).unwrap_or(Value::Null);
    if let Some(obj) = v.as_object_mut() {
        obj.insert("type".into(), "session".into());
        obj.insert("frames".into(), tap.frames().into());
        obj.insert("uptime_s".into(), tap.uptime_s().into());
    }
    v.to_string()
}

/// An `observation` message for `obs`; the map is included only when `with_map` (the
/// observer has not had this map version yet).
pub fn observation_message(obs: &Observation, with_map: bool) -> Result<String, String> {
    let mask = match &obs.mask {
        Some(m) => json!({
            "width": m.width,
            "height": m.height,
            "png_base64": b64(&mask_png(m)?),
            "boundary_rows": m.boundary_rows,
        }),
        None => Value::Null,
    };
    let mut v = json!({
        "type": "observation",
        "seq": obs.seq,
        "frames": obs.frames,
        "uptime_s": obs.uptime_s,
        "pose": obs.pose,
        "command": obs.command,
        "latency_ms": obs.latency,
        "frame": {"media_type": media_type(&obs.image), "data_base64": b64(&obs.image)},
        "mask": mask,
        "plan_m": obs.plan_m,
        "trail_m": obs.trail_m,
        "map_version": obs.map.as_ref().map(|(v, _)| *v),
    });
    if with_map && let (Some((_, map)), Some(o)) = (&obs.map, v.as_object_mut()) {
        o.insert(
            "map".into(),
            serde_json::to_value(map.as_ref()).map_err(|e| e.to_string())?,
        );
    }
    Ok(v.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::GenericImageView;

    /// The mask PNG decodes to the mask: floor opaque, the rest transparent.
    #[test]
    fn the_mask_png_is_the_mask_in_its_alpha() {
        let mask = MaskSeen {
            width: 3,
            height: 2,
            floor: vec![false, true, false, true, true, false],
            boundary_rows: vec![1, 0, 2],
        };
        let img = image::load_from_memory(&mask_png(&mask).unwrap()).unwrap();
        assert_eq!(img.dimensions(), (3, 2));
        let alpha: Vec<u8> = img.to_luma_alpha8().pixels().map(|p| p[1]).collect();
        assert_eq!(alpha, vec![0, 255, 0, 255, 255, 0]);
        assert_eq!(media_type(b"\x89PNG\r\n"), "image/png");
        assert_eq!(media_type(b"\xff\xd8\xff"), "image/jpeg");
    }
}

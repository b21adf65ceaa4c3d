//! What a recorder is given: the session once ([`SessionInfo`]), then one [`FrameRecord`] per
//! frame the server answered.

use groundnav_core::grid::OccupancyGrid;
use groundnav_protocol::{Command, FrameHeader, Hello, Pose};
use serde::{Deserialize, Serialize};

/// The session a recording holds: what a replay needs to open the same session again.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionInfo {
    /// The car's hello (camera, mission, vehicle).
    pub hello: Hello,
    /// Who recorded it: `sim drive`, `serve`, ...
    pub source: String,
    /// The server's session id, if it has one.
    #[serde(default)]
    pub session_id: Option<String>,
    /// The version of the segmentation models that answered (their content hash).
    #[serde(default)]
    pub models_version: Option<String>,
    /// How the server's session mapped, planned and steered, as text (the session settings'
    /// debug form), for a replay to check it runs with the same.
    #[serde(default)]
    pub session_settings: Option<String>,
    /// When the session started, nanoseconds since the Unix epoch.
    pub started_unix_ns: u64,
    /// Which file of a rotated recording this is (0: the first); set by the recorder.
    #[serde(default)]
    pub part: u32,
}

/// A floor mask: `width * height` flags, row-major from the top-left pixel, true = floor.
#[derive(Debug, Clone, Copy)]
pub struct MaskView<'a> {
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// The flags.
    pub floor: &'a [bool],
}

/// One answered frame: what the car sent, what the server saw and said. Fields that are
/// `None` are not written (their topics get no message for this frame).
#[derive(Debug, Clone, Copy)]
pub struct FrameRecord<'a> {
    /// The frame's header as the car sent it.
    pub header: FrameHeader,
    /// The frame's time, nanoseconds since the Unix epoch: every message of the frame is
    /// logged at it and stamped with it.
    pub stamp_ns: u64,
    /// The image bytes as sent (JPEG or PNG).
    pub image: &'a [u8],
    /// The floor mask the server found in the frame.
    pub mask: Option<MaskView<'a>>,
    /// The session's map after the frame.
    pub map: Option<&'a OccupancyGrid>,
    /// The plan followed after the frame, from the car on: points in metres, map frame.
    pub plan_m: Option<&'a [[f64; 2]]>,
    /// The server's command answering the frame (its map, if any, is not written: `map` is).
    pub command: Option<&'a Command>,
    /// The true pose of a simulated car (metres, radians, map frame).
    pub true_pose: Option<Pose>,
}

/// The image format of `bytes` as CompressedImage names it: `png` for a PNG signature,
/// `jpeg` otherwise.
pub fn image_format(bytes: &[u8]) -> &'static str {
    if bytes.starts_with(b"\x89PNG") {
        "png"
    } else {
        "jpeg"
    }
}

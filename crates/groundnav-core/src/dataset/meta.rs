//! `meta.json`: the camera and scene facts of one scene.

use crate::camera::{CameraMount, CameraPose, Intrinsics, Pose2};
use crate::grid::{Cell, GridError, OccupancyGrid};
use crate::lens::Distortion;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

/// The camera facts of `meta.json`'s `camera` object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraMeta {
    /// Height of the optical centre above the floor, metres.
    pub height_m: f64,
    /// Downward pitch of the optical axis, degrees (positive looks down).
    pub pitch_deg: f64,
    /// Position along the room's `x`, metres.
    #[serde(default)]
    pub x: f64,
    /// Position along the room's `y`, metres.
    #[serde(default)]
    pub y: f64,
    /// Heading in degrees: forward is `(cos yaw, sin yaw)`.
    #[serde(default)]
    pub yaw_deg: f64,
    /// The camera's position in `map.png` pixels, `[col, row]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub map_px: Option<[f64; 2]>,
    /// Keys this reader does not use, kept so that a rewrite loses nothing.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

/// The room's size, from `meta.json`'s `room` object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoomMeta {
    /// Extent along `x`, metres.
    pub width_x_m: f64,
    /// Extent along `y`, metres.
    pub depth_y_m: f64,
    /// Ceiling height, metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height_m: Option<f64>,
    /// Other keys, kept.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

/// How `map.png` lies in the room, from `meta.json`'s `map` object.
///
/// Pixel `(col, row)` of `map.png` is centred at `x = (col + 0.5) * res - margin`,
/// `y = depth_y + margin - (row + 0.5) * res` (room metres): the formula
/// `col = (x + margin)/res - 0.5, row = (D + margin - y)/res - 0.5` of `DATASET.md`'s `to_px`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapMeta {
    /// Size of one map pixel, metres.
    pub resolution_m: f64,
    /// Border around the room included in the map, metres.
    #[serde(default)]
    pub margin_m: f64,
    /// The formula from room coordinates to map pixels, as text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to_px: Option<String>,
    /// Other keys, kept.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

/// The facts of `meta.json` that groundnav reads; all other keys are kept in `extra`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneMeta {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal length along `u`, pixels.
    pub fx: f64,
    /// Focal length along `v`, pixels.
    pub fy: f64,
    /// Principal point `u`, pixels.
    pub cx: f64,
    /// Principal point `v`, pixels.
    pub cy: f64,
    /// Lens distortion, `{"model": .., "coefficients": [..]}` (see [`crate::lens`]); absent:
    /// none.
    #[serde(default, skip_serializing_if = "Distortion::is_none")]
    pub distortion: Distortion,
    /// Camera pose and mount.
    pub camera: CameraMeta,
    /// Length of the move from `frame0` to `frame1`, metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub baseline_m: Option<f64>,
    /// Direction of the move in the camera's own frame (`"right"`, `"left"`, `"up"`, `"down"`,
    /// `"forward"`, `"backward"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub direction: Option<String>,
    /// The room's size.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub room: Option<RoomMeta>,
    /// How `map.png` lies in the room.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub map: Option<MapMeta>,
    /// Other keys, kept.
    #[serde(flatten)]
    pub extra: Map<String, Value>,
}

impl SceneMeta {
    /// Parses `meta.json` text and checks that the camera is usable.
    pub fn from_json(text: &str) -> Result<Self, String> {
        let meta: SceneMeta = serde_json::from_str(text).map_err(|e| e.to_string())?;
        meta.intrinsics().validate()?;
        if !(meta.camera.height_m.is_finite() && meta.camera.height_m > 0.0) {
            return Err(format!(
                "camera.height_m must be positive, got {}",
                meta.camera.height_m
            ));
        }
        if !meta.camera.pitch_deg.is_finite() || meta.camera.pitch_deg.abs() >= 90.0 {
            return Err(format!(
                "camera.pitch_deg must be within (-90, 90), got {}",
                meta.camera.pitch_deg
            ));
        }
        if let Some(b) = meta.baseline_m
            && (!b.is_finite() || b <= 0.0)
        {
            return Err(format!("baseline_m must be positive, got {b}"));
        }
        if let Some(d) = &meta.direction
            && direction_vector(d).is_none()
        {
            return Err(format!(
                "direction {d:?} is not one of right, left, up, down, forward, backward"
            ));
        }
        Ok(meta)
    }

    /// The intrinsics, with the lens distortion.
    pub fn intrinsics(&self) -> Intrinsics {
        Intrinsics {
            width: self.width,
            height: self.height,
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            distortion: self.distortion,
        }
    }

    /// The camera's height and pitch.
    pub fn mount(&self) -> CameraMount {
        CameraMount {
            height_m: self.camera.height_m,
            pitch_rad: self.camera.pitch_deg.to_radians(),
        }
    }

    /// The camera's pose on the floor of the room.
    pub fn pose(&self) -> Pose2 {
        Pose2::new(
            self.camera.x,
            self.camera.y,
            self.camera.yaw_deg.to_radians(),
        )
    }

    /// The full camera pose of `frame0`.
    pub fn camera_pose(&self) -> CameraPose {
        CameraPose {
            pose: self.pose(),
            mount: self.mount(),
        }
    }

    /// The move from `frame0` to `frame1` in the camera frame of `frame0` (metres: right, down,
    /// forward), if the scene has one.
    pub fn translation_m(&self) -> Option<[f64; 3]> {
        let b = self.baseline_m?;
        let d = direction_vector(self.direction.as_deref().unwrap_or("right"))?;
        Some([d[0] * b, d[1] * b, d[2] * b])
    }

    /// Reads `map.png` as an occupancy grid placed in room coordinates, using `map` and
    /// `room.depth_y_m`.
    pub fn map_grid(&self, img: &image::GrayImage) -> Result<OccupancyGrid, GridError> {
        let (res, margin) = match &self.map {
            Some(m) => (m.resolution_m, m.margin_m),
            None => (0.02, 0.0),
        };
        let depth_y = self
            .room
            .as_ref()
            .map(|r| r.depth_y_m)
            .unwrap_or(img.height() as f64 * res - 2.0 * margin);
        let h = img.height() as f64;
        let origin = [0.5 * res - margin, depth_y + margin - (h - 0.5) * res];
        let mut g = OccupancyGrid::from_image(img, res, origin)?;
        // map.png is binary: anything not free is an obstacle.
        for row in 0..g.height() {
            for col in 0..g.width() {
                if g.get(col, row) == Some(Cell::Unknown) {
                    g.set(col, row, Cell::Occupied);
                }
            }
        }
        Ok(g)
    }
}

/// The unit vector of a named direction in the camera frame (right, down, forward).
pub fn direction_vector(name: &str) -> Option<[f64; 3]> {
    Some(match name {
        "right" => [1.0, 0.0, 0.0],
        "left" => [-1.0, 0.0, 0.0],
        "down" => [0.0, 1.0, 0.0],
        "up" => [0.0, -1.0, 0.0],
        "forward" => [0.0, 0.0, 1.0],
        "backward" => [0.0, 0.0, -1.0],
        _ => return None,
    })
}

//! The `/v1/stream` WebSocket protocol, shared by the server and the car client.
//!
//! A session is one WebSocket connection for one car:
//!
//! 1. The client sends a text message [`ClientMessage::Hello`]: its car id, its camera, its
//!    mission (an LTL formula over named rectangles of the floor, in metres, in the odometry
//!    frame) and the area to map.
//! 2. The server answers [`ServerMessage::Ready`], or [`ServerMessage::Error`] and closes.
//! 3. The client sends frames as binary messages ([`encode_frame`]): a small JSON
//!    [`FrameHeader`] (sequence number, odometry pose, and the camera's pan when it sits on a
//!    pan servo) followed by a JPEG or PNG image.
//! 4. The server answers each frame it processes with a [`ServerMessage::Command`] tagged with
//!    that frame's `seq`. When frames arrive faster than it can process them it keeps only the
//!    newest and drops the rest (counted in [`Command::frames_dropped`]), so a command is never
//!    older than one processing time plus one frame.
//!
//! The protocol's additions since version 1 are optional fields with serde defaults, so a
//! client or server without them still interoperates: a car whose hello declares
//! [`CameraSpec::max_pan_rad`] gets [`Command::camera_pan_rad`] in every command and reports
//! [`FrameHeader::camera_pan_rad`] in every frame; one that does not declares a fixed camera.
//! A calibrated camera may give its [`CameraSpec::distortion`]; without it the frames are taken
//! for a pinhole camera's.
//!
//! Units: metres, radians, metres per second, milliseconds. Poses are `(x, y, yaw)` in a
//! right-handed floor frame, yaw measured from +x towards +y.
//!
//! This crate depends only on serde so the car client stays small.
#![warn(missing_docs)]

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Version of this protocol; a server refuses a `hello` of another version.
pub const PROTOCOL_VERSION: u32 = 1;

/// First four bytes of every binary frame message.
pub const FRAME_MAGIC: [u8; 4] = *b"GNF1";

/// Largest frame header, bytes (the JSON part of a binary frame message).
pub const MAX_HEADER_BYTES: usize = 16 * 1024;

/// A pose on the floor: position in metres, heading in radians.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position along x, metres.
    pub x_m: f64,
    /// Position along y, metres.
    pub y_m: f64,
    /// Heading, radians from +x towards +y.
    pub yaw_rad: f64,
}

impl Pose {
    /// `self ⊕ b`: pose `b`, given in this pose's frame, in this pose's parent frame.
    pub fn compose(&self, b: &Pose) -> Pose {
        let (s, c) = self.yaw_rad.sin_cos();
        Pose {
            x_m: self.x_m + c * b.x_m - s * b.y_m,
            y_m: self.y_m + s * b.x_m + c * b.y_m,
            yaw_rad: wrap_angle(self.yaw_rad + b.yaw_rad),
        }
    }

    /// `self⁻¹ ⊕ b`: pose `b` in this pose's frame.
    pub fn relative(&self, b: &Pose) -> Pose {
        let (s, c) = self.yaw_rad.sin_cos();
        let (dx, dy) = (b.x_m - self.x_m, b.y_m - self.y_m);
        Pose {
            x_m: c * dx + s * dy,
            y_m: -s * dx + c * dy,
            yaw_rad: wrap_angle(b.yaw_rad - self.yaw_rad),
        }
    }
}

/// An angle in `(-π, π]`, radians.
pub fn wrap_angle(a: f64) -> f64 {
    let t = a.rem_euclid(std::f64::consts::TAU);
    if t > std::f64::consts::PI {
        t - std::f64::consts::TAU
    } else {
        t
    }
}

/// The car's camera: pinhole intrinsics in pixels of the frames it sends, and how it is mounted.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraSpec {
    /// Frame width, pixels.
    pub width: u32,
    /// Frame height, pixels.
    pub height: u32,
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// Height of the optical centre above the floor, metres.
    pub height_m: f64,
    /// Downward pitch of the optical axis, radians (0 = horizontal).
    pub pitch_rad: f64,
    /// How far a pan servo can turn the camera either way, radians (0..=1.5). Absent (or 0):
    /// the camera looks straight ahead, and the server sends no `camera_pan_rad`. When set,
    /// every command says where to point the camera ([`Command::camera_pan_rad`]) and every
    /// frame should say where it pointed ([`FrameHeader::camera_pan_rad`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_pan_rad: Option<f64>,
    /// The lens distortion of the frames, from a calibration. Absent: none — the server takes
    /// the frames for a pinhole camera's (see [`LensDistortion`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distortion: Option<LensDistortion>,
}

/// Which lens model a [`LensDistortion`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LensModel {
    /// Radial–tangential (OpenCV's default model, ROS's `plumb_bob`): `k1 k2 p1 p2 k3`.
    RadialTangential,
    /// Fisheye / equidistant (OpenCV's `fisheye`, Kannala–Brandt): `k1 k2 k3 k4`.
    Fisheye,
}

/// Lens distortion in OpenCV's conventions, on normalised image coordinates, e.g.
/// `{"model": "fisheye", "k1": -0.02, "k2": 0.004, "k3": 0, "k4": 0}`. Coefficients left out
/// are 0; `p1`, `p2` belong to the radial–tangential model only and `k4` to the fisheye
/// model only (the server refuses them on the other).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LensDistortion {
    /// The model.
    pub model: LensModel,
    /// First radial coefficient (`r²`, or `θ²` for the fisheye).
    #[serde(default)]
    pub k1: f64,
    /// Second radial coefficient.
    #[serde(default)]
    pub k2: f64,
    /// First tangential coefficient (radial–tangential only).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub p1: f64,
    /// Second tangential coefficient (radial–tangential only).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub p2: f64,
    /// Third radial coefficient.
    #[serde(default)]
    pub k3: f64,
    /// Fourth radial coefficient (fisheye only).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub k4: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl LensDistortion {
    /// The radial–tangential model with `k1 k2 p1 p2 k3`.
    pub fn radial_tangential(k1: f64, k2: f64, p1: f64, p2: f64, k3: f64) -> Self {
        Self {
            model: LensModel::RadialTangential,
            k1,
            k2,
            p1,
            p2,
            k3,
            k4: 0.0,
        }
    }

    /// The fisheye model with `k1 k2 k3 k4`.
    pub fn fisheye(k1: f64, k2: f64, k3: f64, k4: f64) -> Self {
        Self {
            model: LensModel::Fisheye,
            k1,
            k2,
            p1: 0.0,
            p2: 0.0,
            k3,
            k4,
        }
    }
}

/// An axis-aligned rectangle of the floor, metres, in the odometry frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rect {
    /// Smallest x, metres.
    pub min_x_m: f64,
    /// Smallest y, metres.
    pub min_y_m: f64,
    /// Largest x, metres.
    pub max_x_m: f64,
    /// Largest y, metres.
    pub max_y_m: f64,
}

/// What the car must do, and where it may map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MissionSpec {
    /// LTL formula over the region names, e.g. `[]<>s && <>g1 && <>g2 && <>g3 && []!obs`.
    /// The proposition `obs` is true on cells the map knows to be occupied.
    pub formula: String,
    /// Named regions (propositions) of the formula.
    pub regions: BTreeMap<String, Rect>,
    /// The area the server maps and plans over.
    pub area: Rect,
    /// Map cell size, metres (default 0.05).
    #[serde(default)]
    pub cell_m: Option<f64>,
}

/// Limits of the car the server plans for.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VehicleSpec {
    /// Distance between the axles, metres.
    pub wheelbase_m: f64,
    /// Largest steering angle either way, radians.
    pub max_steer_rad: f64,
    /// Cruise speed, metres per second.
    pub speed_m_s: f64,
    /// Radius of a circle that contains the car, metres (obstacles are inflated by it).
    pub radius_m: f64,
}

/// The first message of a session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hello {
    /// [`PROTOCOL_VERSION`] of the client.
    pub protocol: u32,
    /// The car's id (also the key of sticky routing in a cluster).
    pub car_id: String,
    /// The camera.
    pub camera: CameraSpec,
    /// The mission.
    pub mission: MissionSpec,
    /// The car's kinematic limits (server defaults when absent).
    #[serde(default)]
    pub vehicle: Option<VehicleSpec>,
}

/// Text messages from the client.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ClientMessage {
    /// Opens the session.
    Hello(Box<Hello>),
    /// Ends the session politely.
    Bye,
}

/// The JSON header of a binary frame message.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FrameHeader {
    /// Sequence number, strictly increasing within a session.
    pub seq: u64,
    /// The car's pose by odometry when the frame was taken.
    pub pose: Pose,
    /// Client clock when the frame was taken, milliseconds (echoed back, never interpreted).
    #[serde(default)]
    pub captured_ms: Option<u64>,
    /// Where the camera pointed when the frame was taken: its pan from the car's heading,
    /// radians, positive to the left (towards +yaw), within the hello's
    /// [`CameraSpec::max_pan_rad`]. Absent: straight ahead.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_pan_rad: Option<f64>,
    /// Where `pose` came from ([`PoseSource`]). Absent: as before this field, the server
    /// takes `pose` as the car's odometry and trusts it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose_source: Option<PoseSource>,
}

/// Where a frame's pose came from, sent as one snake_case word.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PoseSource {
    /// The true pose (a simulator, a motion-capture rig): the server uses it as it is.
    Truth,
    /// Wheel encoders' distance (the heading from the steering, or from a gyro when the
    /// sender does not say `encoders_gyro`, as the simulator): the server uses it as it is.
    Encoders,
    /// Dead-reckoned from the commands the car applied (no sensor of its motion): the
    /// server fuses it with its visual odometry.
    Commands,
    /// No odometry: `pose` is only where the car started; the server's visual odometry
    /// alone tracks the motion.
    None,
    /// Wheel encoders' distance and a gyro's heading: the server uses it as it is. (An
    /// older server reads it as `unknown`: fused like `commands`.)
    EncodersGyro,
    /// The commanded distance (no encoders) and a gyro's heading: the server fuses it with
    /// its visual odometry like `commands`.
    CommandsGyro,
    /// A source this version does not know (from a newer client): treated as `commands`.
    #[serde(other)]
    Unknown,
}

impl PoseSource {
    /// The word sent on the wire.
    pub fn as_str(self) -> &'static str {
        match self {
            PoseSource::Truth => "truth",
            PoseSource::Encoders => "encoders",
            PoseSource::Commands => "commands",
            PoseSource::None => "none",
            PoseSource::EncodersGyro => "encoders_gyro",
            PoseSource::CommandsGyro => "commands_gyro",
            PoseSource::Unknown => "unknown",
        }
    }
}

impl std::fmt::Display for PoseSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Why the server answered a frame as it did, sent as one snake_case word
/// (`"tracking"`, `"no_path"`, ...).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reason {
    /// Following the current plan.
    Tracking,
    /// A new plan was made for this frame (none yet, a goal reached, or the map changed).
    Replanned,
    /// Backing off an obstacle that no forward motion clears (negative speed).
    Reversing,
    /// Pinned in and no reversing motion keeps clear: creeping off forwards at half speed,
    /// along the motion that ends farthest from every obstacle.
    Escaping,
    /// The mission is accomplished where the car stands: stop.
    Done,
    /// No path through the map satisfies the mission: stop.
    NoPath,
    /// Pinned in and no motion gets away: stop.
    Blocked,
    /// The car is outside the area it maps: stop.
    OutsideArea,
    /// The server is shedding load: stop.
    Overloaded,
    /// The server failed on this frame: stop.
    Internal,
    /// A reason this version does not know (from a newer server); the command's `stop` still
    /// says whether to drive.
    #[serde(other)]
    Unknown,
}

impl Reason {
    /// The word sent on the wire.
    pub fn as_str(self) -> &'static str {
        match self {
            Reason::Tracking => "tracking",
            Reason::Replanned => "replanned",
            Reason::Reversing => "reversing",
            Reason::Escaping => "escaping",
            Reason::Done => "done",
            Reason::NoPath => "no_path",
            Reason::Blocked => "blocked",
            Reason::OutsideArea => "outside_area",
            Reason::Overloaded => "overloaded",
            Reason::Internal => "internal",
            Reason::Unknown => "unknown",
        }
    }
}

impl std::fmt::Display for Reason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// What the car should do now.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Command {
    /// The frame this answers.
    pub seq: u64,
    /// Steering angle, radians (positive turns towards +yaw, i.e. left).
    pub steering_rad: f64,
    /// Speed, metres per second: negative reverses (the server backs off an obstacle it
    /// cannot drive away from forwards); 0 when `stop`.
    pub speed_m_s: f64,
    /// Stop now (mission done, no path, or an obstacle ahead).
    pub stop: bool,
    /// Why, in a word (see [`Reason`]).
    pub reason: Reason,
    /// Regions of the mission reached so far, in order.
    pub goals_reached: Vec<String>,
    /// The region the car is heading for.
    #[serde(default)]
    pub next_goal: Option<String>,
    /// Increments each time the server replans.
    pub plan_version: u64,
    /// Frames dropped as stale in this session so far.
    pub frames_dropped: u64,
    /// Server time from the frame's arrival to this command, milliseconds.
    pub server_ms: f64,
    /// The frame header's `captured_ms`, echoed.
    #[serde(default)]
    pub captured_ms: Option<u64>,
    /// Where to point the camera for the next frames: pan from the car's heading, radians,
    /// positive to the left, within the hello's [`CameraSpec::max_pan_rad`]. Sent only when
    /// the hello declared a pan servo.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_pan_rad: Option<f64>,
    /// The session's map as the server has fused it so far (added for `groundnav sim drive`,
    /// which compares it with the simulator's true map). Optional and additive: a server
    /// attaches it to the first command, then only when the map changed since the last one it
    /// sent: at most one command in [`MAP_SNAPSHOT_EVERY`] while the car drives, and at most
    /// one in 3 while it stops; a client keeps the last map it got. Clients that do not need
    /// it ignore it.
    ///
    /// Note to the `/v1/stream` handler: build it with [`MapSnapshot`]'s fields equal to
    /// `groundnav_core::grid::OccupancyGrid::to_json` (same names, same row order).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub map: Option<MapSnapshot>,
    /// The session's own estimate of the car's pose at this frame (odometry frame, metres,
    /// radians), the pose it mapped and planned on. Sent when the frame's
    /// [`FrameHeader::pose_source`] was `commands` or `none` (the server then fuses its
    /// visual odometry with the car's pose); absent otherwise (the car's pose was used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose_estimate: Option<Pose>,
    /// How much the session trusts this frame's motion estimate, in `[0, 1]`: the visual
    /// odometry's share of the step's weight when it was used (1 when nothing else was
    /// known), 0 when the motion came from the car's pose or the session's command alone.
    /// Sent with [`Command::pose_estimate`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose_quality: Option<f64>,
}

/// How often (in frames answered) a server attaches its map to a [`Command`].
pub const MAP_SNAPSHOT_EVERY: u64 = 10;

/// A server's occupancy map, in the JSON form of an occupancy grid: `rows[0]` is the northern
/// edge (largest y), characters `.` free, `#` occupied, `?` unknown; cell `(col, row)` is
/// centred at `x = origin_m[0] + col * resolution_m`,
/// `y = origin_m[1] + (height - 1 - row) * resolution_m` (metres, odometry frame).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapSnapshot {
    /// Cells across, west to east.
    pub width: usize,
    /// Cells down, north to south.
    pub height: usize,
    /// Side of a cell, metres.
    pub resolution_m: f64,
    /// Centre of the south-west cell, metres.
    pub origin_m: [f64; 2],
    /// One string of `width` characters per row, north first.
    pub rows: Vec<String>,
}

/// Messages from the server (always text).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ServerMessage {
    /// The session is open.
    Ready {
        /// Server-chosen session id.
        session: String,
        /// The server's [`PROTOCOL_VERSION`].
        protocol: u32,
        /// Version of the segmentation models in use.
        models_version: String,
    },
    /// The answer to one frame.
    Command(Command),
    /// Something went wrong; `seq` names the frame when one is to blame. A session error
    /// (bad hello) is followed by the server closing the connection.
    Error {
        /// Machine-readable code, as in the HTTP API.
        code: String,
        /// What went wrong, for people.
        message: String,
        /// The frame concerned, if any.
        #[serde(default)]
        seq: Option<u64>,
    },
}

/// Why a binary frame message could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// Shorter than magic plus length.
    #[error("frame message too short ({0} bytes)")]
    TooShort(usize),
    /// Wrong first four bytes.
    #[error("frame message does not start with \"GNF1\"")]
    BadMagic,
    /// The header length is larger than [`MAX_HEADER_BYTES`] or the message.
    #[error("frame header length {0} is out of range")]
    HeaderLength(usize),
    /// The header is not the JSON of a [`FrameHeader`].
    #[error("frame header: {0}")]
    Header(String),
    /// No image bytes after the header.
    #[error("frame message carries no image")]
    NoImage,
}

/// Encodes a binary frame message: `"GNF1"`, the header's length (u32, little-endian), the
/// header as JSON, then the image file's bytes (JPEG or PNG).
pub fn encode_frame(header: &FrameHeader, image: &[u8]) -> Vec<u8> {
    // A FrameHeader always serialises (plain numbers), so this cannot fail.
    let json = serde_json::to_vec(header).unwrap_or_default();
    let mut out = Vec::with_capacity(8 + json.len() + image.len());
    out.extend_from_slice(&FRAME_MAGIC);
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(&json);
    out.extend_from_slice(image);
    out
}

/// Decodes a binary frame message into its header and image bytes.
pub fn decode_frame(message: &[u8]) -> Result<(FrameHeader, &[u8]), FrameError> {
    if message.len() < 8 {
        return Err(FrameError::TooShort(message.len()));
    }
    if message[..4] != FRAME_MAGIC {
        return Err(FrameError::BadMagic);
    }
    let len = u32::from_le_bytes([message[4], message[5], message[6], message[7]]) as usize;
    if len > MAX_HEADER_BYTES || 8 + len > message.len() {
        return Err(FrameError::HeaderLength(len));
    }
    let header: FrameHeader = serde_json::from_slice(&message[8..8 + len])
        .map_err(|e| FrameError::Header(e.to_string()))?;
    let image = &message[8 + len..];
    if image.is_empty() {
        return Err(FrameError::NoImage);
    }
    Ok((header, image))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header() -> FrameHeader {
        FrameHeader {
            seq: 42,
            pose: Pose {
                x_m: 1.5,
                y_m: -0.25,
                yaw_rad: 0.75,
            },
            captured_ms: Some(1234),
            camera_pan_rad: Some(-0.5),
            pose_source: Some(PoseSource::Commands),
        }
    }

    /// A header without `pose_source` (an older car) still reads, as `None`; one with it
    /// names it in a word; an older server's view of the JSON (unknown fields are ignored by
    /// serde) loses nothing else; a newer client's unknown source still parses.
    #[test]
    fn pose_source_is_optional_and_additive() {
        let old = r#"{"seq":3,"pose":{"x_m":1,"y_m":2,"yaw_rad":0.5},"captured_ms":7}"#;
        let h: FrameHeader = serde_json::from_str(old).unwrap();
        assert_eq!(h.pose_source, None);
        assert_eq!(h.pose.y_m, 2.0);
        let json = serde_json::to_value(header()).unwrap();
        assert_eq!(json["pose_source"], "commands");
        let without = FrameHeader {
            pose_source: None,
            ..header()
        };
        let json = serde_json::to_string(&without).unwrap();
        assert!(!json.contains("pose_source"), "{json}");
        for (s, word) in [
            (PoseSource::Truth, "truth"),
            (PoseSource::Encoders, "encoders"),
            (PoseSource::Commands, "commands"),
            (PoseSource::None, "none"),
            (PoseSource::EncodersGyro, "encoders_gyro"),
            (PoseSource::CommandsGyro, "commands_gyro"),
        ] {
            let back: PoseSource = serde_json::from_value(word.into()).unwrap();
            assert_eq!(back, s);
            assert_eq!(serde_json::to_value(s).unwrap(), word);
            assert_eq!(s.to_string(), word);
        }
        let newer: PoseSource = serde_json::from_str(r#""lidar""#).unwrap();
        assert_eq!(newer, PoseSource::Unknown);
        // A command without the estimate (an older server) reads; one with it round-trips.
        let c = r#"{"seq":1,"steering_rad":0,"speed_m_s":0,"stop":true,"reason":"done",
            "goals_reached":[],"plan_version":0,"frames_dropped":0,"server_ms":1}"#;
        let c: Command = serde_json::from_str(c).unwrap();
        assert_eq!((c.pose_estimate, c.pose_quality), (None, None));
        let with = Command {
            pose_estimate: Some(header().pose),
            pose_quality: Some(0.75),
            ..c
        };
        let back: Command = serde_json::from_str(&serde_json::to_string(&with).unwrap()).unwrap();
        assert_eq!(back, with);
    }

    #[test]
    fn a_frame_round_trips() {
        let bytes = encode_frame(&header(), b"\x89PNGdata");
        assert_eq!(&bytes[..4], b"GNF1");
        let (h, img) = decode_frame(&bytes).unwrap();
        assert_eq!(h, header());
        assert_eq!(img, b"\x89PNGdata");
    }

    #[test]
    fn broken_frames_are_named() {
        let good = encode_frame(&header(), b"img");
        assert_eq!(decode_frame(&good[..5]), Err(FrameError::TooShort(5)));
        let mut bad = good.clone();
        bad[0] = b'X';
        assert_eq!(decode_frame(&bad), Err(FrameError::BadMagic));
        let mut long = good.clone();
        long[4..8].copy_from_slice(&(u32::MAX).to_le_bytes());
        assert!(matches!(
            decode_frame(&long),
            Err(FrameError::HeaderLength(_))
        ));
        let no_image = encode_frame(&header(), b"");
        assert_eq!(decode_frame(&no_image), Err(FrameError::NoImage));
        let mut garbage = good.clone();
        garbage[8] = b'!';
        assert!(matches!(decode_frame(&garbage), Err(FrameError::Header(_))));
    }

    #[test]
    fn messages_have_the_documented_json_shape() {
        let bye: ClientMessage = serde_json::from_str(r#"{"type":"bye"}"#).unwrap();
        assert_eq!(bye, ClientMessage::Bye);
        let err = ServerMessage::Error {
            code: "bad_hello".into(),
            message: "m".into(),
            seq: None,
        };
        let v = serde_json::to_value(&err).unwrap();
        assert_eq!(v["type"], "error");
        assert_eq!(v["code"], "bad_hello");
        let hello = r#"{"type":"hello","protocol":1,"car_id":"car-7",
            "camera":{"width":640,"height":480,"fx":532.0,"fy":532.0,"cx":320.0,"cy":240.0,
                      "height_m":0.1,"pitch_rad":0.1},
            "mission":{"formula":"<>g1","regions":{"g1":{"min_x_m":1,"min_y_m":1,"max_x_m":1.5,"max_y_m":1.5}},
                       "area":{"min_x_m":0,"min_y_m":0,"max_x_m":4,"max_y_m":3}}}"#;
        match serde_json::from_str::<ClientMessage>(hello).unwrap() {
            ClientMessage::Hello(h) => {
                assert_eq!(h.car_id, "car-7");
                assert_eq!(h.mission.regions["g1"].max_x_m, 1.5);
                assert_eq!(h.mission.cell_m, None);
                assert!(h.vehicle.is_none());
            }
            other => panic!("expected hello, got {other:?}"),
        }
    }

    #[test]
    fn an_old_hello_parses_and_a_new_one_carries_the_lens() {
        // A hello from before distortion existed: no `distortion` field, parsed as none.
        let camera = r#"{"width":224,"height":224,"fx":112.0,"fy":112.0,"cx":111.5,"cy":111.5,
                         "height_m":0.1,"pitch_rad":0.2}"#;
        let old: CameraSpec = serde_json::from_str(camera).unwrap();
        assert_eq!(old.distortion, None);
        assert!(!serde_json::to_string(&old).unwrap().contains("distortion"));
        let with = camera.replace(
            r#""pitch_rad":0.2"#,
            r#""pitch_rad":0.2,"distortion":{"model":"fisheye","k1":-0.02,"k2":0.004}"#,
        );
        let new: CameraSpec = serde_json::from_str(&with).unwrap();
        assert_eq!(
            new.distortion,
            Some(LensDistortion::fisheye(-0.02, 0.004, 0.0, 0.0))
        );
        let v = serde_json::to_value(new).unwrap();
        assert_eq!(v["distortion"]["model"], "fisheye");
        assert!(v["distortion"].get("p1").is_none());
        let rt = LensDistortion::radial_tangential(0.1, 0.0, 0.01, 0.0, 0.0);
        let v = serde_json::to_value(rt).unwrap();
        assert_eq!(v["model"], "radial_tangential");
        assert_eq!(v["p1"], 0.01);
        assert!(serde_json::from_str::<LensDistortion>(r#"{"model":"mystery"}"#).is_err());
    }

    #[test]
    fn reasons_are_snake_case_words_and_unknown_ones_still_parse() {
        let all = [
            (Reason::Tracking, "tracking"),
            (Reason::Replanned, "replanned"),
            (Reason::Reversing, "reversing"),
            (Reason::Escaping, "escaping"),
            (Reason::Done, "done"),
            (Reason::NoPath, "no_path"),
            (Reason::Blocked, "blocked"),
            (Reason::OutsideArea, "outside_area"),
            (Reason::Overloaded, "overloaded"),
            (Reason::Internal, "internal"),
        ];
        for (reason, word) in all {
            assert_eq!(serde_json::to_value(reason).unwrap(), word);
            assert_eq!(reason.to_string(), word);
            let back: Reason = serde_json::from_value(word.into()).unwrap();
            assert_eq!(back, reason);
        }
        // A newer server's reason does not break an older car.
        let newer: Reason = serde_json::from_str(r#""parking""#).unwrap();
        assert_eq!(newer, Reason::Unknown);
    }
}

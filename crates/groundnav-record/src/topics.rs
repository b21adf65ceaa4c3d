//! The topics of a recording, their schemas, and the coordinate frames they are in.
//!
//! Frames follow ROS's conventions: REP 103 axes (x forward, y left, z up; angles
//! counter-clockwise from +x, so a pose's yaw is the protocol's `yaw_rad`) and the REP 105 tree
//! `map → odom → base_link → camera → camera_optical`. The server maps in the car's
//! odometry frame, so `map → odom` is the identity; `camera` is the camera body (x along the
//! optical axis, turned by the pan servo and pitched down), `camera_optical` the optical frame
//! (z forward, x right, y down) the images are in.

/// The session: the car's hello and how the session was run (JSON, once at the start of
/// every file).
pub const SESSION: &str = "/session";
/// What the car sent with a frame: the frame header (`seq`, odometry pose, `captured_ms`,
/// camera pan) (JSON).
pub const CAR_FRAME: &str = "/car/frame";
/// The camera frame as the car sent it (`foxglove.CompressedImage`, JPEG or PNG).
pub const CAMERA_IMAGE: &str = "/camera/image";
/// The camera's intrinsics at the frame's size (`foxglove.CameraCalibration`).
pub const CAMERA_CALIBRATION: &str = "/camera/calibration";
/// The floor mask of the frame, 255 floor, 0 not (`foxglove.CompressedImage`, PNG).
pub const FLOOR_MASK: &str = "/floor/mask";
/// The session's occupancy map after the frame (`foxglove.Grid`, one INT8 field `occupancy`:
/// -1 unknown, 0 free, 100 occupied, row 0 at the south edge, as `nav_msgs/OccupancyGrid`).
pub const MAP: &str = "/map";
/// The car's pose by odometry (`foxglove.PoseInFrame`, frame `odom`).
pub const POSE: &str = "/pose";
/// The transforms `map → odom → base_link → camera → camera_optical`
/// (`foxglove.FrameTransforms`).
pub const TF: &str = "/tf";
/// The path driven so far by odometry (`foxglove.PosesInFrame`, frame `odom`; thinned to at
/// most [`crate::writer::PATH_MAX_POSES`] poses).
pub const PATH: &str = "/path";
/// The plan being followed, from the car onwards (`foxglove.PosesInFrame`, frame `map`).
pub const PLAN: &str = "/plan";
/// The server's command answering the frame (JSON, the protocol's `Command` without its map).
pub const COMMAND: &str = "/command";
/// The simulated car's true pose (`foxglove.PoseInFrame`, frame `map`; simulated drives only).
pub const TRUE_POSE: &str = "/sim/true_pose";

/// The map frame (the server's map: the odometry frame of the car).
pub const FRAME_MAP: &str = "map";
/// The odometry frame.
pub const FRAME_ODOM: &str = "odom";
/// The car's body frame, on the floor under the car's reference point.
pub const FRAME_BASE: &str = "base_link";
/// The camera body: at the camera's height, x along the optical axis.
pub const FRAME_CAMERA: &str = "camera";
/// The camera's optical frame (z forward, x right, y down).
pub const FRAME_OPTICAL: &str = "camera_optical";

/// Every topic with its schema name and message encoding: the session first (once a file),
/// then the frame's topics in the order a frame writes them, the simulator's last.
pub const TOPICS: [(&str, &str, &str); 12] = [
    (SESSION, "groundnav.Session", "json"),
    (CAR_FRAME, "groundnav.FrameHeader", "json"),
    (CAMERA_IMAGE, "foxglove.CompressedImage", "protobuf"),
    (CAMERA_CALIBRATION, "foxglove.CameraCalibration", "protobuf"),
    (FLOOR_MASK, "foxglove.CompressedImage", "protobuf"),
    (MAP, "foxglove.Grid", "protobuf"),
    (POSE, "foxglove.PoseInFrame", "protobuf"),
    (TF, "foxglove.FrameTransforms", "protobuf"),
    (PATH, "foxglove.PosesInFrame", "protobuf"),
    (PLAN, "foxglove.PosesInFrame", "protobuf"),
    (COMMAND, "groundnav.Command", "json"),
    (TRUE_POSE, "foxglove.PoseInFrame", "protobuf"),
];

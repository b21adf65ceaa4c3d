//! The JSON Schemas (draft 2020-12) of the recording's JSON topics: the session, the frame
//! header and the command, as `groundnav-protocol` serialises them.

/// `groundnav.Session`: [`crate::SessionInfo`].
pub const SESSION: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "groundnav.Session",
  "description": "A recorded session: the car's hello and how the server ran the session",
  "type": "object",
  "required": ["hello", "source", "started_unix_ns"],
  "properties": {
    "hello": {"type": "object", "description": "the /v1/stream hello (protocol, car_id, camera, mission, vehicle)"},
    "source": {"type": "string", "description": "who recorded it: sim drive, serve"},
    "session_id": {"type": ["string", "null"]},
    "models_version": {"type": ["string", "null"], "description": "content hash of the segmentation models"},
    "session_settings": {"type": ["string", "null"], "description": "the server's session settings, as text"},
    "started_unix_ns": {"type": "integer", "minimum": 0},
    "part": {"type": "integer", "minimum": 0, "description": "file number of a rotated recording"}
  }
}"#;

/// `groundnav.FrameHeader`: the protocol's `FrameHeader`.
pub const FRAME_HEADER: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "groundnav.FrameHeader",
  "description": "What the car sent with a frame",
  "type": "object",
  "required": ["seq", "pose"],
  "properties": {
    "seq": {"type": "integer", "minimum": 0},
    "pose": {
      "type": "object",
      "description": "odometry pose: metres and radians, yaw from +x towards +y",
      "required": ["x_m", "y_m", "yaw_rad"],
      "properties": {"x_m": {"type": "number"}, "y_m": {"type": "number"}, "yaw_rad": {"type": "number"}}
    },
    "captured_ms": {"type": ["integer", "null"], "description": "car clock, milliseconds"},
    "camera_pan_rad": {"type": "number", "description": "camera pan from the heading, radians, positive left"}
  }
}"#;

/// `groundnav.Command`: the protocol's `Command` (its `map` is on `/map`).
pub const COMMAND: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "groundnav.Command",
  "description": "The server's answer to one frame",
  "type": "object",
  "required": ["seq", "steering_rad", "speed_m_s", "stop", "reason", "goals_reached", "plan_version", "frames_dropped", "server_ms"],
  "properties": {
    "seq": {"type": "integer", "minimum": 0},
    "steering_rad": {"type": "number", "description": "radians, positive turns left"},
    "speed_m_s": {"type": "number", "description": "metres per second, negative reverses"},
    "stop": {"type": "boolean"},
    "reason": {"type": "string", "description": "tracking, replanned, reversing, escaping, done, no_path, blocked, outside_area, overloaded, internal"},
    "goals_reached": {"type": "array", "items": {"type": "string"}},
    "next_goal": {"type": ["string", "null"]},
    "plan_version": {"type": "integer", "minimum": 0},
    "frames_dropped": {"type": "integer", "minimum": 0},
    "server_ms": {"type": "number", "description": "arrival to command, milliseconds"},
    "captured_ms": {"type": ["integer", "null"]},
    "camera_pan_rad": {"type": "number"}
  }
}"#;

#[cfg(test)]
mod tests {
    #[test]
    fn every_schema_is_json_with_its_title() {
        for (text, title) in [
            (super::SESSION, "groundnav.Session"),
            (super::FRAME_HEADER, "groundnav.FrameHeader"),
            (super::COMMAND, "groundnav.Command"),
        ] {
            let v: serde_json::Value = serde_json::from_str(text).unwrap();
            assert_eq!(v["title"], title);
        }
    }
}

//! A frame's messages, encoded once: the topics, schemas and bytes that the [`Recorder`]
//! writes to MCAP and that the server publishes live over the Foxglove WebSocket protocol.
//!
//! [`FrameEncoder::encode`] gives one [`Message`] per topic of a frame, in the order of
//! [`topics::TOPICS`]; it keeps the driven path between frames (the `/path` topic).
//!
//! [`Recorder`]: crate::Recorder

use crate::encode;
use crate::frame::{FrameRecord, SessionInfo, image_format};
use crate::json_schema;
use crate::topics;
use crate::writer::RecordError;
use foxglove::{Encode, Schema};
use groundnav_protocol::{Command, Pose};

/// Most poses the `/path` topic carries; past it every other pose is dropped (the whole
/// path stays, at half the density).
pub const PATH_MAX_POSES: usize = 400;
/// A pose joins the path when the car moved at least this far from the last one, metres.
pub const PATH_STEP_M: f64 = 0.02;

/// One encoded message.
#[derive(Debug, Clone)]
pub struct Message {
    /// The topic (one of [`topics::TOPICS`]).
    pub topic: &'static str,
    /// Its schema (name, encoding `protobuf` or `jsonschema`, and the schema's bytes).
    pub schema: Schema,
    /// The message encoding: `protobuf` or `json`.
    pub encoding: &'static str,
    /// The encoded message.
    pub data: Vec<u8>,
}

fn json_message(topic: &'static str, data: Vec<u8>) -> Message {
    let (name, schema) = match topic {
        topics::SESSION => ("groundnav.Session", json_schema::SESSION),
        topics::CAR_FRAME => ("groundnav.FrameHeader", json_schema::FRAME_HEADER),
        _ => ("groundnav.Command", json_schema::COMMAND),
    };
    Message {
        topic,
        schema: Schema::new(name, "jsonschema", schema.as_bytes()),
        encoding: "json",
        data,
    }
}

fn json_bytes<T: serde::Serialize>(topic: &'static str, v: &T) -> Result<Vec<u8>, RecordError> {
    serde_json::to_vec(v).map_err(|e| RecordError::Encode {
        topic,
        message: e.to_string(),
    })
}

fn proto_message<T: Encode>(topic: &'static str, msg: &T) -> Result<Message, RecordError> {
    let encode_err = |message: String| RecordError::Encode { topic, message };
    let schema = T::get_schema().ok_or_else(|| encode_err("no schema".into()))?;
    let mut data = Vec::with_capacity(msg.encoded_len().unwrap_or(256));
    msg.encode(&mut data)
        .map_err(|e| encode_err(e.to_string()))?;
    Ok(Message {
        topic,
        schema,
        encoding: "protobuf",
        data,
    })
}

/// The schema and message encoding of `topic` (one of [`topics::TOPICS`]), for a channel
/// advertised before its first message; `None` for another topic.
pub fn topic_schema(topic: &str) -> Option<(Schema, &'static str)> {
    use foxglove::messages::{
        CameraCalibration, CompressedImage, FrameTransforms, Grid, PoseInFrame, PosesInFrame,
    };
    let proto = |schema: Option<Schema>| schema.map(|s| (s, "protobuf"));
    match topic {
        topics::SESSION | topics::CAR_FRAME | topics::COMMAND => {
            let m = json_message(topics::TOPICS.iter().find(|t| t.0 == topic)?.0, Vec::new());
            Some((m.schema, m.encoding))
        }
        topics::CAMERA_IMAGE | topics::FLOOR_MASK => proto(CompressedImage::get_schema()),
        topics::CAMERA_CALIBRATION => proto(CameraCalibration::get_schema()),
        topics::MAP => proto(Grid::get_schema()),
        topics::POSE | topics::TRUE_POSE => proto(PoseInFrame::get_schema()),
        topics::TF => proto(FrameTransforms::get_schema()),
        topics::PATH | topics::PLAN => proto(PosesInFrame::get_schema()),
        _ => None,
    }
}

/// The `/session` message of `session` (once at the start of every file).
pub fn session_message(session: &SessionInfo) -> Result<Message, RecordError> {
    Ok(json_message(
        topics::SESSION,
        json_bytes(topics::SESSION, session)?,
    ))
}

/// Encodes frames; keeps the path driven so far (see [`PATH_MAX_POSES`], [`PATH_STEP_M`]).
#[derive(Debug, Default, Clone)]
pub struct FrameEncoder {
    path: Vec<Pose>,
}

impl FrameEncoder {
    /// An encoder with an empty path.
    pub fn new() -> Self {
        Self::default()
    }

    /// The messages of frame `f` of `session`, in the order of [`topics::TOPICS`]; topics
    /// whose field of `f` is `None` get no message. Extends the path with the frame's pose.
    pub fn encode(
        &mut self,
        f: &FrameRecord<'_>,
        session: &SessionInfo,
    ) -> Result<Vec<Message>, RecordError> {
        let pose = f.header.pose;
        if self
            .path
            .last()
            .is_none_or(|l| (l.x_m - pose.x_m).hypot(l.y_m - pose.y_m) >= PATH_STEP_M)
        {
            self.path.push(pose);
            if self.path.len() > PATH_MAX_POSES {
                let kept: Vec<Pose> = self.path.iter().step_by(2).copied().collect();
                self.path = kept;
            }
        }
        let ns = f.stamp_ns;
        let mut out = Vec::with_capacity(topics::TOPICS.len());
        let header = json_bytes(topics::CAR_FRAME, &f.header)?;
        out.push(json_message(topics::CAR_FRAME, header));
        let image = encode::compressed_image(f.image.to_vec(), image_format(f.image), ns);
        out.push(proto_message(topics::CAMERA_IMAGE, &image)?);
        let camera = &session.hello.camera;
        let (w, h) = image_size(f.image).unwrap_or((camera.width, camera.height));
        let calibration = encode::calibration(camera, w, h, ns);
        out.push(proto_message(topics::CAMERA_CALIBRATION, &calibration)?);
        if let Some(mask) = &f.mask {
            let png = encode::mask_png(mask).map_err(|e| RecordError::Encode {
                topic: topics::FLOOR_MASK,
                message: e.to_string(),
            })?;
            let msg = encode::compressed_image(png, "png", ns);
            out.push(proto_message(topics::FLOOR_MASK, &msg)?);
        }
        if let Some(map) = f.map {
            out.push(proto_message(topics::MAP, &encode::grid(map, ns))?);
        }
        let msg = encode::pose_in_frame(&pose, topics::FRAME_ODOM, ns);
        out.push(proto_message(topics::POSE, &msg)?);
        let pan = f.header.camera_pan_rad.unwrap_or(0.0);
        let tf = encode::transforms(&pose, camera, pan, ns);
        out.push(proto_message(topics::TF, &tf)?);
        let trail = encode::poses_in_frame(self.path.iter().copied(), topics::FRAME_ODOM, ns);
        out.push(proto_message(topics::PATH, &trail)?);
        if let Some(plan) = f.plan_m {
            let msg = encode::poses_in_frame(encode::plan_poses(plan), topics::FRAME_MAP, ns);
            out.push(proto_message(topics::PLAN, &msg)?);
        }
        if let Some(c) = f.command {
            let c = Command {
                map: None,
                ..c.clone()
            };
            out.push(json_message(
                topics::COMMAND,
                json_bytes(topics::COMMAND, &c)?,
            ));
        }
        if let Some(t) = &f.true_pose {
            let msg = encode::pose_in_frame(t, topics::FRAME_MAP, ns);
            out.push(proto_message(topics::TRUE_POSE, &msg)?);
        }
        Ok(out)
    }
}

/// The pixel size of a JPEG or PNG from its header, without decoding it.
fn image_size(bytes: &[u8]) -> Option<(u32, u32)> {
    image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .ok()?
        .into_dimensions()
        .ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every topic's advertised schema is the one its messages carry in the topic list.
    #[test]
    fn every_topic_has_the_schema_of_the_topic_list() {
        for (topic, schema, encoding) in topics::TOPICS {
            let (s, e) = topic_schema(topic).unwrap_or_else(|| panic!("{topic}"));
            assert_eq!((s.name.as_str(), e), (schema, encoding), "{topic}");
            assert!(!s.data.is_empty(), "{topic}");
        }
        assert!(topic_schema("/nothing").is_none());
    }
}

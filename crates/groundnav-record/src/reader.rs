//! Reading a recording back ([`read_files`]): the session and, frame by frame, what the car
//! sent and what the server answered. Files are read linearly, chunk by chunk, so a file cut
//! off by a crash yields every frame whose chunk was complete (and says it was cut off).

use crate::frame::SessionInfo;
use crate::topics;
use foxglove::Decode;
use foxglove::messages::{CompressedImage, Grid, PoseInFrame};
use groundnav_core::grid::{Cell, OccupancyGrid};
use groundnav_core::ros_map::{ROS_FREE, ROS_OCCUPIED};
use groundnav_protocol::{Command, FrameHeader, Pose};
use std::path::{Path, PathBuf};

/// Why a recording could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// A file could not be read.
    #[error("reading {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A file is not MCAP, or a message is not what its topic holds.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
}

/// One recorded frame.
#[derive(Debug, Clone)]
pub struct RecordedFrame {
    /// The header the car sent.
    pub header: FrameHeader,
    /// The frame's time, nanoseconds since the Unix epoch.
    pub stamp_ns: u64,
    /// The image bytes the car sent.
    pub image: Vec<u8>,
    /// The recorded floor mask (PNG bytes, 255 floor), if any.
    pub mask_png: Option<Vec<u8>>,
    /// The server's command, if the recording has it.
    pub command: Option<Command>,
    /// The simulated car's true pose (`/sim/true_pose`), if the recording has it.
    pub true_pose: Option<Pose>,
    /// The map after the frame, if recorded (the Grid message, not decoded).
    map: Option<Vec<u8>>,
}

/// A recording read back.
#[derive(Debug, Clone)]
pub struct Recording {
    /// The session (from the first file).
    pub session: SessionInfo,
    /// The frames of every file, in order.
    pub frames: Vec<RecordedFrame>,
    /// The files read.
    pub files: Vec<PathBuf>,
    /// Files that ended before their summary and footer (a crash or a cut copy), with what
    /// the reader said about their end.
    pub cut_off: Vec<(PathBuf, String)>,
}

impl Recording {
    /// The last map of the recording, decoded.
    pub fn last_map(&self) -> Option<Result<OccupancyGrid, String>> {
        let data = self.frames.iter().rev().find_map(|f| f.map.as_ref())?;
        Some(decode_grid(data))
    }
}

fn format_err(path: &Path, message: impl std::fmt::Display) -> ReadError {
    ReadError::Format {
        path: path.display().to_string(),
        message: message.to_string(),
    }
}

/// Reads the files of one recording in order (a rotated recording's parts, or a single
/// file) into one session.
pub fn read_files(paths: &[PathBuf]) -> Result<Recording, ReadError> {
    let mut session = None;
    let mut frames = Vec::new();
    let mut cut_off = Vec::new();
    for path in paths {
        let bytes = std::fs::read(path).map_err(|source| ReadError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let part = read_bytes(&bytes).map_err(|m| format_err(path, m))?;
        if session.is_none() {
            session = part.session;
        }
        frames.extend(part.frames);
        if let Some(why) = part.cut_off {
            cut_off.push((path.clone(), why));
        }
    }
    let first = paths.first().map_or_else(PathBuf::new, |p| p.clone());
    let session = session.ok_or_else(|| format_err(&first, "no /session message"))?;
    Ok(Recording {
        session,
        frames,
        files: paths.to_vec(),
        cut_off,
    })
}

/// What one file holds.
#[derive(Debug, Default)]
pub struct FilePart {
    /// Its `/session` message.
    pub session: Option<SessionInfo>,
    /// Its frames.
    pub frames: Vec<RecordedFrame>,
    /// Why reading stopped before the file's end, when it did.
    pub cut_off: Option<String>,
}

/// Reads one file's bytes: every message up to the first unreadable record (a complete file
/// has none). Messages are grouped by frame: each `/car/frame` starts a frame and the
/// messages after it belong to it.
pub fn read_bytes(bytes: &[u8]) -> Result<FilePart, String> {
    let stream = mcap::MessageStream::new(bytes).map_err(|e| format!("not an MCAP file: {e}"))?;
    let mut part = FilePart::default();
    for message in stream {
        let m = match message {
            Ok(m) => m,
            Err(e) => {
                part.cut_off = Some(e.to_string());
                break;
            }
        };
        let topic = m.channel.topic.as_str();
        let data = m.data.as_ref();
        if topic == topics::SESSION {
            part.session = Some(json(topic, data)?);
            continue;
        }
        if topic == topics::CAR_FRAME {
            part.frames.push(RecordedFrame {
                header: json(topic, data)?,
                stamp_ns: m.log_time,
                image: Vec::new(),
                mask_png: None,
                command: None,
                true_pose: None,
                map: None,
            });
            continue;
        }
        let Some(frame) = part.frames.last_mut() else {
            continue;
        };
        match topic {
            topics::CAMERA_IMAGE => frame.image = image_data(topic, data)?,
            topics::FLOOR_MASK => frame.mask_png = Some(image_data(topic, data)?),
            topics::COMMAND => frame.command = Some(json(topic, data)?),
            topics::MAP => frame.map = Some(data.to_vec()),
            topics::TRUE_POSE => frame.true_pose = Some(floor_pose(topic, data)?),
            _ => {}
        }
    }
    Ok(part)
}

fn json<T: serde::de::DeserializeOwned>(topic: &str, data: &[u8]) -> Result<T, String> {
    serde_json::from_slice(data).map_err(|e| format!("a {topic} message: {e}"))
}

fn image_data(topic: &str, data: &[u8]) -> Result<Vec<u8>, String> {
    CompressedImage::decode(data)
        .map(|m| m.data.to_vec())
        .map_err(|e| format!("a {topic} message: {e}"))
}

/// The floor pose of a `PoseInFrame` message (position x, y; heading from the yaw of its
/// quaternion, as the recorder writes it).
fn floor_pose(topic: &str, data: &[u8]) -> Result<Pose, String> {
    let m = PoseInFrame::decode(data).map_err(|e| format!("a {topic} message: {e}"))?;
    let p = m.pose.unwrap_or_default();
    let at = p.position.unwrap_or_default();
    let q = p.orientation.unwrap_or_default();
    let yaw_rad = (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z));
    Ok(Pose {
        x_m: at.x,
        y_m: at.y,
        yaw_rad,
    })
}

/// An occupancy grid of a `/map` Grid message (the recorder's layout: one INT8 per cell,
/// rows from the south edge).
pub fn decode_grid(data: &[u8]) -> Result<OccupancyGrid, String> {
    let g = Grid::decode(data).map_err(|e| format!("a /map message: {e}"))?;
    let w = g.column_count as usize;
    let cell = g.cell_size.map(|c| c.x).unwrap_or(0.0);
    let corner = g
        .pose
        .and_then(|p| p.position)
        .map_or([0.0, 0.0], |p| [p.x, p.y]);
    if w == 0 || g.cell_stride != 1 || g.row_stride as usize != w || g.data.len() % w != 0 {
        return Err(format!(
            "a /map message of {} bytes is not {w} INT8 cells a row",
            g.data.len()
        ));
    }
    let h = g.data.len() / w;
    let origin = [corner[0] + cell / 2.0, corner[1] + cell / 2.0];
    let mut grid =
        OccupancyGrid::new(w, h, cell, origin, Cell::Unknown).map_err(|e| e.to_string())?;
    for (i, &v) in g.data.iter().enumerate() {
        let (col, row_from_south) = (i % w, i / w);
        let state = match v as i8 {
            ROS_FREE => Cell::Free,
            ROS_OCCUPIED => Cell::Occupied,
            _ => Cell::Unknown,
        };
        grid.set(col, h - 1 - row_from_south, state);
    }
    Ok(grid)
}

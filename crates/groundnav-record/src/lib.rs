//! Recordings of groundnav sessions in MCAP, the log format Foxglove and ROS 2 read.
//!
//! A [`Recorder`] is given a session's [`SessionInfo`] (the car's hello, who recorded it, the
//! models and session settings) and then one [`FrameRecord`] per answered frame: the image the
//! car sent, its header (odometry pose, camera pan), the floor mask, the map, the plan, the
//! command, and for a simulated car its true pose. The same API serves the drive harness
//! (`groundnav sim drive --record`) and the server. [`read_files`] reads a recording back for
//! `groundnav replay`. The messages are encoded once by a [`FrameEncoder`] ([`messages`]):
//! the recorder writes them, the server's live Foxglove view publishes the same bytes.
//!
//! # Topics
//!
//! One message per topic per frame ([`topics`] has the list with schemas and frames): the
//! camera as `foxglove.CompressedImage`, its intrinsics as `foxglove.CameraCalibration`, the
//! floor mask as a PNG `foxglove.CompressedImage`, the map as `foxglove.Grid` (INT8
//! `occupancy`, -1 / 0 / 100, rows from the south edge as in `nav_msgs/OccupancyGrid`), the
//! pose as `foxglove.PoseInFrame`, the frame tree `map → odom → base_link → camera →
//! camera_optical` as `foxglove.FrameTransforms`, the driven path and the plan as
//! `foxglove.PosesInFrame`; the frame header, the command and the session as JSON with JSON
//! Schemas. Axes and frames follow REP 103 and REP 105.
//!
//! # Why these choices
//!
//! - **MCAP**: self-describing (every channel carries its schema), indexed for seeking, read by
//!   the Foxglove app, `mcap` CLI, ROS 2 and the official readers in Rust, Python, Go, C++ and
//!   TypeScript; appended record by record, so a cut-off file is still readable up to its last
//!   complete chunk.
//! - **Protobuf for Foxglove's types**: the well-known schemas (MIT-licensed, carried as
//!   descriptor sets and prost types by the `foxglove` crate, used without its default features:
//!   no WebSocket, no TLS) are the ones the app knows best, and bytes stay bytes: JSON would
//!   base64 every JPEG and mask (a third larger) and lose nothing else. Our own three types
//!   (session, frame header, command) are JSON with a JSON Schema: they are small, and the
//!   same serde types as the wire protocol, so they cannot drift from it.
//! - **One chunk per frame**: every frame's messages are one chunk (zstd), closed and flushed
//!   to the file before [`Recorder::write_frame`] returns. A crash loses at most the frame being
//!   written; readers that recover (the `mcap` CLI's `recover`, this crate's [`read_files`], any
//!   linear reader) get every earlier frame whole.
//! - **Summary at close**: [`Recorder::finish`] (or dropping the recorder) writes the summary
//!   (schemas, channels, statistics, chunk and message indexes) and the footer, which seeking
//!   readers use; a file without them is still read linearly.
//! - **Bounded by size**: past [`RecordOptions::max_file_bytes`] of messages the file is
//!   finished and the next part opened beside it ([`writer::part_path`]: `drive.mcap`,
//!   `drive-001.mcap`, ...), each a complete MCAP starting with the session message.
#![warn(missing_docs)]

mod encode;
pub mod frame;
pub mod json_schema;
pub mod messages;
pub mod reader;
pub mod topics;
pub mod writer;

pub use frame::{FrameRecord, MaskView, SessionInfo};
pub use messages::{FrameEncoder, Message};
pub use reader::{ReadError, RecordedFrame, Recording, read_files};
pub use writer::{RecordError, RecordOptions, RecordSummary, Recorder};

/// Nanoseconds since the Unix epoch now (0 if the clock is before it).
pub fn unix_ns_now() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

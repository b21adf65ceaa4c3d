//! Where frames come from: the [`FrameSource`] trait and the built-in sources.
//!
//! - [`FolderSource`]: the images of a folder in file-name order, with poses from a
//!   `poses.json` / `poses.csv` beside them ([`poses`]) or one fixed pose.
//! - [`TubSource`]: a Donkey Car tub (`images/` + `records.jsonl`), poses dead-reckoned from
//!   its recorded steering and throttle.
//! - [`StdinMjpegSource`]: an MJPEG byte stream on standard input (a Raspberry Pi camera
//!   through `rpicam-vid --codec mjpeg -o -`), split into JPEG frames by [`mjpeg`].
//! - `V4l2Source` (feature `v4l2`): a Video4Linux2 camera that delivers MJPEG or YUYV.
//!
//! The root crate's simulator implements [`FrameSource`] itself.

mod folder;
pub mod mjpeg;
pub mod poses;
mod stdin_mjpeg;
pub mod tub;
#[cfg(feature = "v4l2")]
mod v4l2;
#[cfg(feature = "v4l2")]
pub mod yuyv;

pub use folder::FolderSource;
pub use stdin_mjpeg::StdinMjpegSource;
pub use tub::TubSource;
#[cfg(feature = "v4l2")]
pub use v4l2::V4l2Source;

use groundnav_protocol::{Pose, PoseSource};
use std::path::PathBuf;

/// One frame to send: the encoded image, where the car was, and when.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The image file's bytes, JPEG or PNG (sent as is; the client never decodes images).
    pub image: Vec<u8>,
    /// The car's pose by odometry when the frame was taken (metres, radians).
    pub pose: Pose,
    /// Capture time on the client's clock, milliseconds (any epoch; echoed by the server).
    pub captured_ms: u64,
    /// Where a pan-mounted camera pointed, radians from the car's heading (positive to the
    /// left), when the source knows it (a simulator); `None`: the session sends the pan it
    /// last commanded, if any.
    pub camera_pan_rad: Option<f64>,
}

/// Why a source could not give a frame.
#[derive(Debug, Clone, thiserror::Error)]
pub enum SourceError {
    /// A file or device could not be read.
    #[error("{path}: {message}")]
    Io {
        /// The file or device.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// The poses file is malformed or does not cover every image.
    #[error("poses {path}: {message}")]
    Poses {
        /// The poses file.
        path: PathBuf,
        /// What is wrong, with the line or entry.
        message: String,
    },
    /// A folder holds no JPEG or PNG image.
    #[error("{0}: no .jpg, .jpeg or .png images")]
    Empty(PathBuf),
    /// A file is not a JPEG or PNG image.
    #[error("{0}: not a JPEG or PNG file")]
    NotAnImage(PathBuf),
    /// The camera failed.
    #[error("camera: {0}")]
    Camera(String),
    /// Any other failure (for sources outside this crate, such as a simulator).
    #[error("{0}")]
    Other(String),
}

/// A source of frames. Object-safe and `Send`, so a session can own a `Box<dyn FrameSource>`
/// and read it on a blocking thread.
pub trait FrameSource: Send {
    /// The next frame, blocking until it is available (a camera waits for its next capture);
    /// `Ok(None)` when the source is exhausted. The session calls this at most at its frame
    /// rate, on a blocking thread, and sends only the newest frame.
    fn next_frame(&mut self) -> Result<Option<Frame>, SourceError>;

    /// Whether the frames' poses are the source's own (a poses file, a tub's records, a
    /// simulator); `false` for a live camera that knows nothing of the car's motion: the
    /// session then replaces each frame's pose by its dead reckoning of the commands it
    /// applied ([`crate::odometry::CommandOdometry`]), starting at the first frame's pose, and
    /// tags it [`PoseSource::Commands`]. Default `true`.
    fn has_own_poses(&self) -> bool {
        true
    }

    /// Where the source's own poses come from, sent as the frame's `pose_source`; `None`
    /// (the default) sends none, as before the field existed.
    fn pose_source(&self) -> Option<PoseSource> {
        None
    }
}

impl<S: FrameSource + ?Sized> FrameSource for Box<S> {
    fn next_frame(&mut self) -> Result<Option<Frame>, SourceError> {
        (**self).next_frame()
    }

    fn has_own_poses(&self) -> bool {
        (**self).has_own_poses()
    }

    fn pose_source(&self) -> Option<PoseSource> {
        (**self).pose_source()
    }
}

/// Whether `bytes` start like a JPEG (`FF D8 FF`) or PNG (`89 'PNG'`) file.
pub fn looks_like_image(bytes: &[u8]) -> bool {
    bytes.starts_with(&[0xFF, 0xD8, 0xFF]) || bytes.starts_with(b"\x89PNG")
}

/// Milliseconds since the Unix epoch by the system clock (0 if the clock is before 1970).
pub fn unix_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}

//! A V4L2 camera as a frame source (feature `v4l2`), through the `v4l` crate.
//!
//! The camera is asked for MJPEG at the hello's frame size, so frames go out as the JPEG the
//! camera made, with no decoding or re-encoding on the car. A camera that offers YUYV instead
//! (many cheap UVC cameras at some sizes) is taken too, and each frame is encoded to JPEG on
//! the car ([`super::yuyv`] says why and how). Other formats are refused with a clear error.
//! (Some USB cameras omit the JPEG Huffman tables from MJPEG frames; decoders that follow the
//! MJPEG convention fill in the standard ones.)

use super::{Frame, FrameSource, SourceError, unix_ms};
use groundnav_protocol::Pose;
use std::path::Path;
use v4l::buffer::Type;
use v4l::io::mmap::Stream;
use v4l::io::traits::CaptureStream;
use v4l::video::Capture;
use v4l::{Device, FourCC};

/// Number of mmap buffers the driver fills in turn.
const BUFFERS: u32 = 4;

/// What the camera delivers.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Delivery {
    /// JPEG frames, sent as they are.
    Mjpeg,
    /// YUYV frames, `stride` bytes a row, encoded to JPEG here.
    Yuyv {
        width: u32,
        height: u32,
        stride: u32,
    },
}

/// A V4L2 capture device delivering MJPEG (or YUYV, encoded to JPEG) frames.
pub struct V4l2Source {
    // Field order: the stream must be dropped before the device.
    stream: Stream<'static>,
    _device: Device,
    pose: Pose,
    path: String,
    delivery: Delivery,
}

fn cam(path: &str, what: &str, e: impl std::fmt::Display) -> SourceError {
    SourceError::Camera(format!("{path}: {what}: {e}"))
}

impl V4l2Source {
    /// Opens `device` (e.g. `/dev/video0`) for `width` x `height` MJPEG, or YUYV when the
    /// camera offers no MJPEG; every frame gets `pose` (this source has no odometry of its own:
    /// the session replaces it by its dead reckoning from `pose` on, see
    /// [`FrameSource::has_own_poses`]).
    pub fn open(device: &Path, width: u32, height: u32, pose: Pose) -> Result<Self, SourceError> {
        let path = device.display().to_string();
        let dev = Device::with_path(device).map_err(|e| cam(&path, "open", e))?;
        let mut fmt = dev.format().map_err(|e| cam(&path, "get format", e))?;
        fmt.width = width;
        fmt.height = height;
        fmt.fourcc = FourCC::new(b"MJPG");
        let fmt = dev
            .set_format(&fmt)
            .map_err(|e| cam(&path, "set format", e))?;
        let fmt = if fmt.fourcc == FourCC::new(b"MJPG") {
            fmt
        } else {
            let mut yuyv = fmt;
            yuyv.width = width;
            yuyv.height = height;
            yuyv.fourcc = FourCC::new(b"YUYV");
            dev.set_format(&yuyv)
                .map_err(|e| cam(&path, "set format", e))?
        };
        let delivery = if fmt.fourcc == FourCC::new(b"MJPG") {
            Delivery::Mjpeg
        } else if fmt.fourcc == FourCC::new(b"YUYV") {
            Delivery::Yuyv {
                width: fmt.width,
                height: fmt.height,
                stride: fmt.stride.max(2 * fmt.width),
            }
        } else {
            return Err(SourceError::Camera(format!(
                "{path}: the camera delivers neither MJPEG nor YUYV (it offers {})",
                fmt.fourcc
            )));
        };
        if (fmt.width, fmt.height) != (width, height) {
            return Err(SourceError::Camera(format!(
                "{path}: asked for {width}x{height}, the camera gives {}x{}: \
                 set the mission's camera to that size",
                fmt.width, fmt.height
            )));
        }
        let stream = Stream::with_buffers(&dev, Type::VideoCapture, BUFFERS)
            .map_err(|e| cam(&path, "mmap buffers", e))?;
        Ok(V4l2Source {
            stream,
            _device: dev,
            pose,
            path,
            delivery,
        })
    }
}

impl FrameSource for V4l2Source {
    fn next_frame(&mut self) -> Result<Option<Frame>, SourceError> {
        let (buf, meta) = self
            .stream
            .next()
            .map_err(|e| cam(&self.path, "capture", e))?;
        let used = (meta.bytesused as usize).min(buf.len());
        let image = match self.delivery {
            Delivery::Mjpeg => buf[..used].to_vec(),
            Delivery::Yuyv {
                width,
                height,
                stride,
            } => super::yuyv::yuyv_to_jpeg(&buf[..used], width, height, stride)
                .map_err(|e| cam(&self.path, "YUYV frame", e))?,
        };
        Ok(Some(Frame {
            image,
            pose: self.pose,
            captured_ms: unix_ms(),
            camera_pan_rad: None,
        }))
    }

    fn has_own_poses(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_device_is_a_clear_camera_error() {
        let origin = Pose {
            x_m: 0.0,
            y_m: 0.0,
            yaw_rad: 0.0,
        };
        let e = V4l2Source::open(Path::new("/dev/video-none"), 640, 480, origin)
            .err()
            .unwrap();
        assert!(matches!(e, SourceError::Camera(_)));
        assert!(e.to_string().contains("/dev/video-none: open"), "{e}");
    }
}

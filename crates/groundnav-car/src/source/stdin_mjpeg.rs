//! An MJPEG stream on standard input as a frame source (`--source stdin-mjpeg`).
//!
//! This is how a Raspberry Pi camera module reaches the car on current Raspberry Pi OS: the
//! camera goes through libcamera, which offers no MJPEG over V4L2, and
//! `rpicam-vid -t 0 --codec mjpeg --width 640 --height 480 --framerate 10 -o - | groundnav-car
//! --source stdin-mjpeg ...` pipes JPEG frames in. The bytes are split by [`MjpegSplitter`].
//!
//! A reader thread reads the stream as fast as it comes and keeps only the newest complete
//! frame: the session reads at its own rate (one frame in flight), and a pipe left unread would
//! otherwise fill with ever older frames. [`FrameSource::next_frame`] waits for a frame newer
//! than the last one it gave; the end of the stream ends the source (a partial last frame is
//! dropped); a read error is a camera error.

use super::mjpeg::MjpegSplitter;
use super::{Frame, FrameSource, SourceError, unix_ms};
use groundnav_protocol::Pose;
use std::io::Read;
use std::sync::{Arc, Condvar, Mutex};

/// Bytes asked for per read.
const READ_CHUNK: usize = 64 * 1024;

#[derive(Default)]
struct Shared {
    /// The newest complete frame not yet taken, and its capture time (ms).
    newest: Option<(Vec<u8>, u64)>,
    /// Frames completed and replaced before anyone took them.
    superseded: u64,
    /// The stream ended (`Ok`) or failed (`Err`).
    end: Option<Result<(), String>>,
}

/// JPEG frames split from a byte stream (standard input, or any reader), newest first.
pub struct StdinMjpegSource {
    shared: Arc<(Mutex<Shared>, Condvar)>,
    pose: Pose,
    name: String,
}

impl StdinMjpegSource {
    /// Reads standard input; every frame gets `pose` (this source has no odometry).
    pub fn stdin(pose: Pose) -> Self {
        Self::spawn(std::io::stdin(), "stdin", pose)
    }

    /// Reads `reader` on a thread of its own; `name` names it in errors.
    pub fn spawn<R: Read + Send + 'static>(mut reader: R, name: &str, pose: Pose) -> Self {
        let shared = Arc::new((Mutex::new(Shared::default()), Condvar::new()));
        let theirs = Arc::clone(&shared);
        std::thread::spawn(move || {
            let (lock, ready) = &*theirs;
            let mut splitter = MjpegSplitter::default();
            let mut buf = vec![0u8; READ_CHUNK];
            let end = loop {
                match reader.read(&mut buf) {
                    Ok(0) => break Ok(()),
                    Ok(n) => {
                        let mut last = None;
                        let mut completed = 0u64;
                        splitter.push(&buf[..n], |f| {
                            completed += 1;
                            last = Some(f);
                        });
                        if let Some(f) = last {
                            let mut s = lock.lock().unwrap_or_else(|e| e.into_inner());
                            s.superseded += completed - 1 + u64::from(s.newest.is_some());
                            s.newest = Some((f, unix_ms()));
                            ready.notify_all();
                        }
                    }
                    Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                    Err(e) => break Err(e.to_string()),
                }
            };
            let mut s = lock.lock().unwrap_or_else(|e| e.into_inner());
            s.end = Some(end);
            ready.notify_all();
        });
        StdinMjpegSource {
            shared,
            pose,
            name: name.to_string(),
        }
    }

    /// Frames that arrived and were replaced by a newer one before the session read them.
    pub fn superseded(&self) -> u64 {
        let (lock, _) = &*self.shared;
        lock.lock().unwrap_or_else(|e| e.into_inner()).superseded
    }
}

impl FrameSource for StdinMjpegSource {
    fn next_frame(&mut self) -> Result<Option<Frame>, SourceError> {
        let (lock, ready) = &*self.shared;
        let mut s = lock.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            if let Some((image, captured_ms)) = s.newest.take() {
                return Ok(Some(Frame {
                    image,
                    pose: self.pose,
                    captured_ms,
                    camera_pan_rad: None,
                }));
            }
            match &s.end {
                Some(Ok(())) => return Ok(None),
                Some(Err(e)) => {
                    return Err(SourceError::Camera(format!("{}: read: {e}", self.name)));
                }
                None => s = ready.wait(s).unwrap_or_else(|e| e.into_inner()),
            }
        }
    }

    /// A live camera: its frames carry the fixed start pose, which the session replaces by
    /// its dead reckoning of the commands applied.
    fn has_own_poses(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::super::mjpeg::tests::frame;
    use super::*;
    use std::io::Write;

    fn origin() -> Pose {
        Pose {
            x_m: 0.0,
            y_m: 0.0,
            yaw_rad: 0.0,
        }
    }

    #[test]
    fn frames_written_to_a_pipe_come_out_whole_and_the_end_ends_the_source() {
        let (reader, mut writer) = std::io::pipe().unwrap();
        let mut src = StdinMjpegSource::spawn(reader, "pipe", origin());
        // Each frame in two writes, the split inside a segment.
        for tag in 1..=3 {
            let f = frame(tag);
            writer.write_all(&f[..9]).unwrap();
            writer.write_all(&f[9..]).unwrap();
            let got = src.next_frame().unwrap().unwrap();
            assert_eq!(got.image, f, "frame {tag}");
            assert_eq!(got.pose, origin());
        }
        // A partial frame, then the end: no frame, the source ends.
        writer.write_all(&frame(4)[..12]).unwrap();
        drop(writer);
        assert!(src.next_frame().unwrap().is_none());
        assert!(src.next_frame().unwrap().is_none());
    }

    #[test]
    fn only_the_newest_frame_is_given_when_several_are_waiting() {
        let mut stream = Vec::new();
        for tag in 1..=3 {
            stream.extend(frame(tag));
        }
        // One read delivers all three frames: the first two are superseded.
        let mut src = StdinMjpegSource::spawn(std::io::Cursor::new(stream), "cursor", origin());
        assert_eq!(src.next_frame().unwrap().unwrap().image, frame(3));
        assert!(src.next_frame().unwrap().is_none());
        assert_eq!(src.superseded(), 2);
    }

    #[test]
    fn a_read_error_is_a_camera_error() {
        struct Failing;
        impl Read for Failing {
            fn read(&mut self, _: &mut [u8]) -> std::io::Result<usize> {
                Err(std::io::Error::other("device unplugged"))
            }
        }
        let mut src = StdinMjpegSource::spawn(Failing, "stdin", origin());
        let e = src.next_frame().unwrap_err();
        assert!(matches!(e, SourceError::Camera(_)));
        assert_eq!(e.to_string(), "camera: stdin: read: device unplugged");
    }
}

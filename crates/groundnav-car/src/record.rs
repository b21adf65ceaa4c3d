//! `--record DIR`: a drive written down in the folder format that `--source DIR` plays back
//! ([`crate::FolderSource`]). The session does the recording when
//! [`crate::SessionConfig::record`] names a folder.
//!
//! - Every frame the source gives is written as `DIR/000001.jpg` (or `.png`), numbered from 1
//!   in the order read, with a line `000001.jpg,x_m,y_m,yaw_rad` appended to `DIR/poses.csv`
//!   (header `file,x_m,y_m,yaw_rad`; numbers written so they read back exactly).
//! - Every command applied, stop and camera pan is a JSON line in `DIR/commands.jsonl`, in
//!   the log actuator's format ([`crate::LogActuator`]), each line carrying `seq`, the frame it
//!   answers (frame `seq` is the `seq`-th frame *sent*; frames the session dropped as stale are
//!   recorded too, so file numbers and `seq` differ when frames were dropped).
//!
//! The poses written are the poses the session stamped the frames with when they were read
//! ([`crate::session`]): a source's own poses as they are, a live camera's the car's odometry
//! (the commands applied, the encoders and gyro where present), never the fixed `--pose` the
//! camera source starts from. They are the car's own poses, before a new connection's
//! re-anchoring onto the server's estimate, so one recording is one consistent path.
//!
//! Each line is flushed as it is written, so a drive cut short (power off) leaves a folder
//! that replays up to its last frame. A folder that already holds images or a poses file is
//! refused: recordings are not mixed.

use crate::actuator::{Actuator, ActuatorError, DriveCommand, LogActuator, StopReason};
use crate::source::{Frame, SourceError};
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

fn io(path: &Path, e: std::io::Error) -> SourceError {
    SourceError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Creates `dir` (and its parents) for a recording; refuses a folder that already holds
/// images, `poses.csv`, `poses.json` or `commands.jsonl`.
pub fn prepare_dir(dir: &Path) -> Result<(), SourceError> {
    std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    for entry in std::fs::read_dir(dir).map_err(|e| io(dir, e))? {
        let name = entry.map_err(|e| io(dir, e))?.file_name();
        let name = name.to_string_lossy().to_ascii_lowercase();
        let taken = [".jpg", ".jpeg", ".png"].iter().any(|x| name.ends_with(x))
            || ["poses.csv", "poses.json", "commands.jsonl"].contains(&name.as_str());
        if taken {
            return Err(SourceError::Io {
                path: dir.to_path_buf(),
                message: format!("already holds a recording ({name}): record into a new folder"),
            });
        }
    }
    Ok(())
}

/// Writes frames and their poses into a recording folder (see the module doc).
pub struct FrameRecorder {
    dir: PathBuf,
    poses: File,
    written: u64,
}

impl FrameRecorder {
    /// Starts a recording in `dir` (refused, with nothing written, by [`prepare_dir`] when the
    /// folder holds one already).
    pub fn new(dir: &Path) -> Result<Self, SourceError> {
        prepare_dir(dir)?;
        let path = dir.join("poses.csv");
        let mut poses = File::create(&path).map_err(|e| io(&path, e))?;
        poses
            .write_all(b"file,x_m,y_m,yaw_rad\n")
            .map_err(|e| io(&path, e))?;
        Ok(FrameRecorder {
            dir: dir.to_path_buf(),
            poses,
            written: 0,
        })
    }

    /// Writes `frame`'s image as the next numbered file and its pose as the next line.
    pub fn write(&mut self, frame: &Frame) -> Result<(), SourceError> {
        let ext = if frame.image.starts_with(b"\x89PNG") {
            "png"
        } else {
            "jpg"
        };
        let name = format!("{:06}.{ext}", self.written + 1);
        let path = self.dir.join(&name);
        std::fs::write(&path, &frame.image).map_err(|e| io(&path, e))?;
        let p = frame.pose;
        let line = format!("{name},{},{},{}\n", p.x_m, p.y_m, p.yaw_rad);
        let poses = self.dir.join("poses.csv");
        self.poses
            .write_all(line.as_bytes())
            .and_then(|()| self.poses.flush())
            .map_err(|e| io(&poses, e))?;
        self.written += 1;
        Ok(())
    }

    /// Frames written so far.
    pub fn written(&self) -> u64 {
        self.written
    }
}

/// An actuator that passes everything on and writes it to `commands.jsonl` too.
pub struct RecordingActuator<A: Actuator> {
    inner: A,
    log: LogActuator,
}

impl<A: Actuator> RecordingActuator<A> {
    /// Records what `inner` is asked into `dir/commands.jsonl` (created; appended to).
    pub fn new(inner: A, dir: &Path) -> Result<Self, ActuatorError> {
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(dir.join("commands.jsonl"))?;
        Ok(RecordingActuator {
            inner,
            log: LogActuator::new(Box::new(file)),
        })
    }
}

impl<A: Actuator> Actuator for RecordingActuator<A> {
    fn apply(&mut self, command: &DriveCommand) -> Result<(), ActuatorError> {
        self.inner.apply(command)?;
        self.log.apply(command)
    }
    fn stop(&mut self, reason: &StopReason) -> Result<(), ActuatorError> {
        // Stop the car first: the record must never delay a stop.
        let stopped = self.inner.stop(reason);
        let logged = self.log.stop(reason);
        stopped.and(logged)
    }
    fn observe(&mut self, command: &groundnav_protocol::Command) {
        self.inner.observe(command)
    }
    fn observe_error(&mut self, seq: u64, code: &str) {
        self.inner.observe_error(seq, code)
    }
    fn point_camera(&mut self, pan_rad: f64) -> Result<(), ActuatorError> {
        self.inner.point_camera(pan_rad)?;
        self.log.point_camera(pan_rad)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{FolderSource, FrameSource};
    use groundnav_protocol::Pose;

    const ORIGIN: Pose = Pose {
        x_m: 0.0,
        y_m: 0.0,
        yaw_rad: 0.0,
    };

    /// Frames with awkward poses (many digits, negative zero-ish), JPEG and PNG.
    fn frames() -> Vec<Frame> {
        let pose = |x_m: f64, y_m: f64, yaw_rad: f64| Pose { x_m, y_m, yaw_rad };
        vec![
            Frame {
                image: b"\xFF\xD8\xFF\xE0one".to_vec(),
                pose: pose(0.0, 0.0, 0.0),
                captured_ms: 10,
                camera_pan_rad: None,
            },
            Frame {
                image: b"\x89PNG\r\n\x1a\ntwo".to_vec(),
                pose: pose(0.1 + 0.2, -1.0 / 3.0, std::f64::consts::PI),
                captured_ms: 20,
                camera_pan_rad: None,
            },
            Frame {
                image: b"\xFF\xD8\xFF\xE0three".to_vec(),
                pose: pose(1e-17, 12345.678901234567, -0.000001),
                captured_ms: 30,
                camera_pan_rad: None,
            },
        ]
    }

    #[test]
    fn a_recorded_folder_replays_the_same_frames_and_poses() {
        let d = tempfile::tempdir().unwrap();
        let dir = d.path().join("drive-1");
        let mut rec = FrameRecorder::new(&dir).unwrap();
        for f in frames() {
            rec.write(&f).unwrap();
        }
        assert_eq!(rec.written(), 3);
        let mut replay = FolderSource::open(&dir, ORIGIN, false).unwrap();
        for want in frames() {
            let got = replay.next_frame().unwrap().unwrap();
            assert_eq!(got.image, want.image);
            assert_eq!(got.pose, want.pose, "poses read back exactly");
        }
        assert!(replay.next_frame().unwrap().is_none());
        let names: Vec<String> = FolderSource::open(&dir, ORIGIN, false)
            .unwrap()
            .files()
            .iter()
            .map(|(p, _)| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["000001.jpg", "000002.png", "000003.jpg"]);
        // The folder now holds a recording: a second one is refused.
        let e = FrameRecorder::new(&dir).err().unwrap();
        assert!(e.to_string().contains("already holds a recording"), "{e}");
    }

    #[test]
    fn commands_and_stops_are_recorded_after_they_are_applied() {
        let d = tempfile::tempdir().unwrap();
        let out = std::sync::Arc::new(std::sync::Mutex::new(Vec::<u8>::new()));
        struct Shared(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);
        impl Write for Shared {
            fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
                self.0.lock().unwrap().write(b)
            }
            fn flush(&mut self) -> std::io::Result<()> {
                Ok(())
            }
        }
        let inner = LogActuator::new(Box::new(Shared(out.clone())));
        let mut rec = RecordingActuator::new(inner, d.path()).unwrap();
        rec.apply(&DriveCommand {
            seq: 4,
            steering_rad: 0.1,
            speed_m_s: 0.3,
            reason: groundnav_protocol::Reason::Tracking,
        })
        .unwrap();
        rec.point_camera(0.2).unwrap();
        rec.stop(&StopReason::Watchdog { deadline_ms: 300 })
            .unwrap();
        let text = std::fs::read_to_string(d.path().join("commands.jsonl")).unwrap();
        let lines: Vec<serde_json::Value> = text
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(lines.len(), 3);
        assert_eq!(
            (&lines[0]["event"], &lines[0]["seq"], &lines[0]["speed_m_s"]),
            (&"apply".into(), &4.into(), &0.3.into())
        );
        assert_eq!(lines[1]["pan_rad"], 0.2);
        assert_eq!(lines[2]["reason"], "watchdog");
        // The inner actuator got the same three.
        assert_eq!(
            String::from_utf8(out.lock().unwrap().clone())
                .unwrap()
                .lines()
                .count(),
            3
        );
    }
}

//! A Donkey Car tub as a frame source.
//!
//! A tub (as Donkey Car's recordings are shared: `images/` and `records.jsonl`) is a folder
//! with one JSON object per line and frame with the image's file name under `cam/image_array`, the normalised
//! `user/angle` or `steering` and `user/throttle` or `throttle` (each in `[-1, 1]`), and
//! `_timestamp_ms`. A tub carries no pose, so each frame's pose is dead-reckoned
//! ([`crate::odometry`]) from the commands recorded before it: record `i`'s steering and
//! throttle are taken as applied from its timestamp to record `i + 1`'s. Gaps longer than
//! [`MAX_STEP_S`] (a paused recording) are not integrated.

use super::{Frame, FrameSource, SourceError, looks_like_image};
use crate::odometry::{DeadReckoning, MotionCalibration};
use groundnav_protocol::{Pose, PoseSource};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Longest time between two records that is integrated, seconds.
pub const MAX_STEP_S: f64 = 1.0;

/// One record of a tub, as its JSON line holds it.
#[derive(Debug, Deserialize)]
struct Record {
    #[serde(rename = "cam/image_array")]
    image: String,
    #[serde(alias = "user/angle")]
    steering: f64,
    #[serde(alias = "user/throttle")]
    throttle: f64,
    #[serde(rename = "_timestamp_ms")]
    timestamp_ms: u64,
}

/// One frame of the tub with its commanded motion and dead-reckoned pose.
#[derive(Debug, Clone, PartialEq)]
pub struct TubFrame {
    /// The image file.
    pub image: PathBuf,
    /// The recording's time, milliseconds since the Unix epoch.
    pub timestamp_ms: u64,
    /// Normalised steering as recorded.
    pub steering: f64,
    /// Normalised throttle as recorded.
    pub throttle: f64,
    /// The pose dead-reckoned from the records before this one.
    pub pose: Pose,
}

/// The frames of a Donkey Car tub in record order, with dead-reckoned poses.
#[derive(Debug)]
pub struct TubSource {
    frames: Vec<TubFrame>,
    next: usize,
}

impl TubSource {
    /// Reads `dir/records.jsonl` and checks that every record's image is in `dir/images`;
    /// poses start at `start` and follow the commands through `calibration`.
    pub fn open(
        dir: &Path,
        start: Pose,
        calibration: &MotionCalibration,
    ) -> Result<Self, SourceError> {
        let path = dir.join("records.jsonl");
        let text = std::fs::read_to_string(&path).map_err(|e| SourceError::Io {
            path: path.clone(),
            message: e.to_string(),
        })?;
        let bad = |line: usize, message: String| SourceError::Poses {
            path: path.clone(),
            message: format!("line {line}: {message}"),
        };
        let mut records = Vec::new();
        for (i, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let r: Record = serde_json::from_str(line).map_err(|e| bad(i + 1, e.to_string()))?;
            if !(r.steering.is_finite() && r.throttle.is_finite()) {
                return Err(bad(i + 1, "steering and throttle must be finite".into()));
            }
            if Path::new(&r.image).components().count() != 1 {
                return Err(bad(i + 1, format!("{}: not a plain file name", r.image)));
            }
            records.push(r);
        }
        if records.is_empty() {
            return Err(SourceError::Empty(dir.to_path_buf()));
        }
        let mut odometry = DeadReckoning::new(start, calibration.wheelbase_m);
        let mut frames = Vec::with_capacity(records.len());
        for (i, r) in records.iter().enumerate() {
            if i > 0 {
                let before = &records[i - 1];
                let dt_s = r.timestamp_ms.saturating_sub(before.timestamp_ms) as f64 / 1e3;
                if dt_s <= MAX_STEP_S {
                    let (v, delta) = calibration.motion(before.throttle, before.steering);
                    odometry.advance(v, delta, dt_s);
                }
            }
            let image = dir.join("images").join(&r.image);
            if !image.is_file() {
                return Err(bad(i + 1, format!("{}: no such image", image.display())));
            }
            frames.push(TubFrame {
                image,
                timestamp_ms: r.timestamp_ms,
                steering: r.steering,
                throttle: r.throttle,
                pose: odometry.pose(),
            });
        }
        Ok(Self { frames, next: 0 })
    }

    /// The frames, in record order.
    pub fn frames(&self) -> &[TubFrame] {
        &self.frames
    }
}

impl FrameSource for TubSource {
    fn next_frame(&mut self) -> Result<Option<Frame>, SourceError> {
        let Some(f) = self.frames.get(self.next) else {
            return Ok(None);
        };
        self.next += 1;
        let image = std::fs::read(&f.image).map_err(|e| SourceError::Io {
            path: f.image.clone(),
            message: e.to_string(),
        })?;
        if !looks_like_image(&image) {
            return Err(SourceError::NotAnImage(f.image.clone()));
        }
        Ok(Some(Frame {
            image,
            pose: f.pose,
            captured_ms: f.timestamp_ms,
            camera_pan_rad: None,
        }))
    }

    fn pose_source(&self) -> Option<PoseSource> {
        Some(PoseSource::Commands)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const JPEG: &[u8] = &[0xFF, 0xD8, 0xFF, 0xE0, 0, 0x10];
    const ORIGIN: Pose = Pose {
        x_m: 0.0,
        y_m: 0.0,
        yaw_rad: 0.0,
    };

    fn calibration() -> MotionCalibration {
        MotionCalibration {
            speed_at_full_throttle_m_s: 2.0,
            steer_at_full_rad: 0.4,
            positive_steering_turns_right: true,
            wheelbase_m: 0.2,
        }
    }

    fn tub(lines: &[String]) -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("images")).unwrap();
        for i in 0..lines.len() {
            std::fs::write(dir.path().join(format!("images/{i}_cam.jpg")), JPEG).unwrap();
        }
        std::fs::write(dir.path().join("records.jsonl"), lines.join("\n")).unwrap();
        dir
    }

    fn line(i: usize, t_ms: u64, steering: f64, throttle: f64) -> String {
        format!(
            r#"{{"_index": {i}, "_timestamp_ms": {t_ms}, "cam/image_array": "{i}_cam.jpg", "steering": {steering}, "throttle": {throttle}}}"#
        )
    }

    /// Half throttle straight for 1 s at 2 m/s full speed: 1 m along x; the frames come in
    /// record order with their images and timestamps.
    #[test]
    fn straight_records_move_the_pose_by_speed_times_time() {
        let lines: Vec<String> = (0..11)
            .map(|i| line(i, 1000 + 100 * i as u64, 0.0, 0.5))
            .collect();
        let dir = tub(&lines);
        let origin = ORIGIN;
        let mut s = TubSource::open(dir.path(), origin, &calibration()).unwrap();
        let last = s.frames().last().unwrap().pose;
        assert!(
            (last.x_m - 1.0).abs() < 1e-9 && last.y_m.abs() < 1e-12,
            "{last:?}"
        );
        let first = s.next_frame().unwrap().unwrap();
        assert_eq!((first.pose, first.captured_ms), (origin, 1000));
        assert_eq!(first.image, JPEG);
        let mut n = 1;
        while s.next_frame().unwrap().is_some() {
            n += 1;
        }
        assert_eq!(n, 11);
    }

    /// Positive Donkey steering turns right (negative yaw); the `user/angle` spelling reads
    /// the same; a pause of more than a second is not integrated.
    #[test]
    fn steering_sign_aliases_and_pauses() {
        let right = [line(0, 0, 1.0, 1.0), line(1, 500, 1.0, 1.0)];
        let s = TubSource::open(tub(&right).path(), ORIGIN, &calibration()).unwrap();
        assert!(s.frames()[1].pose.yaw_rad < 0.0 && s.frames()[1].pose.y_m < 0.0);
        let old = [
            r#"{"_timestamp_ms": 0, "cam/image_array": "0_cam.jpg", "user/angle": 1.0, "user/throttle": 1.0}"#.to_string(),
            r#"{"_timestamp_ms": 500, "cam/image_array": "1_cam.jpg", "user/angle": 1.0, "user/throttle": 1.0}"#.to_string(),
        ];
        let t = TubSource::open(tub(&old).path(), ORIGIN, &calibration()).unwrap();
        assert_eq!(t.frames()[1].pose, s.frames()[1].pose);
        let paused = [line(0, 0, 0.0, 1.0), line(1, 5000, 0.0, 1.0)];
        let p = TubSource::open(tub(&paused).path(), ORIGIN, &calibration()).unwrap();
        assert_eq!(p.frames()[1].pose, ORIGIN);
    }

    /// A missing image, a malformed line and a path in the image name are errors naming the
    /// line.
    #[test]
    fn broken_tubs_are_errors_naming_the_line() {
        let dir = tub(&[line(0, 0, 0.0, 0.0)]);
        std::fs::write(
            dir.path().join("records.jsonl"),
            format!("{}\n{}", line(0, 0, 0.0, 0.0), line(1, 50, 0.0, 0.0)),
        )
        .unwrap();
        let e = TubSource::open(dir.path(), ORIGIN, &calibration()).unwrap_err();
        assert!(
            e.to_string().contains("line 2") && e.to_string().contains("no such image"),
            "{e}"
        );
        std::fs::write(dir.path().join("records.jsonl"), "{\"steering\": 0}").unwrap();
        let e = TubSource::open(dir.path(), ORIGIN, &calibration()).unwrap_err();
        assert!(e.to_string().contains("line 1"), "{e}");
        let escape =
            r#"{"_timestamp_ms": 0, "cam/image_array": "../x.jpg", "steering": 0, "throttle": 0}"#;
        std::fs::write(dir.path().join("records.jsonl"), escape).unwrap();
        let e = TubSource::open(dir.path(), ORIGIN, &calibration()).unwrap_err();
        assert!(e.to_string().contains("plain file name"), "{e}");
    }
}

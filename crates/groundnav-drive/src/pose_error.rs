//! How far the server's pose estimate was from the truth, per metre driven.
//!
//! For every answered frame, the pose the server mapped and planned on — its `pose_estimate`
//! when it sent one (the frame's pose came from commands or none), else the pose the car sent
//! (the server used it as it is) — is compared with the car's true pose at that frame. The
//! errors are divided by the true distance driven up to the frame.

use super::link::Record;
use serde::Serialize;
use std::collections::HashMap;

/// Distance driven before a frame's error counts in [`PoseError::max_pct`], metres (errors
/// over the first few centimetres say nothing per metre).
pub const MIN_DISTANCE_M: f64 = 1.0;

/// The server's pose error over a drive.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PoseError {
    /// Answered frames compared.
    pub frames: usize,
    /// Frames whose command carried the server's own estimate.
    pub frames_estimated: usize,
    /// True distance driven to the last compared frame, metres.
    pub distance_m: f64,
    /// Position error at the last compared frame, metres.
    pub final_m: f64,
    /// [`PoseError::final_m`] over [`PoseError::distance_m`], percent.
    pub final_pct: f64,
    /// Largest position error at any frame, metres.
    pub max_m: f64,
    /// Largest error over the distance driven so far, percent, among frames after
    /// [`MIN_DISTANCE_M`] (`None` for shorter drives).
    pub max_pct: Option<f64>,
    /// Heading error at the last compared frame, radians (absolute).
    pub final_yaw_rad: f64,
    /// Mean [`groundnav_protocol::Command::pose_quality`] of the estimated frames.
    pub mean_quality: Option<f64>,
}

/// The pose error of a drive's record (`None` when no frame was answered).
pub fn pose_error(record: &Record) -> Option<PoseError> {
    // The true distance driven up to each frame, from the sub-step path.
    let mut driven = Vec::with_capacity(record.steps.len());
    let (mut d, mut i) = (0.0, 0usize);
    for step in &record.steps {
        while i + 1 < record.path.len() && record.path[i + 1].t_s <= step.t_s + 1e-9 {
            let (a, b) = (&record.path[i], &record.path[i + 1]);
            d += (b.x_m - a.x_m).hypot(b.y_m - a.y_m);
            i += 1;
        }
        driven.push(d);
    }
    let by_capture: HashMap<u64, usize> = record
        .steps
        .iter()
        .enumerate()
        .map(|(i, s)| (s.captured_ms, i))
        .collect();
    let mut out = PoseError {
        frames: 0,
        frames_estimated: 0,
        distance_m: 0.0,
        final_m: 0.0,
        final_pct: 0.0,
        max_m: 0.0,
        max_pct: None,
        final_yaw_rad: 0.0,
        mean_quality: None,
    };
    let mut quality_sum = 0.0;
    let mut last_index = None;
    for c in &record.commands {
        let Some(&index) = c.captured_ms.and_then(|ms| by_capture.get(&ms)) else {
            continue;
        };
        let step = &record.steps[index];
        let used = c.pose_estimate.unwrap_or(step.odometry);
        if c.pose_estimate.is_some() {
            out.frames_estimated += 1;
            quality_sum += c.pose_quality.unwrap_or(0.0);
        }
        let err = (used[0] - step.truth[0]).hypot(used[1] - step.truth[1]);
        out.frames += 1;
        out.max_m = out.max_m.max(err);
        if driven[index] >= MIN_DISTANCE_M {
            let pct = 100.0 * err / driven[index];
            out.max_pct = Some(out.max_pct.map_or(pct, |m: f64| m.max(pct)));
        }
        if last_index.is_none_or(|l| index >= l) {
            last_index = Some(index);
            out.final_m = err;
            out.distance_m = driven[index];
            let dyaw = (used[2] - step.truth[2]).rem_euclid(std::f64::consts::TAU);
            out.final_yaw_rad = dyaw.min(std::f64::consts::TAU - dyaw);
        }
    }
    if out.frames == 0 {
        return None;
    }
    out.final_pct = 100.0 * out.final_m / out.distance_m.max(1e-9);
    out.mean_quality =
        (out.frames_estimated > 0).then(|| quality_sum / out.frames_estimated as f64);
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::car::Control;
    use crate::link::{ObservedCommand, PathPoint, StepRecord};
    use groundnav_protocol::Reason;

    fn step(frame: u64, x: f64, odo_x: f64) -> StepRecord {
        StepRecord {
            frame,
            t_s: frame as f64,
            real_ms: 0.0,
            truth: [x, 0.0, 0.0],
            odometry: [odo_x, 0.0, 0.0],
            control: Control::STOP,
            decided_by: "command".into(),
            collisions: 0,
            camera_pan_rad: 0.0,
            captured_ms: 100 + frame,
        }
    }

    fn answer(captured_ms: u64, estimate: Option<f64>) -> ObservedCommand {
        ObservedCommand {
            real_ms: 0.0,
            frames: 0,
            seq: captured_ms,
            stop: false,
            reason: Reason::Tracking,
            goals_reached: vec![],
            next_goal: None,
            latency_ms: None,
            server_ms: 0.0,
            captured_ms: Some(captured_ms),
            pose_estimate: estimate.map(|x| [x, 0.0, 0.0]),
            pose_quality: estimate.map(|_| 0.5),
        }
    }

    /// A car driving 1 m per frame along x: the server's estimate (when sent) or else the
    /// car's pose, compared at the frame each command answers.
    #[test]
    fn errors_per_metre_at_the_answered_frames() {
        let mut record = Record::default();
        for f in 0..4 {
            record.steps.push(step(f, f as f64, f as f64 * 1.1));
            record.path.push(PathPoint {
                t_s: f as f64,
                x_m: f as f64,
                y_m: 0.0,
                yaw_rad: 0.0,
            });
        }
        // Frame 1 answered without an estimate (the car's 1.1 used: 0.1 m off after 1 m);
        // frames 2 and 3 with estimates 0.05 and 0.06 m off; an unknown capture is skipped.
        record.commands = vec![
            answer(101, None),
            answer(102, Some(2.05)),
            answer(103, Some(2.94)),
            answer(999, Some(50.0)),
        ];
        let e = pose_error(&record).unwrap();
        assert_eq!((e.frames, e.frames_estimated), (3, 2));
        assert!((e.distance_m - 3.0).abs() < 1e-12);
        assert!((e.final_m - 0.06).abs() < 1e-9);
        assert!((e.final_pct - 2.0).abs() < 1e-6);
        assert!((e.max_m - 0.1).abs() < 1e-9);
        assert!((e.max_pct.unwrap() - 10.0).abs() < 1e-6, "{e:?}");
        assert_eq!(e.mean_quality, Some(0.5));
        assert!(pose_error(&Record::default()).is_none());
    }
}

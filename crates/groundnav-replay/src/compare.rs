//! [`replay`]: a recording's frames through a [`Pipeline`], in order, each answer compared
//! with the recorded command and each mask with the recorded mask.
//!
//! A frame is stepped when the recording holds the server's command for it, except a stop
//! `overloaded` (the server answered without looking at the frame). Frames without a command
//! (the server never answered them) are skipped, as the server's session never saw them.

use crate::pipeline::Pipeline;
use groundnav_nav::Answer;
use groundnav_protocol::{Command, Reason};
use groundnav_record::{RecordedFrame, Recording};
use serde::Serialize;

/// How close a replay must come to pass. [`ReplayTolerance::default`]: exactly.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReplayTolerance {
    /// Largest difference of steering (radians), speed (m/s) and camera pan (radians) between
    /// a replayed and a recorded command that still counts as the same (default 0: equal).
    pub command: f64,
    /// Smallest IoU of a replayed mask with the recorded one that still passes (default 1:
    /// identical).
    pub min_mask_iou: f64,
}

impl Default for ReplayTolerance {
    fn default() -> Self {
        Self {
            command: 0.0,
            min_mask_iou: 1.0,
        }
    }
}

/// The command the server would send for `answer` to frame `seq` (the transport's own
/// fields, drops, timing and the map, left empty).
pub fn answer_command(answer: &Answer, seq: u64) -> Command {
    Command {
        seq,
        steering_rad: answer.steering_rad,
        speed_m_s: answer.speed_m_s,
        stop: answer.stop,
        reason: answer.reason,
        goals_reached: answer.goals_reached.clone(),
        next_goal: answer.next_goal.clone(),
        plan_version: answer.plan_version,
        frames_dropped: 0,
        server_ms: 0.0,
        captured_ms: None,
        camera_pan_rad: answer.camera_pan_rad,
        map: None,
        pose_estimate: None,
        pose_quality: None,
    }
}

/// Whether two commands say the same: steering, speed and camera pan within `tol`, and the
/// same stop, reason, goals reached, next goal and plan version (the transport's fields, seq,
/// drops, timings, echo and map, are not compared).
pub fn same_command(a: &Command, b: &Command, tol: f64) -> bool {
    let near = |x: f64, y: f64| x == y || (x - y).abs() <= tol;
    let pan = match (a.camera_pan_rad, b.camera_pan_rad) {
        (Some(x), Some(y)) => near(x, y),
        (x, y) => x == y,
    };
    near(a.steering_rad, b.steering_rad)
        && near(a.speed_m_s, b.speed_m_s)
        && pan
        && (a.stop, a.reason, a.plan_version) == (b.stop, b.reason, b.plan_version)
        && a.goals_reached == b.goals_reached
        && a.next_goal == b.next_goal
}

/// One frame of a replay.
#[derive(Debug, Clone, Serialize)]
pub struct FrameReplay {
    /// The frame's seq.
    pub seq: u64,
    /// Why it was not stepped, if it was not.
    pub skipped: Option<&'static str>,
    /// The recorded command (without its map).
    pub recorded: Option<Command>,
    /// The replayed answer, as a command.
    pub replayed: Option<Command>,
    /// Whether they are the same command (within the tolerance); `None` when not compared.
    pub same_command: Option<bool>,
    /// IoU of the replayed floor mask with the recorded one (`None`: no recorded mask).
    pub mask_iou: Option<f64>,
    /// What went wrong with the frame, if anything (a failed step, an unreadable mask).
    pub error: Option<String>,
}

/// What a replay found.
#[derive(Debug, Clone, Serialize)]
pub struct ReplayReport {
    /// Frames in the recording.
    pub frames: usize,
    /// Frames stepped through the pipeline.
    pub stepped: usize,
    /// Commands compared.
    pub commands_compared: usize,
    /// Commands that differ.
    pub commands_differing: usize,
    /// The seq of the first frame whose command differs.
    pub first_differing_seq: Option<u64>,
    /// Masks compared.
    pub masks_compared: usize,
    /// Masks below the tolerance's IoU.
    pub masks_below: usize,
    /// Smallest mask IoU.
    pub mask_iou_min: Option<f64>,
    /// Mean mask IoU.
    pub mask_iou_mean: Option<f64>,
    /// The tolerance the replay was judged by.
    pub tolerance: ReplayTolerance,
    /// Every frame.
    pub per_frame: Vec<FrameReplay>,
}

impl ReplayReport {
    /// True when every compared command is the same and every mask within the tolerance,
    /// and at least one frame was compared.
    pub fn passed(&self) -> bool {
        self.commands_compared > 0 && self.commands_differing == 0 && self.masks_below == 0
    }
}

/// IoU of two floor masks of the same size (1 when both are empty); `None` when the sizes
/// differ.
pub fn mask_iou(a: &[bool], b: &[bool]) -> Option<f64> {
    if a.len() != b.len() {
        return None;
    }
    let (mut both, mut either) = (0usize, 0usize);
    for (&x, &y) in a.iter().zip(b) {
        both += (x && y) as usize;
        either += (x || y) as usize;
    }
    Some(if either == 0 {
        1.0
    } else {
        both as f64 / either as f64
    })
}

/// The recorded mask as flags (grey above 127 = floor) with its size.
fn recorded_mask(png: &[u8]) -> Result<(u32, u32, Vec<bool>), String> {
    let img = image::load_from_memory(png)
        .map_err(|e| format!("recorded mask: {e}"))?
        .to_luma8();
    let (w, h) = img.dimensions();
    Ok((w, h, img.pixels().map(|p| p[0] > 127).collect()))
}

fn replay_frame(f: &RecordedFrame, pipeline: &mut Pipeline, tol: &ReplayTolerance) -> FrameReplay {
    let recorded = f.command.as_ref().map(|c| Command {
        map: None,
        ..c.clone()
    });
    let mut out = FrameReplay {
        seq: f.header.seq,
        skipped: None,
        recorded,
        replayed: None,
        same_command: None,
        mask_iou: None,
        error: None,
    };
    match &out.recorded {
        None => {
            out.skipped = Some("no recorded command");
            return out;
        }
        Some(c) if c.reason == Reason::Overloaded => {
            out.skipped = Some("the server was overloaded");
            return out;
        }
        Some(_) => {}
    }
    let step = match pipeline.step(&f.header, &f.image) {
        Ok(s) => s,
        Err(e) => {
            out.error = Some(e.to_string());
            out.same_command = Some(false);
            return out;
        }
    };
    let replayed = answer_command(&step.answer, f.header.seq);
    out.same_command = out
        .recorded
        .as_ref()
        .map(|r| same_command(r, &replayed, tol.command));
    out.replayed = Some(replayed);
    if let Some(png) = &f.mask_png {
        match recorded_mask(png) {
            Ok((w, h, m)) if (w, h) == (step.width, step.height) => {
                out.mask_iou = mask_iou(&m, &step.floor);
            }
            Ok((w, h, _)) => {
                out.mask_iou = Some(0.0);
                out.error = Some(format!(
                    "recorded mask {w}x{h}, replayed {}x{}",
                    step.width, step.height
                ));
            }
            Err(e) => {
                out.mask_iou = Some(0.0);
                out.error = Some(e);
            }
        }
    }
    out
}

/// Replays `recording` through `pipeline` (a fresh one, made from the recording's hello) and
/// judges it by `tolerance`.
pub fn replay(
    recording: &Recording,
    pipeline: &mut Pipeline,
    tolerance: ReplayTolerance,
) -> ReplayReport {
    let per_frame: Vec<FrameReplay> = recording
        .frames
        .iter()
        .map(|f| replay_frame(f, pipeline, &tolerance))
        .collect();
    let compared: Vec<&FrameReplay> = per_frame
        .iter()
        .filter(|f| f.same_command.is_some())
        .collect();
    let differing: Vec<&&FrameReplay> = compared
        .iter()
        .filter(|f| f.same_command == Some(false))
        .collect();
    let ious: Vec<f64> = per_frame.iter().filter_map(|f| f.mask_iou).collect();
    ReplayReport {
        frames: per_frame.len(),
        stepped: per_frame.iter().filter(|f| f.replayed.is_some()).count(),
        commands_compared: compared.len(),
        commands_differing: differing.len(),
        first_differing_seq: differing.first().map(|f| f.seq),
        masks_compared: ious.len(),
        masks_below: ious.iter().filter(|&&v| v < tolerance.min_mask_iou).count(),
        mask_iou_min: ious.iter().copied().reduce(f64::min),
        mask_iou_mean: (!ious.is_empty()).then(|| ious.iter().sum::<f64>() / ious.len() as f64),
        tolerance,
        per_frame,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iou_counts_the_shared_floor() {
        let a = [true, true, false, false];
        let b = [true, false, true, false];
        assert_eq!(mask_iou(&a, &b), Some(1.0 / 3.0));
        assert_eq!(mask_iou(&[false; 3], &[false; 3]), Some(1.0));
        assert_eq!(mask_iou(&a, &[true]), None);
    }

    #[test]
    fn commands_match_within_the_tolerance_only() {
        let a = Command {
            seq: 3,
            steering_rad: 0.1,
            speed_m_s: 0.25,
            stop: false,
            reason: Reason::Tracking,
            goals_reached: vec!["g1".into()],
            next_goal: Some("g2".into()),
            plan_version: 3,
            frames_dropped: 0,
            server_ms: 10.0,
            captured_ms: Some(7),
            camera_pan_rad: None,
            map: None,
            pose_estimate: None,
            pose_quality: None,
        };
        let mut b = Command {
            server_ms: 99.0,
            frames_dropped: 2,
            ..a.clone()
        };
        assert!(
            same_command(&a, &b, 0.0),
            "timings and drops are not compared"
        );
        b.steering_rad += 1e-12;
        assert!(!same_command(&a, &b, 0.0));
        assert!(same_command(&a, &b, 1e-9));
        let c = Command {
            reason: Reason::Replanned,
            ..a.clone()
        };
        assert!(!same_command(&a, &c, 1.0));
        let d = Command {
            camera_pan_rad: Some(0.0),
            ..a.clone()
        };
        assert!(!same_command(&a, &d, 1.0));
    }
}

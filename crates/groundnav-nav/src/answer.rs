//! What the session answers to a frame ([`Answer`]) and the time its stages took
//! ([`StageTimings`]).

use groundnav_protocol::Reason;

/// Milliseconds spent in the session's stages for one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimings {
    /// Observation, fusion and the planning world, ms.
    pub map: f64,
    /// Planning (0 when the plan was kept), ms.
    pub plan: f64,
    /// The tracker's decision, ms.
    pub control: f64,
}

/// The session's answer to one frame (the command without the transport's fields).
#[derive(Debug, Clone, PartialEq)]
pub struct Answer {
    /// Steering angle, radians, positive turns left (towards +yaw).
    pub steering_rad: f64,
    /// Speed, metres per second (0 when `stop`; negative when backing off).
    pub speed_m_s: f64,
    /// Stop now.
    pub stop: bool,
    /// Why the answer is what it is.
    pub reason: Reason,
    /// Regions of the mission reached so far, in order.
    pub goals_reached: Vec<String>,
    /// The region the plan heads for next.
    pub next_goal: Option<String>,
    /// Plans made so far.
    pub plan_version: u64,
    /// Stage times.
    pub timings: StageTimings,
    /// The far obstacles were forgotten to answer this frame
    /// ([`crate::SessionConfig::map_clear_beyond_m`]).
    pub map_cleared: bool,
    /// Map cells remembered as contacts while answering this frame
    /// ([`crate::SessionConfig::remember_contacts`]).
    pub contact_cells_added: u64,
    /// This frame's plan goes only part of the way: nothing satisfied the whole mission
    /// ([`crate::SessionConfig::partial_plans`]).
    pub partial_plan: bool,
    /// This frame's plan only brings the car nearer the goals it has not reached: nothing
    /// satisfied the mission ([`crate::SessionConfig::approach_closed_goals`]).
    pub approach_plan: bool,
    /// Where the camera should look, radians from the car's heading, positive to the left
    /// ([`crate::pan_toward_path`]); `None` for a fixed camera (the hello declared no pan
    /// servo).
    pub camera_pan_rad: Option<f64>,
}

impl Answer {
    /// A command to move: `steering_rad` at `speed_m_s` for `reason`, with the mission's
    /// progress so far; the per-frame flags are false and the camera pan is unset.
    pub(crate) fn moving(
        steering_rad: f64,
        speed_m_s: f64,
        reason: Reason,
        progress: Progress,
        timings: StageTimings,
    ) -> Self {
        Self {
            steering_rad,
            speed_m_s,
            stop: false,
            reason,
            goals_reached: progress.goals_reached,
            next_goal: progress.next_goal,
            plan_version: progress.plan_version,
            timings,
            map_cleared: false,
            contact_cells_added: 0,
            partial_plan: false,
            approach_plan: false,
            camera_pan_rad: None,
        }
    }

    /// A stop for `reason`, with the mission's progress so far; a pan-mounted camera
    /// (`panned`) is told to look straight ahead.
    pub(crate) fn stopped(
        reason: Reason,
        progress: Progress,
        timings: StageTimings,
        panned: bool,
    ) -> Self {
        Self {
            stop: true,
            camera_pan_rad: panned.then_some(0.0),
            ..Self::moving(0.0, 0.0, reason, progress, timings)
        }
    }
}

/// The mission's progress an answer reports.
#[derive(Debug, Clone, Default)]
pub(crate) struct Progress {
    /// Regions reached so far, in order.
    pub goals_reached: Vec<String>,
    /// The region the plan heads for next.
    pub next_goal: Option<String>,
    /// Plans made so far.
    pub plan_version: u64,
}

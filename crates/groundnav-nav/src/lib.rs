//! The navigation session of groundnav: one car's floor masks and poses in, commands out.
//! No network and no runtime: the server's stream route and the simulated drive call it.
//!
//! A session is made from a checked hello ([`validate_hello`] gives the [`Setup`]) and a
//! [`SessionConfig`]. Per frame ([`Session::step`], [`Session::step_looking`]):
//!
//! 0. **Pose** ([`pose_estimate`], [`Session::estimate_pose`]): the car's pose, or, when it
//!    is dead-reckoned from commands or absent, the session's fusion of it with the floor's
//!    visual odometry.
//! 1. **Perception** ([`perception`]): the floor mask's columns into free floor and obstacles'
//!    feet (flat-floor inverse perspective), overhangs seen by motion parallax mapped at their
//!    distance.
//! 2. **Map** ([`memory`]): the observation fused at the frame's pose (turned by the camera's
//!    pan) into the session's bounded log-odds map; the car's own cell fused as free; the
//!    contacts the car came too close to kept occupied.
//! 3. **World** ([`world`]): occupied cells inflated into the planner's layers, relieved
//!    around a car that already stands too close.
//! 4. **Mission** ([`progress`]): the automaton run along the car's motion, regions reached.
//! 5. **Decision** ([`decide`]): stop `done` when staying satisfies the mission
//!    (`[]<>s && <>g1 && <>g2 && <>g3 && []!obs`: every goal visited, and back in `s`);
//!    replan when needed ([`planning`]); the tracker's command for one period of
//!    [`SessionConfig::period_s`] (pure pursuit over the bicycle model's candidate steering
//!    angles, motions rejected at any point nearer than the car's radius to an occupied
//!    cell's square); steering in radians, positive turns left.
//! 6. **Recovery** ([`recovery`]): while the answer is `no_path`, the strategies of
//!    [`Recovery::chain`] in order (without the margin; forgetting far obstacles; a partial
//!    plan; an approach plan); none left: a stop with reason `no_path`.
//! 7. **Manoeuvres** ([`manoeuvre`]): when every motion is too close to a mapped obstacle,
//!    back off, creep away, or stop `blocked`.
//! 8. **Camera** ([`pan`]): with a pan servo, where to point the camera along the plan.
//!
//! The measurements behind the defaults are in `docs/experiments/drive-tuning.md`; the design
//! in `docs/design.md`.
#![warn(missing_docs)]

mod answer;
mod config;
pub mod decide;
mod geometry;
mod hello;
pub mod manoeuvre;
pub mod memory;
pub mod pan;
pub mod perception;
pub mod planning;
pub mod pose_calibration;
pub mod pose_estimate;
pub mod pose_fusion;
pub mod progress;
pub mod recovery;
mod session;
mod view;
pub mod world;

#[cfg(test)]
mod tests;

pub use answer::{Answer, StageTimings};
pub use config::{
    APPROACH_MIN_GAIN_M, BACK_OFF_HISTORY, DEFAULT_MAP_DECAY_PER_FRAME, DEFAULT_MAP_FAR_WEIGHT,
    DEFAULT_OVERHANG_MIN_FACTOR, PARALLAX_BASELINE_M, REPEAT_BACK_OFF_M, REPEAT_BACK_OFF_RAD,
    SessionConfig, SettingError,
};
pub use hello::{
    HelloError, HelloLimits, OBS, Setup, camera_spec, default_vehicle, lens_distortion,
    validate as validate_hello,
};
pub use pan::pan_toward_path;
pub use recovery::Recovery;
pub use session::Session;

//! The work the server does on one `/v1/stream` frame, in one place for every caller: the
//! server's stream route, `groundnav replay` and the drive harness's shadow session call
//! the same functions, so what a replay reproduces is what the server runs.
//!
//! - [`models`]: the segmentation models in service ([`ModelStore`], reloadable) and one
//!   generation of them ([`models::LoadedModels`], with reusable segmenters);
//! - [`frame`]: a frame's image decoded and segmented ([`frame::perceive`]), then the
//!   navigation session stepped with its pose and camera pan ([`frame::Perceived::step`]),
//!   and the hello limits a session is opened with ([`frame::hello_limits`]);
//! - [`plane`]: the plane cue of a frame from the frame before it ([`plane::plane_evidence`]),
//!   for the segmentation to fuse.
//! - [`room`]: what a session learns of the room's colours from the frames it has seen
//!   ([`room::RoomLearner`]), blended into the next frames' cuts ([`frame::perceive_with`]).
#![warn(missing_docs)]

pub mod frame;
pub mod models;
pub mod plane;
pub mod room;

pub use frame::{
    FrameError, Perceived, PlaneContext, Stepped, hello_limits, perceive, perceive_with,
};
pub use models::{ModelSource, ModelStore};
pub use plane::PlaneMemory;
pub use room::{RoomLearner, RoomLearning};

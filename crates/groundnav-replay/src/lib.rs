//! Recordings replayed through today's pipeline.
//!
//! - [`pipeline`]: the server's `/v1/stream` work on one frame, in process ([`Pipeline`]:
//!   decode, segment, the navigation session's step), fed frames in order;
//! - [`compare`]: a recording ([`groundnav_record::Recording`]) through a pipeline made from
//!   its hello ([`replay`]), each answer compared with the recorded command (equal, or within
//!   a tolerance) and each floor mask with the recorded one (IoU).
//!
//! `groundnav replay FILE.mcap` is the command; the drive harness also runs a [`Pipeline`]
//! beside its server to record the masks, maps and plans the server does not send.
#![warn(missing_docs)]

pub mod compare;
pub mod pipeline;

pub use compare::{ReplayReport, ReplayTolerance, replay};
pub use pipeline::{Pipeline, PipelineError, Step, embedded_models, load_models};

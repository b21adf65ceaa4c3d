//! Depth from a frame pair, the floor geometry and the occupancy map of groundnav.
//!
//! - [`flow`]: Farneback dense optical flow, faithful to OpenCV's `calcOpticalFlowFarneback`.
//! - [`motion`]: the camera motion between the two frames.
//! - [`texture`]: the structure tensor measure of texture.
//! - [`triangulation`]: depth from flow with a known motion, validity and confidence.
//! - [`floor_geometry`]: inverse perspective, the flat-floor flow prior, floor-boundary distances.
//! - [`photometric`]: the warped photometric residual of a flow.
//! - [`pair`]: the whole depth computation for one frame pair.
//! - [`eval`]: depth metrics against ground truth.
//! - [`mapping`]: occupancy grids from frames, fused over poses with bounded log-odds.
//! - [`evidence`]: the map's update rule: range-weighted hits and misses, decay to unknown.
//! - [`parallax`]: how high a floor-boundary point is, from its estimates in two frames.
//! - [`pictures`]: coloured depth and validity pictures.
//! - [`visual_odometry`]: the camera's planar motion between two frames, from the floor.
//! - [`floor_homography`]: the floor's homography between two frames, the warp by it.
//! - [`plane_cue`]: which pixels follow the floor's homography (floor) and which break it.
//!
//! The images are [`groundnav_core::Plane`]s (single-channel `f32`).
#![warn(missing_docs)]

pub mod eval;
pub mod evidence;
pub mod floor_geometry;
pub mod floor_homography;
pub mod flow;
pub mod mapping;
pub mod motion;
pub mod pair;
pub mod parallax;
pub mod photometric;
pub mod pictures;
pub mod plane_cue;
pub mod texture;
pub mod triangulation;
pub mod visual_odometry;

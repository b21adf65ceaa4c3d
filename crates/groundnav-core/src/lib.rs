//! Shared types of groundnav.
//!
//! - [`camera`]: the pinhole camera of the car (intrinsics in pixels, height in metres, pitch in
//!   radians) and the floor-plane geometry that every stage agrees on, with [`lens`]: the
//!   radial–tangential and fisheye distortion models it undoes when it back-projects.
//! - [`grid`]: occupancy grids (free / occupied / unknown cells of a fixed size in metres), the
//!   form in which the mapper writes maps and the planner reads them.
//! - [`ros_map`]: those grids in ROS's conventions (`nav_msgs/OccupancyGrid` values and
//!   order, map_server's YAML + PGM).
//! - [`dataset`]: the scene folder format of `DATASET.md`: reading, writing, checking.
//! - [`image_io`]: image decoding with explicit size and allocation limits.
//! - [`Deadline`]: when long work stops early (polled by the search, the flow and the cuts).
//! - [`rng`]: the project's one seeded generator (xoshiro256** seeded by SplitMix64).
//! - [`Plane`]: the single-channel `f32` image of the segmentation's filters and the optical
//!   flow.
#![warn(missing_docs)]

pub mod camera;
pub mod dataset;
pub mod deadline;
pub mod grid;
pub mod image_io;
pub mod lens;
mod plane;
pub mod rng;
pub mod ros_map;

pub use deadline::Deadline;
pub use plane::Plane;

//! groundnav: perception and planning for small indoor robot cars.
//!
//! The library behind the `groundnav` command. The pipeline's stages live in the workspace's
//! crates, re-exported here:
//! - [`core`]: camera model, occupancy grids, the dataset format, safe image decoding;
//! - [`sim`]: the indoor scene simulator with exact ground truth.
//!
//! The closed-loop simulated drive behind `sim drive` and `eval-drive` is the
//! `groundnav-drive` crate.
#![warn(missing_docs)]

pub mod cli;

pub use groundnav_core as core;
pub use groundnav_sim as sim;

//! Tracking: turning a lasso plan into control inputs, one per period, and the simulated
//! trajectory of the car.
//!
//! [`TrackPlan`] is the plan as a polyline (prefix, then the cycle `cycles` times) with *gates*:
//! where the plan's automaton state changes in a cell that lies in regions, the car must itself
//! be inside those regions before it may go on (a path that only grazes a region's corner would
//! otherwise be cut by the car). A gate's aim point is the deepest cell of the region near the
//! path's entry cell.
//!
//! [`track`] is a pure-pursuit controller over a finite set of inputs: each period it aims at
//! the first path vertex at least `lookahead` away (or at the next unpassed gate's aim point),
//! simulates every candidate input for one period with the vehicle model, rejects candidates
//! whose motion passes through an impassable cell (or leaves the map), penalises ending within
//! the safety margin, and takes the one ending nearest the aim point (ties: smallest heading
//! error) among those after which a half turn at full lock, left or right, is still free (the
//! speed is constant, so the car must always keep a way out); if none keeps one, the best
//! collision-free candidate is taken. Optional
//! seeded Gaussian noise perturbs the executed pose, not the chosen inputs.

mod noise;
mod tracker;
mod vehicle;

pub use noise::SeededNoise;
pub use tracker::{
    Control, Decision, Gate, Sample, Stepper, TrackError, TrackPlan, TrackProgress, TrackerParams,
    Trajectory, track, wrap_angle,
};
pub use vehicle::{Kinematics, Pose, Vehicle};

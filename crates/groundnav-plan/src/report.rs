//! Running a whole scenario: translate the mission, search the product, track the plan, and
//! measure what the *trajectory* did.

use crate::control::{Pose, TrackError, TrackPlan, TrackerParams, Trajectory, Vehicle, track};
use crate::mission::{Mission, MissionError};
use crate::search::{Plan, Planner, SearchError};
use crate::world::{Scenario, World};
use serde::Serialize;
use std::time::Instant;
use thiserror::Error;

/// Why a scenario cannot be run.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum RunError {
    /// The mission cannot be planned.
    #[error(transparent)]
    Mission(#[from] MissionError),
    /// The plan cannot be tracked.
    #[error(transparent)]
    Track(#[from] TrackError),
}

/// Options of [`run_scenario`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunParams {
    /// How many times the cycle is tracked after the prefix (at least 1).
    pub cycles: usize,
    /// Tracker settings.
    pub tracker: TrackerParams,
    /// A vehicle model replacing the scenario's.
    pub vehicle: Option<Vehicle>,
}

impl Default for RunParams {
    fn default() -> Self {
        Self {
            cycles: 1,
            tracker: TrackerParams::default(),
            vehicle: None,
        }
    }
}

/// Wall-clock time of each stage, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct StageTimings {
    /// Parsing and translation to a Büchi automaton.
    pub translate_ms: f64,
    /// Product search (prefix and cycle).
    pub search_ms: f64,
    /// Tracking simulation.
    pub track_ms: f64,
    /// All of the above.
    pub total_ms: f64,
}

/// The serialisable summary of a scenario run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScenarioReport {
    /// Scenario name.
    pub name: String,
    /// Mission formula as given.
    pub formula: String,
    /// States of the Büchi automaton.
    pub automaton_states: usize,
    /// Transitions of the Büchi automaton.
    pub automaton_edges: usize,
    /// Cells in the plan's prefix (start and accepting cell included).
    pub prefix_cells: usize,
    /// Cells in the plan's cycle.
    pub cycle_cells: usize,
    /// Length of the planned prefix, metres.
    pub prefix_length_m: f64,
    /// Length of the planned cycle, metres.
    pub cycle_length_m: f64,
    /// Length of the planned path tracked (prefix + cycles), metres.
    pub path_length_m: f64,
    /// Product nodes expanded.
    pub expansions: usize,
    /// Periods simulated.
    pub periods: usize,
    /// Length of the simulated trajectory, metres.
    pub trajectory_length_m: f64,
    /// Whether the tracker reached the end of the path with every gate passed.
    pub completed: bool,
    /// Regions entered by the trajectory's samples, in order (the start cell's regions first).
    pub regions_visited: Vec<String>,
    /// Trajectory samples inside an impassable cell (obstacle, non-ground, unknown).
    pub collisions: usize,
    /// Points along the trajectory (every 0.1 cell between samples) inside an impassable cell.
    pub collisions_between_samples: usize,
    /// Trajectory samples within the safety margin (blocked for planning, not impassable).
    pub samples_in_margin: usize,
    /// Stage timings.
    pub timings: StageTimings,
}

/// Everything a scenario run produced.
#[derive(Debug, Clone)]
pub struct ScenarioRun {
    /// The summary.
    pub report: ScenarioReport,
    /// The mission and its automaton.
    pub mission: Mission,
    /// The lasso plan.
    pub plan: Plan,
    /// The plan as tracked.
    pub track_plan: TrackPlan,
    /// The simulated trajectory and inputs.
    pub trajectory: Trajectory,
}

/// Runs `scenario` (translate, search, track) and measures the trajectory.
pub fn run_scenario(
    scenario: &Scenario,
    options: &RunParams,
    planner: &mut Planner,
) -> Result<ScenarioRun, RunError> {
    let t0 = Instant::now();
    let mission = Mission::parse(&scenario.formula)?;
    let t1 = Instant::now();
    let world = &scenario.world;
    let [sx, sy] = scenario.start_cells;
    let start_cell =
        world
            .cell_of(sx, sy)
            .ok_or(MissionError::Search(SearchError::StartBlocked {
                col: sx.max(0.0) as usize,
                row: 0,
                why: "outside the grid",
            }))?;
    let plan = mission.plan(planner, world, start_cell)?;
    let t2 = Instant::now();
    let track_plan = TrackPlan::from_plan(world, &plan, options.cycles.max(1));
    let mut kinematics = scenario.kinematics.clone();
    if let Some(v) = &options.vehicle {
        kinematics.vehicle = v.clone();
    }
    let [xm, ym] = world.to_metres(scenario.start_cells);
    let start = Pose {
        x_m: xm,
        y_m: ym,
        heading_rad: scenario.start_heading_rad,
    };
    let trajectory = track(world, &track_plan, start, &kinematics, &options.tracker)?;
    let t3 = Instant::now();
    let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
    let timings = StageTimings {
        translate_ms: ms(t0, t1),
        search_ms: ms(t1, t2),
        track_ms: ms(t2, t3),
        total_ms: ms(t0, t3),
    };
    let report = measure(
        scenario,
        &mission,
        &plan,
        &track_plan,
        &trajectory,
        timings,
        options.cycles.max(1),
    );
    Ok(ScenarioRun {
        report,
        mission,
        plan,
        track_plan,
        trajectory,
    })
}

/// Regions entered by the trajectory's samples, in order.
pub fn regions_visited(world: &World, trajectory: &Trajectory) -> Vec<String> {
    let mut out = Vec::new();
    let mut prev = 0u64;
    for s in &trajectory.samples {
        let [x, y] = world.from_metres([s.pose.x_m, s.pose.y_m]);
        let m = world.point_regions(x, y);
        out.extend(world.region_names(m & !prev));
        prev = m;
    }
    out
}

fn measure(
    scenario: &Scenario,
    mission: &Mission,
    plan: &Plan,
    track_plan: &TrackPlan,
    trajectory: &Trajectory,
    timings: StageTimings,
    cycles: usize,
) -> ScenarioReport {
    let world = &scenario.world;
    let mpc = world.metres_per_cell();
    let cells: Vec<[f64; 2]> = trajectory
        .samples
        .iter()
        .map(|s| world.from_metres([s.pose.x_m, s.pose.y_m]))
        .collect();
    let collisions = cells
        .iter()
        .filter(|p| world.point_impassable(p[0], p[1]))
        .count();
    let samples_in_margin = cells
        .iter()
        .filter(|p| world.point_blocked(p[0], p[1]) && !world.point_impassable(p[0], p[1]))
        .count();
    let mut between = 0;
    let mut length = 0.0;
    for w in cells.windows(2) {
        let d = ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
        length += d;
        let n = (d / 0.1).ceil() as usize;
        for k in 1..n {
            let t = k as f64 / n as f64;
            let (x, y) = (
                w[0][0] + t * (w[1][0] - w[0][0]),
                w[0][1] + t * (w[1][1] - w[0][1]),
            );
            if world.point_impassable(x, y) {
                between += 1;
            }
        }
    }
    let _ = track_plan;
    ScenarioReport {
        name: scenario.name.clone(),
        formula: scenario.formula.clone(),
        automaton_states: mission.automaton.num_states(),
        automaton_edges: mission.automaton.num_edges(),
        prefix_cells: plan.prefix.len(),
        cycle_cells: plan.cycle.len(),
        prefix_length_m: plan.prefix_cost_cells * mpc,
        cycle_length_m: plan.cycle_cost_cells * mpc,
        path_length_m: (plan.prefix_cost_cells + cycles as f64 * plan.cycle_cost_cells) * mpc,
        expansions: plan.expansions,
        periods: trajectory.controls.len(),
        trajectory_length_m: length * mpc,
        completed: trajectory.completed,
        regions_visited: regions_visited(world, trajectory),
        collisions,
        collisions_between_samples: between,
        samples_in_margin,
        timings,
    }
}

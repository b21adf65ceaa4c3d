//! The plan the car follows (`PlanState`) and how it is made: product A* over the planning
//! world and the mission's automaton, for the whole mission or, as a recovery, for part of it
//! or towards the goals not reached (`PlanGoal`).

use crate::config::APPROACH_MIN_GAIN_M;
use crate::progress::MissionProgress;
use groundnav_plan::control::{TrackPlan, TrackProgress};
use groundnav_plan::search::Planner;
use groundnav_plan::world::World;

/// What a plan is made for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum PlanGoal {
    /// The whole mission.
    Mission,
    /// The part of the mission the map allows ([`crate::SessionConfig::partial_plans`]).
    Part,
    /// The reachable cell nearest the goals not reached
    /// ([`crate::SessionConfig::approach_closed_goals`]).
    Approach,
}

/// The plan being followed.
pub(crate) struct Active {
    /// The path as the tracker follows it.
    pub track: TrackPlan,
    /// Flat cell index of every path vertex.
    pub cells: Vec<usize>,
    /// How far along it the car is.
    pub progress: TrackProgress,
    /// An approach plan: the whole mission is planned again every frame while it is followed.
    pub approach: bool,
}

/// The planner, its plan and its counters.
pub(crate) struct PlanState {
    /// The product-graph search (its buffers are reused between plans).
    pub planner: Planner,
    /// The plan followed, if any.
    pub active: Option<Active>,
    /// Plans made so far.
    pub version: u64,
    /// Plans made for part of the mission ([`PlanGoal::Part`]).
    pub partial_plans: u64,
    /// Approach plans made ([`PlanGoal::Approach`]).
    pub approach_plans: u64,
}

impl PlanState {
    /// No plan yet.
    pub fn new() -> Self {
        Self {
            planner: Planner::new(),
            active: None,
            version: 0,
            partial_plans: 0,
            approach_plans: 0,
        }
    }

    /// Plans for `goal` from the car's cell `start` on `world` (cells of `cell_m`) with the
    /// mission's run in `progress`; true when a plan was made (it becomes the active one),
    /// false when none exists (the active plan is dropped).
    pub fn replan(
        &mut self,
        world: &World,
        progress: &MissionProgress,
        start: (usize, usize),
        goal: PlanGoal,
        cell_m: f64,
    ) -> bool {
        let Some(run) = progress.run.as_ref() else {
            return false;
        };
        let states = run.started().then(|| run.states());
        let result = match goal {
            PlanGoal::Approach => {
                let target = progress.unreached_goal_cells(world);
                let approach = self.planner.plan_approach(
                    world,
                    run.automaton(),
                    start,
                    states,
                    &target,
                    APPROACH_MIN_GAIN_M / cell_m,
                );
                if approach.is_ok() {
                    self.approach_plans += 1;
                    tracing::debug!("no plan for the mission: an approach plan");
                }
                approach
            }
            PlanGoal::Part => {
                // Nothing satisfies the whole mission on this map (a goal closed off, perhaps by
                // a wall seen from afar that is not there): go as far as the map allows.
                let partial = self
                    .planner
                    .plan_progress(world, run.automaton(), start, states);
                if partial.is_ok() {
                    self.partial_plans += 1;
                    tracing::debug!("no plan for the whole mission: a partial plan");
                }
                partial
            }
            PlanGoal::Mission => match states {
                Some(states) => {
                    self.planner
                        .plan_from_states(world, run.automaton(), start, states)
                }
                None => self.planner.plan(world, run.automaton(), start),
            },
        };
        match result {
            Ok(plan) => {
                let track = TrackPlan::from_plan(world, &plan, 1);
                let cells = plan
                    .unrolled(1)
                    .iter()
                    .map(|s| world.index(s.col, s.row))
                    .collect();
                self.active = Some(Active {
                    track,
                    cells,
                    progress: TrackProgress::default(),
                    approach: goal == PlanGoal::Approach,
                });
                self.version += 1;
                true
            }
            Err(e) => {
                tracing::debug!(error = %e, "no plan from the car's cell");
                self.active = None;
                false
            }
        }
    }
}

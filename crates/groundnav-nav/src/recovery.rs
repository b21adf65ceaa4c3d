//! The recovery chain: what the session tries, in order, while a frame's answer is still
//! `no_path` ([`Recovery::chain`]).

use crate::answer::{Answer, StageTimings};
use crate::geometry::ms;
use crate::planning::PlanGoal;
use crate::{Session, SessionConfig};
use groundnav_protocol::{Pose, Reason};
use std::time::Instant;

/// One recovery from a frame with no plan for the mission.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Recovery {
    /// Plan on the collision layer alone (the car's radius and half a cell, without the
    /// margin), so that a gap or a goal only the margin closes stays reachable. Always tried.
    WithoutMargin,
    /// Forget the obstacles mapped farther than [`SessionConfig::map_clear_beyond_m`] from
    /// the car (phantoms of a boundary seen from afar may close the room off; the "clear the
    /// costmap" recovery of mobile-robot navigation) and plan again, margin first; declared
    /// obstacles stay, and so, with [`SessionConfig::map_clear_keep_seen_within_m`], do those
    /// once seen from near. Tried when that distance is set.
    ForgetFar,
    /// Plan for the part of the mission the map allows, margin first
    /// ([`SessionConfig::partial_plans`]).
    PartialPlan,
    /// Plan towards the goals not reached, margin first, to look at what closes them off
    /// from nearer ([`SessionConfig::approach_closed_goals`]).
    Approach,
}

impl Recovery {
    /// The recoveries `config` turns on, in the order they are tried.
    pub fn chain(config: &SessionConfig) -> Vec<Recovery> {
        let mut chain = vec![Recovery::WithoutMargin];
        if config.map_clear_beyond_m.is_some() {
            chain.push(Recovery::ForgetFar);
        }
        if config.partial_plans {
            chain.push(Recovery::PartialPlan);
        }
        if config.approach_closed_goals {
            chain.push(Recovery::Approach);
        }
        chain
    }
}

impl Session {
    /// Tries `recovery` after the `no_path` answer `first` at `pose`; the time spent building
    /// worlds and forgetting is added to `map_ms`. A recovery that cannot run leaves `first`.
    pub(crate) fn recover(
        &mut self,
        recovery: Recovery,
        pose: &Pose,
        first: Answer,
        map_ms: &mut f64,
    ) -> Answer {
        match recovery {
            Recovery::WithoutMargin => {
                // Deciding again does not step the mission run: the car has not moved since.
                self.decide_again(pose, true, PlanGoal::Mission, first, map_ms)
            }
            Recovery::ForgetFar => {
                let Some(radius) = self.config.map_clear_beyond_m else {
                    return first;
                };
                let t = Instant::now();
                let reset = self.memory.forget_far([pose.x_m, pose.y_m], radius);
                *map_ms += ms(t);
                if reset == 0 {
                    return first;
                }
                tracing::info!(
                    cells = reset,
                    radius_m = radius,
                    "no path: far obstacles forgotten"
                );
                self.memory.map_clears += 1;
                let mut answer = self.decide_margin_first(pose, PlanGoal::Mission, first, map_ms);
                answer.map_cleared = true;
                answer
            }
            Recovery::PartialPlan => self.decide_margin_first(pose, PlanGoal::Part, first, map_ms),
            Recovery::Approach => self.decide_margin_first(pose, PlanGoal::Approach, first, map_ms),
        }
    }

    /// Decides again for `goal` on the current map (after a `NoPath` answer `first`), `tight`
    /// as in [`Session::world`]; the world's time is added to `map_ms`, the stage times of
    /// both decisions are summed. `first` stands when the world cannot be built.
    fn decide_again(
        &mut self,
        pose: &Pose,
        tight: bool,
        goal: PlanGoal,
        first: Answer,
        map_ms: &mut f64,
    ) -> Answer {
        let t = Instant::now();
        let Ok(world) = self.world(pose, tight) else {
            return first;
        };
        *map_ms += ms(t);
        let retry = self.decide(&world, pose, goal);
        Answer {
            timings: StageTimings {
                plan: first.timings.plan + retry.timings.plan,
                control: first.timings.control + retry.timings.control,
                ..retry.timings
            },
            ..retry
        }
    }

    /// [`Session::decide_again`] with the planner's margin, then, still `NoPath`, without it.
    fn decide_margin_first(
        &mut self,
        pose: &Pose,
        goal: PlanGoal,
        first: Answer,
        map_ms: &mut f64,
    ) -> Answer {
        let answer = self.decide_again(pose, false, goal, first, map_ms);
        if answer.reason == Reason::NoPath {
            return self.decide_again(pose, true, goal, answer, map_ms);
        }
        answer
    }
}

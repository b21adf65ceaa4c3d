//! The decision for one frame (`Session::decide`): stop when the mission is done, replan
//! when needed, then the tracker's command, or a manoeuvre when every motion is too close.
//!
//! Replanning (product A* from the car's cell and the run's states, prefix plus one cycle,
//! reason `replanned`) happens when there is no plan, when the run's state changed (a goal
//! reached), when a cell of the rest of the path is now blocked, when the car is farther than
//! [`crate::SessionConfig::replan_off_path_m`] from the path, when the end of the path is
//! reached, and every frame while an approach plan is followed.

use crate::Session;
use crate::answer::{Answer, StageTimings};
use crate::geometry::ms;
use crate::planning::PlanGoal;
use groundnav_plan::control::Pose as PlanPose;
use groundnav_plan::world::World;
use groundnav_protocol::{Pose, Reason};
use std::time::Instant;

impl Session {
    /// The answer at `pose` on `world`, planning for `goal` when a plan is needed.
    pub(crate) fn decide(&mut self, world: &World, pose: &Pose, goal: PlanGoal) -> Answer {
        let mut timings = StageTimings::default();
        let point = world.from_metres([pose.x_m, pose.y_m]);
        let Some((col, row)) = world.cell_of(point[0], point[1]) else {
            self.progress.last_point = None;
            return self.stop_answer(Reason::OutsideArea);
        };
        let here = world.index(col, row);
        let obs_bit = self.progress.obs_bit();
        let masks = world.region_masks().to_vec();
        let mask_of = |i: usize| masks[i] & !obs_bit;
        let progressed = self.progress.advance(world, point, mask_of);
        self.progress.last_point = Some(point);
        let Some(run) = self.progress.run.as_ref() else {
            return self.stop_answer(Reason::NoPath);
        };
        if run.started() && run.can_stay(mask_of(here)) {
            self.plan.active = None;
            return self.stop(Reason::Done, None, timings);
        }
        let plan_pose = PlanPose {
            x_m: pose.x_m,
            y_m: pose.y_m,
            heading_rad: pose.yaw_rad,
        };
        if self.back_off.left > 0 {
            self.back_off.left -= 1;
            if let Some(answer) = self.back_off(world, plan_pose, timings) {
                return answer;
            }
            self.back_off.left = 0;
        }
        let blocked_ahead = self.plan.active.as_ref().is_some_and(|a| {
            a.cells[a.progress.vertex.min(a.cells.len())..]
                .iter()
                .any(|&c| world.blocked()[c])
        });
        let approaching = self.plan.active.as_ref().is_some_and(|a| a.approach);
        let mut replan = self.plan.active.is_none() || progressed || blocked_ahead || approaching;
        let mut replanned = false;
        let mut decision = None;
        for _ in 0..2 {
            if replan {
                let t = Instant::now();
                let ok =
                    self.plan
                        .replan(world, &self.progress, (col, row), goal, self.memory.cell_m);
                timings.plan += ms(t);
                if !ok {
                    return self.stop(Reason::NoPath, None, timings);
                }
                replanned = true;
            }
            let t = Instant::now();
            let Some(active) = self.plan.active.as_mut() else {
                break;
            };
            let d = self
                .stepper
                .decide(world, &active.track, &mut active.progress, plan_pose);
            timings.control += ms(t);
            let off = d.off_path_cells * self.memory.cell_m > self.config.replan_off_path_m;
            if (d.completed || off) && !replanned {
                replan = true;
                continue;
            }
            decision = Some(d);
            break;
        }
        let Some(d) = decision else {
            return self.stop(Reason::NoPath, None, timings);
        };
        if d.completed {
            return self.stop(Reason::NoPath, None, timings);
        }
        let next_goal = self.next_goal(world);
        if d.forced {
            // Already within the car's radius of a mapped obstacle (seen late): every motion
            // stays too close.
            return self.manoeuvre(
                world,
                pose,
                plan_pose,
                world.to_metres(d.aim),
                next_goal,
                timings,
            );
        }
        let reason = if replanned {
            Reason::Replanned
        } else {
            Reason::Tracking
        };
        let steering = d
            .input_rad
            .clamp(-self.car.max_steer_rad, self.car.max_steer_rad);
        Answer::moving(
            steering,
            self.car.speed_m_s,
            reason,
            self.report(next_goal),
            timings,
        )
    }

    /// The first mission region among the gates still ahead on the plan.
    fn next_goal(&self, world: &World) -> Option<String> {
        let a = self.plan.active.as_ref()?;
        let gates = &a.track.gates[a.progress.gates_passed.min(a.track.gates.len())..];
        self.progress
            .next_goal(world, gates.iter().map(|g| &g.mask))
    }
}

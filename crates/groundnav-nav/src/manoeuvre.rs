//! What the car does when every motion of the tracker comes within its radius of a mapped
//! obstacle (one seen late, beside the car): back off, creep away, or stop.
//!
//! The car backs off at the cruise speed for [`SessionConfig::reverse_periods`] periods
//! (reason `reversing`: negative speed), along the reversing motion that ends farthest from
//! every occupied cell while keeping the planner's layer (the radius, the margin and half a
//! cell from every occupied cell's centre; when it starts within that, without coming closer
//! to any occupied cell), then plans again; the occupied cells it was too close to stay
//! occupied for the rest of the session ([`SessionConfig::remember_contacts`]). When it cannot
//! reverse, it drives off forwards at half speed along the motion that ends farthest from
//! every occupied cell (reason `escaping`), among those that stay 1.5 cells from all of them;
//! when there is none the answer is a stop with reason `blocked`.
//! [`SessionConfig::back_off_toward_plan`] backs off towards the plan's aim instead (a
//! three-point turn), and [`SessionConfig::turn_on_repeated_back_off`] does so for a back-off
//! that starts where a recent one started. A turning back-off keeps the car's footprint over
//! floor the map has seen, or where the car stands; when no turning motion does, it reverses
//! as usual.

use crate::answer::{Answer, StageTimings};
use crate::config::{BACK_OFF_HISTORY, REPEAT_BACK_OFF_M, REPEAT_BACK_OFF_RAD};
use crate::geometry::{angle_between, for_disc};
use crate::{Session, SessionConfig};
use groundnav_core::grid::Cell;
use groundnav_plan::control::Pose as PlanPose;
use groundnav_plan::world::World;
use groundnav_protocol::{Pose, Reason};
use std::collections::VecDeque;

/// The state of backing off.
#[derive(Debug)]
pub(crate) struct BackOff {
    /// Periods of backing off still to drive ([`SessionConfig::reverse_periods`]).
    pub left: u32,
    /// Where the plan aimed when the car last had to back off, room metres.
    aim: Option<[f64; 2]>,
    /// Whether the back-off under way turns towards `aim`.
    turning: bool,
    /// Where the last back-offs started (car poses, room metres and radians), newest last.
    starts: VecDeque<PlanPose>,
}

impl Default for BackOff {
    fn default() -> Self {
        Self {
            left: 0,
            aim: None,
            turning: false,
            starts: VecDeque::with_capacity(BACK_OFF_HISTORY),
        }
    }
}

impl BackOff {
    /// Where the plan aimed when the car last had to back off, room metres.
    #[cfg(test)]
    pub fn aim(&self) -> Option<[f64; 2]> {
        self.aim
    }

    /// Notes a back-off starting at `pose` with the plan aiming at `aim` (room metres):
    /// whether it turns towards the aim follows `config`.
    fn start(&mut self, pose: PlanPose, aim: [f64; 2], config: &SessionConfig) {
        self.aim = Some(aim);
        let repeated = self.starts.iter().any(|p| {
            (p.x_m - pose.x_m).hypot(p.y_m - pose.y_m) <= REPEAT_BACK_OFF_M
                && angle_between(p.heading_rad, pose.heading_rad) <= REPEAT_BACK_OFF_RAD
        });
        self.turning =
            config.back_off_toward_plan || (config.turn_on_repeated_back_off && repeated);
        if self.starts.len() == BACK_OFF_HISTORY {
            self.starts.pop_front();
        }
        self.starts.push_back(pose);
    }
}

impl Session {
    /// The answer when every motion at `pose` is too close to a mapped obstacle, the plan
    /// aiming at `aim` (room metres): back off first (the car has a reversible motor, and
    /// behind it lies the floor it came over), for several periods, then plan again from
    /// there; else creep off forwards along a motion that touches nothing; else stop.
    pub(crate) fn manoeuvre(
        &mut self,
        world: &World,
        pose: &Pose,
        plan_pose: PlanPose,
        aim: [f64; 2],
        next_goal: Option<String>,
        timings: StageTimings,
    ) -> Answer {
        if self.config.remember_contacts {
            // The cells whose inflation can reach one period's motion: the radius and half a
            // cell (the tracker's layer), the travel, and half a cell for the grid's rounding.
            let reach_m =
                self.car.radius_m + self.car.speed_m_s * self.config.period_s + self.memory.cell_m;
            self.memory.remember_contacts(pose.x_m, pose.y_m, reach_m);
        }
        self.back_off.start(plan_pose, aim, &self.config);
        if self.config.reverse_periods > 0
            && let Some(answer) = self.back_off(world, plan_pose, timings)
        {
            self.back_off.left = self.config.reverse_periods - 1;
            return answer;
        }
        if let Some(u) = self.escape(world, plan_pose, 0.5, None) {
            return Answer::moving(
                u,
                0.5 * self.car.speed_m_s,
                Reason::Escaping,
                self.report(next_goal),
                timings,
            );
        }
        self.stop(Reason::Blocked, next_goal, timings)
    }

    /// One period of backing off at the cruise speed, when a reversing motion stays
    /// clear ([`Session::escape`]); the plan is dropped so that the car plans again from
    /// where it stops reversing.
    pub(crate) fn back_off(
        &mut self,
        world: &World,
        pose: PlanPose,
        timings: StageTimings,
    ) -> Option<Answer> {
        let toward = self.back_off.aim.filter(|_| self.back_off.turning);
        // A turning back-off swings the car's back off the trail it came on: only over floor
        // the map has seen; when no turning motion keeps to it, the car reverses as usual.
        let u = self
            .escape(world, pose, -1.0, toward)
            .or_else(|| toward.and_then(|_| self.escape(world, pose, -1.0, None)))?;
        self.plan.active = None;
        Some(Answer::moving(
            u,
            -self.car.speed_m_s,
            Reason::Reversing,
            self.report(None),
            timings,
        ))
    }

    /// The steering angle whose motion over one period at `speed_factor` times the cruise
    /// speed (negative: reversing) ends farthest from every occupied cell, among the motions
    /// that stay at least 1.5 cells from all of them forwards, and when reversing at least
    /// the planner's layer (radius, margin and half a cell) or, when the car already stands
    /// within it, as far as it stands now. With `toward` (room metres), the motion
    /// among those that ends with the car's heading closest to the bearing of `toward`, the
    /// farthest from obstacles among equals.
    fn escape(
        &self,
        world: &World,
        pose: PlanPose,
        speed_factor: f64,
        toward: Option<[f64; 2]>,
    ) -> Option<f64> {
        let cell_m = self.memory.cell_m;
        let obs = self.progress.obs_bit();
        let masks = world.region_masks();
        let reach = ((self.car.radius_m + self.config.margin_m) / cell_m).ceil() as isize + 2;
        let (w, h) = (world.width() as isize, world.height() as isize);
        let clearance = |p: PlanPose| {
            let [x, y] = world.from_metres([p.x_m, p.y_m]);
            let Some((c0, r0)) = world.cell_of(x, y) else {
                return 0.0;
            };
            let mut best = f64::INFINITY;
            for r in (r0 as isize - reach).max(0)..=(r0 as isize + reach).min(h - 1) {
                for c in (c0 as isize - reach).max(0)..=(c0 as isize + reach).min(w - 1) {
                    if masks[r as usize * w as usize + c as usize] & obs != 0 {
                        let [cx, cy] = world.centre(c as usize, r as usize);
                        best = best.min((cx - x).hypot(cy - y));
                    }
                }
            }
            best
        };
        let k = self.stepper.kinematics();
        // Clearances are in cells (centre to cell centre). Backing off keeps the planner's
        // layer, the radius, the margin and half a cell (an obstacle may reach its cell's
        // edge): the camera does not see behind the car, and the map there is as far off as
        // the odometry has drifted since it was seen. It may start nearer than that; it must
        // not get nearer still.
        let least = if speed_factor < 0.0 {
            clearance(pose).min(self.planner_layer_cells())
        } else {
            1.5
        };
        let substeps = 6;
        // Turning towards `toward`: every cell under the car's footprint must have been seen,
        // or lie under its footprint where it stands now (the car is there, so it is floor).
        let grid = toward.map(|_| self.memory.map.to_grid());
        let footprint_m = self.car.radius_m;
        let over_seen_floor = |p: PlanPose| {
            let Some(grid) = grid.as_ref() else {
                return true;
            };
            let Some((c, r)) = grid.cell_at(p.x_m, p.y_m) else {
                return false;
            };
            let mut seen = true;
            for_disc(
                c,
                r,
                footprint_m / cell_m,
                grid.width(),
                grid.height(),
                |i| {
                    if grid.cells()[i] == Cell::Unknown {
                        let [x, y] = grid.cell_centre(i % grid.width(), i / grid.width());
                        seen &= (x - pose.x_m).hypot(y - pose.y_m) <= footprint_m;
                    }
                },
            );
            seen
        };
        // Ranked by (heading error to `toward`, radians, 0 without it; minus the clearance).
        let mut best: Option<((f64, f64), f64)> = None;
        for u in k.vehicle.candidates() {
            let (mut worst, mut end, mut last) = (f64::INFINITY, 0.0, pose);
            let mut seen = true;
            for s in 1..=substeps {
                let t = s as f64 / substeps as f64;
                last = k
                    .vehicle
                    .step(pose, u, speed_factor * k.speed_m_s, k.period_s * t);
                end = clearance(last);
                worst = worst.min(end);
                seen &= over_seen_floor(last);
            }
            if !seen {
                continue;
            }
            let error = toward.map_or(0.0, |[x, y]| {
                let bearing = (y - last.y_m).atan2(x - last.x_m);
                angle_between(bearing, last.heading_rad)
            });
            let rank = (error, -end);
            if worst >= least && best.is_none_or(|(b, _)| rank < b) {
                best = Some((rank, u));
            }
        }
        best.map(|(_, u)| u)
    }
}

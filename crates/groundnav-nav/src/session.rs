//! One car's session ([`Session`]): its state grouped by job, and the order of a frame's
//! stages ([`Session::step_looking`]).

use crate::SessionConfig;
use crate::answer::{Answer, Progress, StageTimings};
use crate::geometry::ms;
use crate::hello::{HelloError, OBS, Setup};
use crate::manoeuvre::BackOff;
use crate::memory::MapMemory;
use crate::pan::pan_toward_path;
use crate::perception::{FrameView, Perception};
use crate::planning::{PlanGoal, PlanState};
use crate::pose_estimate::{FusionParams, PoseEstimator, PoseFix};
use crate::progress::{MissionProgress, rect_region};
use crate::recovery::Recovery;
use groundnav_core::Plane;
use groundnav_core::camera::{CameraMount, Intrinsics, Pose2};
use groundnav_core::grid::OccupancyGrid;
use groundnav_depth::floor_geometry::FloorMask;
use groundnav_plan::control::{Kinematics, Stepper, TrackerParams, Vehicle};
use groundnav_plan::world::World;
use groundnav_protocol::{Pose, PoseSource, Reason};
use std::time::Instant;

/// The car's shape and motion, from the hello.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CarShape {
    /// The circle the car fits in, metres.
    pub radius_m: f64,
    /// Cruise speed, metres per second.
    pub speed_m_s: f64,
    /// Steering lock either way, radians.
    pub max_steer_rad: f64,
}

/// One car's session state (see the crate documentation).
pub struct Session {
    pub(crate) config: SessionConfig,
    /// The camera's intrinsics at the size the hello declared.
    pub(crate) camera: Intrinsics,
    pub(crate) mount: CameraMount,
    /// The pan servo's range either way, radians (0: a fixed camera).
    pub(crate) max_pan_rad: f64,
    pub(crate) car: CarShape,
    /// The tracker's rule for one period.
    pub(crate) stepper: Stepper,
    pub(crate) perception: Perception,
    pub(crate) memory: MapMemory,
    pub(crate) progress: MissionProgress,
    pub(crate) plan: PlanState,
    pub(crate) back_off: BackOff,
    /// The session's own pose estimate ([`Session::estimate_pose`]).
    pub(crate) pose_estimator: PoseEstimator,
}

impl std::fmt::Debug for Session {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Session")
            .field("mission", &self.progress.mission.text)
            .field("plan_version", &self.plan.version)
            .field("goals_reached", &self.progress.goals_reached)
            .finish_non_exhaustive()
    }
}

impl Session {
    /// A session for a checked hello.
    pub fn new(setup: Setup, config: SessionConfig) -> Result<Self, HelloError> {
        let cell_m = setup.cell_m;
        let mut memory = MapMemory::new(&setup, &config)?;
        let (width, height, origin_m) = (memory.width, memory.height, memory.origin_m);
        if let Some(r) = &setup.known_obstacle {
            let fixed = &mut memory.fixed;
            rect_region(OBS, r, origin_m, cell_m)
                .shape
                .for_each_cell(width, height, |c, row| fixed[row * width + c] = true);
        }
        let progress = MissionProgress::new(setup.mission, &setup.regions, origin_m, cell_m);
        let v = setup.vehicle;
        let kinematics = Kinematics {
            speed_m_s: v.speed_m_s,
            period_s: config.period_s,
            vehicle: Vehicle::Bicycle {
                wheelbase_m: v.wheelbase_m,
                max_steer_rad: v.max_steer_rad,
                step_rad: (v.max_steer_rad / 15.0).max(1e-3),
            },
        };
        let tracker = TrackerParams {
            lookahead_m: config.lookahead_m,
            ..TrackerParams::default()
        };
        let stepper = Stepper::new(cell_m, &kinematics, &tracker)
            .map_err(|e| HelloError::bad(format!("vehicle: {e}")))?;
        Ok(Self {
            config,
            camera: setup.camera,
            mount: setup.mount,
            max_pan_rad: setup.max_pan_rad,
            car: CarShape {
                radius_m: v.radius_m,
                speed_m_s: v.speed_m_s,
                max_steer_rad: v.max_steer_rad,
            },
            stepper,
            perception: Perception::default(),
            memory,
            progress,
            plan: PlanState::new(),
            back_off: BackOff::default(),
            pose_estimator: PoseEstimator::new(
                FusionParams::default(),
                kinematics.vehicle.clone(),
                kinematics.period_s,
            ),
        })
    }

    /// Bytes held by the session's map and planner: the map's per-cell buffers and the
    /// planner's search buffers (the large allocations; a few small ones are not counted).
    pub fn memory_bytes(&self) -> usize {
        self.memory.buffer_bytes()
            + self.plan.planner.buffer_bytes()
            + self.pose_estimator.memory_bytes()
    }

    /// The pose to map and plan a frame on, when the session estimates it itself: for a frame
    /// whose pose came from `source` ([`crate::pose_estimate`]: `commands` and `none` are
    /// fused with the floor's visual odometry), taken with the camera panned `pan_rad`, with
    /// the grey levels `gray` gives (at the hello's frame size; called only when fusing) and
    /// its floor `mask`. `None`: use the car's pose.
    pub fn estimate_pose(
        &mut self,
        car: &Pose,
        source: Option<PoseSource>,
        pan_rad: f64,
        gray: impl FnOnce() -> Plane,
        mask: &FloorMask,
    ) -> Option<PoseFix> {
        self.pose_estimator
            .estimate(car, source, pan_rad, gray, mask, &self.camera, &self.mount)
    }

    /// The camera's intrinsics at the size the hello declared.
    pub fn camera(&self) -> &Intrinsics {
        &self.camera
    }

    /// How the camera sits on the car (the hello's height and pitch).
    pub fn mount(&self) -> &CameraMount {
        &self.mount
    }

    /// The radius of the circle the car fits in, metres, from the hello.
    pub fn car_radius_m(&self) -> f64 {
        self.car.radius_m
    }

    /// The session's map as an occupancy grid (row 0 north, cells of `mission.cell_m`), the
    /// remembered contacts occupied.
    pub fn map_grid(&self) -> OccupancyGrid {
        self.memory.grid()
    }

    /// The map's log-odds at room point `(x, y)` (metres), `None` outside the area.
    pub fn log_odds_at(&self, x: f64, y: f64) -> Option<f32> {
        let map = &self.memory.map;
        map.cell_at(x, y).and_then(|(c, r)| map.log_odds(c, r))
    }

    /// The plan being followed, from the vertex the car is heading for to its end: room
    /// metres (the map's frame). Empty without a plan.
    pub fn plan_path_m(&self) -> Vec<[f64; 2]> {
        let Some(active) = &self.plan.active else {
            return Vec::new();
        };
        let [x0, y0] = self.memory.origin_m;
        let cell = self.memory.cell_m;
        let from = active.progress.vertex.min(active.track.points.len());
        active.track.points[from..]
            .iter()
            .map(|p| [x0 + p[0] * cell, y0 + p[1] * cell])
            .collect()
    }

    /// Plans made so far.
    pub fn plan_version(&self) -> u64 {
        self.plan.version
    }

    /// Times the session forgot the obstacles far from the car to find a plan
    /// ([`SessionConfig::map_clear_beyond_m`]).
    pub fn map_clears(&self) -> u64 {
        self.memory.map_clears
    }

    /// Plans made for part of the mission so far ([`SessionConfig::partial_plans`]).
    pub fn partial_plans(&self) -> u64 {
        self.plan.partial_plans
    }

    /// Approach plans made so far ([`SessionConfig::approach_closed_goals`]).
    pub fn approach_plans(&self) -> u64 {
        self.plan.approach_plans
    }

    /// Boundary columns mapped nearer as overhangs so far
    /// ([`SessionConfig::overhang_min_factor`]).
    pub fn overhang_columns(&self) -> u64 {
        self.perception.overhang_columns
    }

    /// Map cells kept occupied because the car came too close to them
    /// ([`SessionConfig::remember_contacts`]).
    pub fn contact_cells(&self) -> u64 {
        self.memory.contact_cells
    }

    /// Regions reached so far, in order.
    pub fn goals_reached(&self) -> &[String] {
        &self.progress.goals_reached
    }

    /// The mission's progress for an answer heading for `next_goal`.
    pub(crate) fn report(&self, next_goal: Option<String>) -> Progress {
        Progress {
            goals_reached: self.progress.goals_reached.clone(),
            next_goal,
            plan_version: self.plan.version,
        }
    }

    /// A stop for `reason` after stages that took `timings`, heading for `next_goal`.
    pub(crate) fn stop(
        &self,
        reason: Reason,
        next_goal: Option<String>,
        timings: StageTimings,
    ) -> Answer {
        Answer::stopped(
            reason,
            self.report(next_goal),
            timings,
            self.max_pan_rad > 0.0,
        )
    }

    /// An answer that stops the car without looking at a frame (e.g. when the server is too
    /// busy to process it).
    pub fn stop_answer(&self, reason: Reason) -> Answer {
        self.stop(reason, None, StageTimings::default())
    }

    /// Processes one frame: its floor mask (any size; `camera` are the intrinsics at that
    /// size) seen from `pose` (room metres, radians) by a camera looking straight ahead.
    pub fn step(&mut self, pose: &Pose, mask: &FloorMask, camera: &Intrinsics) -> Answer {
        self.step_looking(pose, 0.0, mask, camera)
    }

    /// [`Session::step`] for a frame taken with the camera panned `pan_rad` from the car's
    /// heading (radians, positive to the left; the pan axis is taken to be vertical through
    /// the camera). The mask is mapped along the camera's direction; the car's footprint and
    /// the plan stay at the car's heading.
    ///
    /// The stages: perception and fusion into the map, the planning world, the decision for
    /// the whole mission, then, while the answer is `no_path`, the recoveries of
    /// [`Recovery::chain`] in order; last, where a pan-mounted camera should look.
    pub fn step_looking(
        &mut self,
        pose: &Pose,
        pan_rad: f64,
        mask: &FloorMask,
        camera: &Intrinsics,
    ) -> Answer {
        let t = Instant::now();
        let contacts_before = self.memory.contact_cells;
        let partial_before = self.plan.partial_plans;
        let approach_before = self.plan.approach_plans;
        let pose2 = Pose2::new(pose.x_m, pose.y_m, pose.yaw_rad);
        let camera_pose = Pose2::new(pose.x_m, pose.y_m, pose.yaw_rad + pan_rad);
        let frame = FrameView {
            mask,
            camera,
            pose: camera_pose,
        };
        let obs = self.perception.observe(
            frame,
            &self.mount,
            self.memory.cell_m,
            &self.config,
            &self.memory.params,
        );
        self.memory
            .note_seen_near(&obs, &camera_pose, self.config.map_clear_keep_seen_within_m);
        self.memory.integrate(&obs, &camera_pose, &pose2);
        let world = match self.world(pose, false) {
            Ok(w) => w,
            Err(e) => {
                // Sizes and names were checked when the session was made.
                tracing::error!(error = %e, "the planning world could not be built");
                return self.stop_answer(Reason::Internal);
            }
        };
        let mut map_ms = ms(t);
        let mut answer = self.decide(&world, pose, PlanGoal::Mission);
        for recovery in Recovery::chain(&self.config) {
            if answer.reason != Reason::NoPath {
                break;
            }
            answer = self.recover(recovery, pose, answer, &mut map_ms);
        }
        answer.timings.map = map_ms;
        answer.contact_cells_added = self.memory.contact_cells - contacts_before;
        answer.partial_plan = self.plan.partial_plans > partial_before;
        answer.approach_plan = self.plan.approach_plans > approach_before;
        answer.camera_pan_rad =
            (self.max_pan_rad > 0.0).then(|| self.pan_for(&world, pose, &answer));
        let speed = if answer.stop { 0.0 } else { answer.speed_m_s };
        self.pose_estimator.commanded(speed, answer.steering_rad);
        answer
    }

    /// Where a pan-mounted camera should look after `answer`: along the plan
    /// ([`SessionConfig::pan_lookahead_m`] ahead) while driving forwards on it, straight ahead
    /// otherwise (stopped, backing off, creeping away).
    /// `world` is any planning world of the session (they share the grid frame).
    fn pan_for(&self, world: &World, pose: &Pose, answer: &Answer) -> f64 {
        let driving = matches!(answer.reason, Reason::Tracking | Reason::Replanned);
        let Some(active) = self
            .plan
            .active
            .as_ref()
            .filter(|_| driving && !answer.stop)
        else {
            return 0.0;
        };
        let from = active.progress.vertex.min(active.track.points.len());
        let path = active.track.points[from..]
            .iter()
            .map(|&p| world.to_metres(p));
        pan_toward_path(
            path,
            [pose.x_m, pose.y_m],
            pose.yaw_rad,
            self.config.pan_lookahead_m,
            self.max_pan_rad,
        )
    }

    /// The planner's layer round an occupied cell, in cells between cell centres: the car's
    /// radius, the margin, and half a cell (an obstacle may reach its cell's edge).
    pub(crate) fn planner_layer_cells(&self) -> f64 {
        (self.car.radius_m + self.config.margin_m) / self.memory.cell_m + 0.5
    }
}

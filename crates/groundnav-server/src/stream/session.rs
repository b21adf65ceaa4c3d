//! One car's session, without the network: each frame's floor mask and pose in, a command out.
//!
//! Per frame ([`Session::step`]):
//!
//! 1. **Map.** The floor mask's bottom run in each column is free floor and its top is an
//!    obstacle's foot (flat-floor inverse perspective, [`observe_frame`]; free floor up to
//!    [`SessionConfig::max_range_m`], feet only up to [`SessionConfig::obstacle_range_m`],
//!    because a far boundary's few rows of error are tens of centimetres). A non-floor pixel
//!    ends the run only when most of the pixels above it are not floor either
//!    ([`SessionConfig::solid`]): isolated non-floor pixels on the floor are the
//!    segmentation's speckle, not an obstacle. A boundary whose motion parallax against an
//!    earlier frame says it is an overhang's lower edge (a sofa on short feet, under which the
//!    camera sees the floor) is mapped at its true distance, and the floor seen beyond it is
//!    not mapped free ([`SessionConfig::overhang_min_factor`]). The observation is
//!    fused at the frame's pose (turned by the camera's pan, [`Session::step_looking`]) into
//!    the session's bounded log-odds map ([`LogOddsMap`], one
//!    cell = `mission.cell_m`; one frame's obstacle blocks its cell, later frames that see
//!    floor there clear it). The car's own cell is fused as free too: where the car stands
//!    there is no obstacle (only that cell: a disc of the car's radius would erode an
//!    obstacle the car grazes).
//! 2. **World.** Occupied cells (the map's, the remembered contacts, and a hello region named
//!    `obs`) are inflated by the car's radius plus half a cell (an obstacle may reach its
//!    cell's edge: the collision layer a plan made without the margin keeps off) and
//!    by that plus [`SessionConfig::margin_m`] (cells the planner avoids). Unknown cells are
//!    free: the car explores optimistically and replans when it sees more. When the car is
//!    already within the margin of an obstacle, the cells around it that are at least as far
//!    from every obstacle as the car is are freed, so it may plan and drive away but never
//!    closer. The proposition `obs` holds on occupied cells.
//! 3. **Mission.** The automaton run ([`MissionRun`]) reads the letter of every cell the car
//!    entered since the last frame (along the straight segment between the two poses). The
//!    car's own cells read `obs` as false. A region of the mission is *reached* when the car
//!    enters it for the first time, or again with the run's state changing (back in `s` after
//!    the goals).
//! 4. **Stop when done.** When staying in the current cell forever satisfies the mission
//!    ([`MissionRun::can_stay`]) the answer is a stop with reason `done`. For
//!    `[]<>s && <>g1 && <>g2 && <>g3 && []!obs` that is: every goal visited, and back in `s`.
//! 5. **Replan** (product A* from the car's cell and the run's states, prefix plus one cycle,
//!    reason `replanned`) when there is no plan, when the run's state changed (a goal reached),
//!    when a cell of the rest of the path is now blocked (the map changed along it), when the
//!    car is farther than [`SessionConfig::replan_off_path_m`] from the path, or when the end of
//!    the path is reached. When no plan keeps the margin, the plan is made on the collision
//!    layer alone (a gap or a goal only the margin closes). Still none: the obstacles mapped
//!    farther than [`SessionConfig::clear_beyond_m`] from the car are forgotten (back to
//!    unknown: the "clear the costmap" recovery of mobile-robot navigation; a boundary seen
//!    from afar may have mapped phantom walls that close the room off, and the car will look
//!    at them again from nearer) and the session plans again, margin first; declared
//!    obstacles stay, and so, with [`SessionConfig::clear_keep_seen_within_m`], do the
//!    obstacles once seen from near the camera. Still no plan for the whole mission: with
//!    [`SessionConfig::partial_plans`] (off by default) a *partial plan*, the cheapest path
//!    to where the mission's automaton has the fewest obligations left that the map lets the
//!    car reach (the goals it can reach; [`Planner::plan_progress`]), margin first; from
//!    there the whole mission is planned again. Still none: with
//!    [`SessionConfig::approach_closed_goals`] (on by default) an *approach plan*, the
//!    cheapest path to the reachable cell nearest the goals not reached yet
//!    ([`Planner::plan_approach`]), margin first, while the whole mission is planned again
//!    every frame. No plan at all: a stop with reason `no_path`.
//! 6. **Control.** The plan tracker's rule for one period of [`SessionConfig::period_s`]
//!    ([`Stepper`]: pure pursuit over the candidate steering angles of the bicycle model,
//!    motions rejected at any point nearer than the car's radius to an occupied cell's square,
//!    [`Clearance`], a way out kept): steering in radians,
//!    positive turns left (towards +yaw), at the vehicle's cruise speed. When every candidate
//!    motion comes within the car's radius of a mapped obstacle (one seen late, beside the
//!    car), the car backs off at the cruise speed for [`SessionConfig::reverse_periods`]
//!    periods (reason `reversing`: negative speed), along the reversing motion that ends
//!    farthest from every occupied cell while keeping the planner's layer (the radius, the
//!    margin and half a cell from every occupied cell's centre; when it starts within that,
//!    without coming closer to any occupied cell), then plans again; the
//!    occupied cells it was too close to stay occupied for the rest of the session
//!    ([`SessionConfig::remember_contacts`]), whatever later frames see there. When
//!    it cannot reverse, it drives off forwards at half speed along the motion that ends
//!    farthest from every occupied cell (reason `escaping`), among those that stay 1.5 cells
//!    from all of them; when there is none the answer is a stop with reason `blocked`.
//!    ([`SessionConfig::back_off_toward_aim`], off by default, backs off towards the plan's
//!    aim instead: a three-point turn; [`SessionConfig::turn_on_repeated_back_off`], on by
//!    default, does so only for a back-off that starts where a recent one started. A turning
//!    back-off keeps the car's footprint over floor the map has seen, or where the car stands;
//!    when no turning motion does, it reverses as usual.)
//! 7. **Camera.** When the hello declared a pan servo, the answer says where to point the
//!    camera: at the plan [`SessionConfig::pan_lookahead_m`] ahead while driving forwards on
//!    it, straight ahead otherwise ([`pan_toward_path`]).

use super::hello::{OBS, Setup};
use groundnav_core::camera::{CameraMount, Intrinsics, Pose2};
use groundnav_core::grid::Cell;
use groundnav_depth::floor_geometry::{
    Boundary, ColumnDistance, ColumnParams, FloorMask, FloorPoint, SolidRule, column_distances,
};
use groundnav_depth::mapping::{FrameObservation, LogOddsMap, MapParams, observe_frame};
use groundnav_depth::parallax::{BoundaryTrace, ParallaxParams, height_factors};
use groundnav_plan::control::{
    Kinematics, Pose as PlanPose, Stepper, TrackPlan, TrackProgress, TrackerConfig, Vehicle,
    wrap_angle,
};
use groundnav_plan::mission::Mission;
use groundnav_plan::run::{MissionRun, RunStep};
use groundnav_plan::search::Planner;
use groundnav_plan::world::{Clearance, Region, RegionShape, World, inflate};
use groundnav_protocol::{Pose, Reason, Rect};
use std::collections::{BTreeSet, VecDeque};
use std::time::Instant;

use super::hello::HelloError;
use super::pan::pan_toward_path;

/// How the session maps, plans and steers (server-side settings, not in the hello).
#[derive(Debug, Clone, PartialEq)]
pub struct SessionConfig {
    /// Extra clearance the planner keeps beyond the car's radius, metres.
    pub margin_m: f64,
    /// The period one command is simulated over when choosing it, seconds.
    pub period_s: f64,
    /// Pure-pursuit lookahead, metres.
    pub lookahead_m: f64,
    /// Floor farther than this from the camera is not mapped, metres. 1.5 m by default (2.5 m
    /// until 2026-12-24): from farther, a camera 10 cm up sees the floor under a sofa on 5 cm
    /// feet all the way to the wall behind it, with no parallax to tell (README.md).
    pub max_range_m: f64,
    /// The floor's end (an obstacle's foot) is mapped only this near the camera, metres
    /// ([`MapParams::obstacle_range_m`]; 1.5 m by default, 2.0 m until 2026-12-24).
    pub obstacle_range_m: f64,
    /// Distance from the path beyond which the session replans, metres.
    pub replan_off_path_m: f64,
    /// Which non-floor pixels of a (decimated) mask column end its floor: isolated ones are
    /// segmentation speckle on the floor, not an obstacle's foot.
    pub solid: SolidRule,
    /// Periods the car backs off for when it is too close to an obstacle to drive on (0:
    /// never reverse; it then creeps away forwards, or stops `blocked`).
    pub reverse_periods: u32,
    /// While backing off, steer so that the car's heading turns towards the point the plan
    /// aimed at when it had to back off (the pure-pursuit aim): the back-off and the drive
    /// forwards then make a three-point turn. Without it (`false`) the back-off steers to end
    /// farthest from every obstacle, which often is the same lock as the forward turn that
    /// follows: reversing on an arc and driving forwards on the same lock retraces the arc,
    /// into the same wall, in a cycle of eight periods. A turning back-off keeps the car's
    /// footprint over floor the map has seen (or where the car stands); when no turning
    /// motion does, it reverses as usual. Off by default: it breaks that cycle but swings the
    /// car's back through floor the camera never saw. Before the footprint rule, on the
    /// tuning rooms 6–25 (README.md) 9 of 20 rooms finished cleanly against 13, on rooms
    /// 201–220 12 against 11 with 23 collision events against 16 (11 of them reversing,
    /// against 1); with it, 10 of rooms 6–25 with 14 collision events against 13 with 4 (both
    /// without approach plans).
    pub back_off_toward_aim: bool,
    /// When no plan exists even on the collision layer, the obstacles mapped farther than
    /// this from the car are forgotten and the session plans again, metres (`None`: never;
    /// [`LogOddsMap::forget_occupied_beyond`]). Off by default: on the tuning rooms 6–25
    /// (README.md) 0.5 m and 1.0 m finished as many rooms cleanly as never forgetting (10 of
    /// 20 then), with one unfinished room fewer but two collision events more; with contacts
    /// remembered, 0.5 m ties the default on all three counts (13 of 20 clean).
    pub clear_beyond_m: Option<f64>,
    /// With [`SessionConfig::clear_beyond_m`]: an obstacle cell seen occupied at least once
    /// from within this range of the camera is kept when the far obstacles are forgotten,
    /// metres (`None`: every far obstacle is forgotten). An obstacle seen only from afar, where
    /// one image row spans centimetres to tens of centimetres, may be a phantom (a glossy
    /// floor's reflections, a boundary row a few pixels off); one seen from near is not
    /// forgotten because the car has since driven away from it. Off by default: on the
    /// tuning rooms 6–25 (README.md) 0.5 m with 1.5 m finishes 14 of 20 rooms cleanly
    /// against 13, with 13 collision events against 10, and as many clean rooms on the
    /// 45 others (14 of 45).
    pub clear_keep_seen_within_m: Option<f64>,
    /// Overhangs seen by motion parallax ([`groundnav_depth::parallax`]): where a column's
    /// floor boundary, compared with an earlier frame's at least [`PARALLAX_BASELINE_M`]
    /// away, has a height factor `k = h / (h − g)` of at least this (a point `g` above the
    /// floor seen from a camera `h` above it), it is mapped at `1 / k` of its flat-floor
    /// range (`None`: never); the floor seen beyond it (under the overhang) is not mapped
    /// free. [`DEFAULT_OVERHANG_MIN_FACTOR`] by default, with [`SessionConfig::max_range_m`]
    /// 1.5 m (off until 2026-12-24; README.md has the measurements).
    pub overhang_min_factor: Option<f64>,
    /// Obstacles the car came too close to are remembered: when every motion comes within the
    /// car's radius of a mapped obstacle (the car backs off, below), the occupied cells within
    /// the car's radius plus one period's travel plus a cell are kept occupied for the rest
    /// of the session, whatever later frames see there (a wall whose foot the segmentation
    /// takes for floor when the car is close would otherwise be cleared and driven into again).
    /// On by default: on the tuning rooms 6–25 (README.md) 13 of 20 finish cleanly with it
    /// against 10 without, with 10 collision events against 11, and one more room unfinished.
    pub remember_contacts: bool,
    /// When no plan satisfies the whole mission, the car still makes the progress the map
    /// allows: it drives to where the mission's automaton has the fewest obligations left
    /// that it can reach (the goals it can reach; [`Planner::plan_progress`]), and plans the
    /// whole mission again from there. Off (the default), such a car stops (`no_path`) where
    /// it stands: on the tuning rooms 6–25 (README.md) partial plans finish 12 of 20 rooms
    /// cleanly against 13 without, with 44 collision events against 10.
    pub partial_plans: bool,
    /// When still no plan exists (after [`SessionConfig::partial_plans`], when on), the car
    /// drives towards the goals it has not reached: to the reachable cell nearest them
    /// ([`Planner::plan_approach`]), if that is at least [`APPROACH_MIN_GAIN_M`] nearer than
    /// where it stands, planning the whole mission again every frame on the way. Walls mapped
    /// from afar that close a goal off are then looked at from nearer: a glossy floor's
    /// mirrored boundary, mapped nearer than the wall it mirrors, recedes as the car comes
    /// nearer, and the floor seen through it clears it. Without it the car stops (`no_path`)
    /// where it stands and sees the same phantom walls every frame. On by default, with
    /// [`SessionConfig::turn_on_repeated_back_off`]: the two together finish 14 of the tuning
    /// rooms 6–25 cleanly against 13 with neither, 12 of rooms 201–220 against 10 and 5 of
    /// rooms 101–120 against 4 (README.md). Alone (turns off), 13 of 20 with 16 collision
    /// events against 13 with 4.
    pub approach_closed_goals: bool,
    /// How far along the plan a pan-mounted camera looks, metres ([`pan_toward_path`]; only
    /// for a hello that declares `camera.max_pan_rad`). With 0.6 m a simulated pan servo of
    /// ±60° finished 9 of the tuning rooms 6–25 cleanly and one of ±30° 12, against 13 with a
    /// fixed camera (README.md), so the simulated car's camera is fixed by default.
    pub pan_lookahead_m: f64,
    /// A back-off that starts within [`REPEAT_BACK_OFF_M`] and [`REPEAT_BACK_OFF_RAD`] of
    /// where one of the last [`BACK_OFF_HISTORY`] started steers, among the same safe
    /// reversing motions, to turn the car's heading towards the plan's aim (as
    /// [`SessionConfig::back_off_toward_aim`] does for every back-off): a three-point turn
    /// instead of reversing along the arc it came on and driving the same arc forwards into
    /// the same spot again (among the motions that keep the car's footprint over floor the
    /// map has seen; when none does, it reverses as usual). On by default, with
    /// [`SessionConfig::approach_closed_goals`] (README.md has the measurements); alone, 13 of
    /// the tuning rooms 6–25 finish cleanly, as with neither, with 6 collision events against 4.
    pub turn_on_repeated_back_off: bool,
}

/// How near the start of an earlier back-off a new one must start to be a repeat
/// ([`SessionConfig::turn_on_repeated_back_off`]), metres.
pub const REPEAT_BACK_OFF_M: f64 = 0.1;

/// How near in heading to an earlier back-off's start a new one must start to be a repeat
/// ([`SessionConfig::turn_on_repeated_back_off`]), radians (30°).
pub const REPEAT_BACK_OFF_RAD: f64 = std::f64::consts::PI / 6.0;

/// The back-off starts remembered for [`SessionConfig::turn_on_repeated_back_off`].
pub const BACK_OFF_HISTORY: usize = 8;

/// How far the camera must have moved since the frame a boundary is compared with for
/// [`SessionConfig::overhang_min_factor`], metres.
pub const PARALLAX_BASELINE_M: f64 = 0.12;

/// How much nearer to the goals not yet reached the end of an approach plan must be than the
/// car ([`SessionConfig::approach_closed_goals`]), metres.
pub const APPROACH_MIN_GAIN_M: f64 = 0.1;

/// The default of [`SessionConfig::overhang_min_factor`]: a lower edge at least 37.5 % of the
/// camera's height above the floor (3.75 cm for a camera 10 cm up).
pub const DEFAULT_OVERHANG_MIN_FACTOR: f64 = 1.6;

/// Earlier frames' boundaries kept for [`SessionConfig::overhang_min_factor`].
const PARALLAX_HISTORY: usize = 8;

impl Default for SessionConfig {
    fn default() -> Self {
        Self {
            margin_m: 0.05,
            period_s: 0.25,
            lookahead_m: 0.3,
            max_range_m: 1.5,
            obstacle_range_m: 1.5,
            replan_off_path_m: 0.3,
            solid: SolidRule {
                window_px: 8,
                min_non_floor_px: 6,
            },
            reverse_periods: 4,
            back_off_toward_aim: false,
            clear_beyond_m: None,
            clear_keep_seen_within_m: None,
            overhang_min_factor: Some(DEFAULT_OVERHANG_MIN_FACTOR),
            remember_contacts: true,
            partial_plans: false,
            approach_closed_goals: true,
            pan_lookahead_m: 0.6,
            turn_on_repeated_back_off: true,
        }
    }
}

/// Milliseconds spent in the session's stages for one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageMs {
    /// Observation, fusion and the planning world, ms.
    pub map: f64,
    /// Planning (0 when the plan was kept), ms.
    pub plan: f64,
    /// The tracker's decision, ms.
    pub control: f64,
}

/// The session's answer to one frame (the command without the transport's fields).
#[derive(Debug, Clone, PartialEq)]
pub struct Answer {
    /// Steering angle, radians, positive turns left (towards +yaw).
    pub steering_rad: f64,
    /// Speed, metres per second (0 when `stop`).
    pub speed_m_s: f64,
    /// Stop now.
    pub stop: bool,
    /// Why the answer is what it is.
    pub reason: Reason,
    /// Regions of the mission reached so far, in order.
    pub goals_reached: Vec<String>,
    /// The region the plan heads for next.
    pub next_goal: Option<String>,
    /// Plans made so far.
    pub plan_version: u64,
    /// Stage times.
    pub timings: StageMs,
    /// The far obstacles were forgotten to answer this frame ([`SessionConfig::clear_beyond_m`]).
    pub map_cleared: bool,
    /// Map cells remembered as contacts while answering this frame
    /// ([`SessionConfig::remember_contacts`]).
    pub contact_cells_added: u64,
    /// This frame's plan goes only part of the way: nothing satisfied the whole mission
    /// ([`SessionConfig::partial_plans`]).
    pub partial_plan: bool,
    /// This frame's plan only brings the car nearer the goals it has not reached: nothing
    /// satisfied the mission ([`SessionConfig::approach_closed_goals`]).
    pub approach_plan: bool,
    /// Where the camera should look, radians from the car's heading, positive to the left
    /// ([`pan_toward_path`]); `None` for a fixed camera (the hello declared no pan servo).
    pub camera_pan_rad: Option<f64>,
}

struct Active {
    track: TrackPlan,
    /// Flat cell index of every path vertex.
    cells: Vec<usize>,
    progress: TrackProgress,
    /// An approach plan ([`SessionConfig::approach_closed_goals`]): the whole mission is
    /// planned again every frame while it is followed.
    approach: bool,
}

/// One car's session state (see the module documentation).
pub struct Session {
    camera: Intrinsics,
    mount: CameraMount,
    /// The pan servo's range either way, radians (0: a fixed camera).
    max_pan_rad: f64,
    mission: Mission,
    /// Regions in world order; the last is `obs` (its cells are filled per frame).
    regions: Vec<Region>,
    positive: BTreeSet<String>,
    map: LogOddsMap,
    map_opts: MapParams,
    /// Cells of a known obstacle given in the hello, row-major.
    fixed: Vec<bool>,
    width: usize,
    height: usize,
    cell_m: f64,
    origin_m: [f64; 2],
    radius_m: f64,
    speed_m_s: f64,
    max_steer_rad: f64,
    config: SessionConfig,
    footprint: FrameObservation,
    run: Option<MissionRun>,
    active: Option<Active>,
    planner: Planner,
    stepper: Stepper,
    plan_version: u64,
    last_point: Option<[f64; 2]>,
    last_mask: u64,
    goals_reached: Vec<String>,
    seen: BTreeSet<String>,
    /// Periods of backing off still to drive (see [`SessionConfig::reverse_periods`]).
    reversing_left: u32,
    /// Where the plan aimed when the car last had to back off, room metres
    /// ([`SessionConfig::back_off_toward_aim`]).
    back_off_aim: Option<[f64; 2]>,
    /// Whether the back-off under way turns towards [`Session::back_off_aim`]: always with
    /// [`SessionConfig::back_off_toward_aim`], else when it starts where an earlier one did
    /// ([`SessionConfig::turn_on_repeated_back_off`]).
    back_off_turning: bool,
    /// Where the last back-offs started (car poses, room metres and radians), newest last.
    back_off_starts: VecDeque<PlanPose>,
    /// Times far obstacles were forgotten ([`SessionConfig::clear_beyond_m`]).
    map_clears: u64,
    /// Map cells seen occupied from within [`SessionConfig::clear_keep_seen_within_m`],
    /// row-major (empty unless both it and [`SessionConfig::clear_beyond_m`] are set).
    seen_near: Vec<bool>,
    /// The last frames' floor boundaries ([`SessionConfig::overhang_min_factor`]).
    traces: VecDeque<BoundaryTrace>,
    /// Boundary columns mapped nearer as overhangs.
    overhang_columns: u64,
    /// Map cells kept occupied because the car came too close to them, row-major
    /// ([`SessionConfig::remember_contacts`]).
    contacts: Vec<bool>,
    /// Cells remembered so far ([`SessionConfig::remember_contacts`]).
    contact_cells: u64,
    /// Plans made for part of the mission ([`SessionConfig::partial_plans`]).
    partial_plans: u64,
    /// Approach plans made ([`SessionConfig::approach_closed_goals`]).
    approach_plans: u64,
    /// What [`Session::replan`] plans for: the whole mission, except while one of the last
    /// fallbacks of [`Session::step`] decides.
    plan_for: PlanFor,
}

/// What [`Session::replan`] plans for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PlanFor {
    /// The whole mission.
    Mission,
    /// The part of the mission the map allows ([`SessionConfig::partial_plans`]).
    Part,
    /// The reachable cell nearest the goals not reached ([`SessionConfig::approach_closed_goals`]).
    Approach,
}

impl std::fmt::Debug for Session {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Session")
            .field("mission", &self.mission.text)
            .field("plan_version", &self.plan_version)
            .field("goals_reached", &self.goals_reached)
            .finish_non_exhaustive()
    }
}

/// A rectangle in metres as a region of the grid (cells whose centre lies inside).
fn rect_region(name: &str, r: &Rect, origin_m: [f64; 2], cell_m: f64) -> Region {
    Region {
        name: name.to_string(),
        shape: RegionShape::Rect {
            x: (r.min_x_m - origin_m[0]) / cell_m,
            y: (r.min_y_m - origin_m[1]) / cell_m,
            width: (r.max_x_m - r.min_x_m) / cell_m,
            height: (r.max_y_m - r.min_y_m) / cell_m,
        },
        impassable: false,
    }
}

impl Session {
    /// A session for a checked hello.
    pub fn new(setup: Setup, config: SessionConfig) -> Result<Self, HelloError> {
        let cell_m = setup.cell_m;
        let map_opts = MapParams {
            resolution_m: cell_m,
            max_range_m: config.max_range_m,
            obstacle_range_m: config.obstacle_range_m,
            // Free samples stay half a cell apart; near the car that is many rows.
            max_row_step_px: 16.0,
            ..MapParams::default()
        };
        let a = setup.area;
        let map = LogOddsMap::covering(a.min_x_m, a.min_y_m, a.max_x_m, a.max_y_m, map_opts)
            .map_err(|e| HelloError::bad(format!("mission.area: {e}")))?;
        let grid = map.to_grid();
        let (width, height) = (grid.width(), grid.height());
        let origin_m = grid.origin_m();
        let mut regions: Vec<Region> = setup
            .regions
            .iter()
            .map(|(n, r)| rect_region(n, r, origin_m, cell_m))
            .collect();
        let mut fixed = vec![false; width * height];
        if let Some(r) = &setup.known_obstacle {
            rect_region(OBS, r, origin_m, cell_m)
                .shape
                .for_each_cell(width, height, |c, row| fixed[row * width + c] = true);
        }
        regions.push(Region {
            name: OBS.into(),
            shape: RegionShape::Cells(Vec::new()),
            impassable: false,
        });
        let positive = setup
            .mission
            .positive_regions()
            .into_iter()
            .filter(|n| n != OBS)
            .collect();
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
        let tracker = TrackerConfig {
            lookahead_m: config.lookahead_m,
            ..TrackerConfig::default()
        };
        let stepper = Stepper::new(cell_m, &kinematics, &tracker)
            .map_err(|e| HelloError::bad(format!("vehicle: {e}")))?;
        // The footprint as free floor points around the car, half a cell apart.
        let mut footprint = FrameObservation::default();
        // Only the car's own cell: a wider disc would erode obstacles the car grazes.
        let r = 0.5 * cell_m;
        let step = 0.5 * cell_m;
        let n = (r / step).ceil() as i64;
        for i in -n..=n {
            for j in -n..=n {
                let (f, l) = (i as f64 * step, j as f64 * step);
                if f.hypot(l) <= r {
                    footprint.free.push(FloorPoint {
                        forward_m: f,
                        left_m: l,
                    });
                }
            }
        }
        // Only kept when the far obstacles may be forgotten with the near ones kept.
        let seen_near =
            if config.clear_beyond_m.is_some() && config.clear_keep_seen_within_m.is_some() {
                vec![false; width * height]
            } else {
                Vec::new()
            };
        Ok(Self {
            camera: setup.camera,
            mount: setup.mount,
            max_pan_rad: setup.max_pan_rad,
            mission: setup.mission,
            regions,
            positive,
            map,
            map_opts,
            fixed,
            width,
            height,
            cell_m,
            origin_m,
            radius_m: v.radius_m,
            speed_m_s: v.speed_m_s,
            max_steer_rad: v.max_steer_rad,
            config,
            footprint,
            run: None,
            active: None,
            planner: Planner::new(),
            stepper,
            plan_version: 0,
            last_point: None,
            last_mask: 0,
            goals_reached: Vec::new(),
            seen: BTreeSet::new(),
            reversing_left: 0,
            back_off_aim: None,
            back_off_turning: false,
            back_off_starts: VecDeque::with_capacity(BACK_OFF_HISTORY),
            map_clears: 0,
            seen_near,
            traces: VecDeque::new(),
            overhang_columns: 0,
            contacts: vec![false; width * height],
            contact_cells: 0,
            partial_plans: 0,
            approach_plans: 0,
            plan_for: PlanFor::Mission,
        })
    }

    /// The camera's intrinsics at the size the hello declared.
    pub fn camera(&self) -> &Intrinsics {
        &self.camera
    }

    /// The session's map as an occupancy grid (row 0 north, cells of `mission.cell_m`).
    pub fn map_grid(&self) -> groundnav_core::grid::OccupancyGrid {
        let mut grid = self.map.to_grid();
        for (i, _) in self.contacts.iter().enumerate().filter(|(_, t)| **t) {
            grid.set(i % self.width, i / self.width, Cell::Occupied);
        }
        grid
    }

    /// The map's log-odds at room point `(x, y)` (metres), `None` outside the area.
    pub fn log_odds_at(&self, x: f64, y: f64) -> Option<f32> {
        self.map
            .cell_at(x, y)
            .and_then(|(c, r)| self.map.log_odds(c, r))
    }

    /// Plans made so far.
    pub fn plan_version(&self) -> u64 {
        self.plan_version
    }

    /// Times the session forgot the obstacles far from the car to find a plan
    /// ([`SessionConfig::clear_beyond_m`]).
    pub fn map_clears(&self) -> u64 {
        self.map_clears
    }

    /// Plans made for part of the mission so far ([`SessionConfig::partial_plans`]).
    pub fn partial_plans(&self) -> u64 {
        self.partial_plans
    }

    /// Approach plans made so far ([`SessionConfig::approach_closed_goals`]).
    pub fn approach_plans(&self) -> u64 {
        self.approach_plans
    }

    /// Boundary columns mapped nearer as overhangs so far
    /// ([`SessionConfig::overhang_min_factor`]).
    pub fn overhang_columns(&self) -> u64 {
        self.overhang_columns
    }

    /// Map cells kept occupied because the car came too close to them
    /// ([`SessionConfig::remember_contacts`]).
    pub fn contact_cells(&self) -> u64 {
        self.contact_cells
    }

    /// Regions reached so far, in order.
    pub fn goals_reached(&self) -> &[String] {
        &self.goals_reached
    }

    /// An answer that stops the car without looking at a frame (e.g. when the server is too
    /// busy to process it).
    pub fn stop_answer(&self, reason: Reason) -> Answer {
        Answer {
            camera_pan_rad: (self.max_pan_rad > 0.0).then_some(0.0),
            steering_rad: 0.0,
            speed_m_s: 0.0,
            stop: true,
            reason,
            goals_reached: self.goals_reached.clone(),
            next_goal: None,
            plan_version: self.plan_version,
            timings: StageMs::default(),
            map_cleared: false,
            contact_cells_added: 0,
            partial_plan: false,
            approach_plan: false,
        }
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
    pub fn step_looking(
        &mut self,
        pose: &Pose,
        pan_rad: f64,
        mask: &FloorMask,
        camera: &Intrinsics,
    ) -> Answer {
        let t = Instant::now();
        let contacts_before = self.contact_cells;
        let partial_before = self.partial_plans;
        let approach_before = self.approach_plans;
        let pose2 = Pose2::new(pose.x_m, pose.y_m, pose.yaw_rad);
        let camera_pose = Pose2::new(pose.x_m, pose.y_m, pose.yaw_rad + pan_rad);
        let (mask, camera) = decimate_columns(mask, camera, self.cell_m, self.config.max_range_m);
        let column_opts = ColumnParams {
            solid: self.config.solid,
            ..ColumnParams::default()
        };
        let mut columns = column_distances(&camera, &self.mount, &mask, None, &column_opts);
        if let Some(min_factor) = self.config.overhang_min_factor {
            self.correct_overhangs(&mut columns, &camera_pose, &camera, min_factor);
        }
        let obs = observe_frame(&camera, &self.mount, &mask, &columns, &self.map_opts);
        self.note_seen_near(&obs, &camera_pose);
        self.map.integrate(&obs, &camera_pose);
        self.map.integrate(&self.footprint, &pose2);
        let world = match self.world(pose, false) {
            Ok(w) => w,
            Err(e) => {
                // Sizes and names were checked when the session was made.
                tracing::error!(error = %e, "the planning world could not be built");
                return self.stop_answer(Reason::Internal);
            }
        };
        let mut map_ms = ms(t);
        let mut answer = self.decide(&world, pose);
        if answer.reason == Reason::NoPath {
            // No plan keeps the margin: plan with the car's radius alone (the tracker's
            // collision layer), so that a gap or a goal the margin closes stays reachable.
            // Deciding again does not step the mission run: the car has not moved since.
            answer = self.decide_again(pose, true, answer, &mut map_ms);
        }
        if answer.reason == Reason::NoPath
            && let Some(radius) = self.config.clear_beyond_m
        {
            // Still none: forget the obstacles mapped far from the car (phantoms of a boundary
            // seen from afar may close the room off) and plan again, margin first.
            let t = Instant::now();
            let seen_near = &self.seen_near;
            let reset = self
                .map
                .forget_occupied_beyond_except([pose.x_m, pose.y_m], radius, |i| {
                    seen_near.get(i).copied().unwrap_or(false)
                });
            map_ms += ms(t);
            if reset > 0 {
                tracing::info!(
                    cells = reset,
                    radius_m = radius,
                    "no path: far obstacles forgotten"
                );
                self.map_clears += 1;
                answer = self.decide_margin_first(pose, answer, &mut map_ms);
                answer.map_cleared = true;
            }
        }
        if answer.reason == Reason::NoPath && self.config.partial_plans {
            // Nothing satisfies the whole mission, with the margin or without: plan for the
            // part of it the map allows, margin first.
            self.plan_for = PlanFor::Part;
            answer = self.decide_margin_first(pose, answer, &mut map_ms);
            self.plan_for = PlanFor::Mission;
        }
        if answer.reason == Reason::NoPath && self.config.approach_closed_goals {
            // Still nothing: drive towards the goals not reached, margin first, to look at
            // what closes them off from nearer.
            self.plan_for = PlanFor::Approach;
            answer = self.decide_margin_first(pose, answer, &mut map_ms);
            self.plan_for = PlanFor::Mission;
        }
        answer.timings.map = map_ms;
        answer.contact_cells_added = self.contact_cells - contacts_before;
        answer.partial_plan = self.partial_plans > partial_before;
        answer.approach_plan = self.approach_plans > approach_before;
        answer.camera_pan_rad =
            (self.max_pan_rad > 0.0).then(|| self.pan_for(&world, pose, &answer));
        answer
    }

    /// Where a pan-mounted camera should look after `answer`: along the plan
    /// ([`SessionConfig::pan_lookahead_m`] ahead) while driving forwards on it, straight ahead
    /// otherwise (stopped, backing off, creeping away).
    /// `world` is any planning world of the session (they share the grid frame).
    fn pan_for(&self, world: &World, pose: &Pose, answer: &Answer) -> f64 {
        let driving = matches!(answer.reason, Reason::Tracking | Reason::Replanned);
        let Some(active) = self.active.as_ref().filter(|_| driving && !answer.stop) else {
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

    /// Marks the cells of `obs` (seen from `pose`) seen occupied from within
    /// [`SessionConfig::clear_keep_seen_within_m`] of the camera.
    /// Nothing is marked when the cells are not kept (`seen_near` empty).
    fn note_seen_near(&mut self, obs: &FrameObservation, pose: &Pose2) {
        let Some(range) = self.config.clear_keep_seen_within_m else {
            return;
        };
        if self.seen_near.is_empty() {
            return;
        }
        for p in obs.occupied.iter().filter(|p| p.range_m() <= range) {
            let [x, y] = pose.to_world(p.forward_m, p.left_m);
            if let Some(i) = self.map.index_at(x, y) {
                self.seen_near[i] = true;
            }
        }
    }

    /// Decides again on the current map (after a `NoPath` answer `first`), `tight` as in
    /// [`Session::world`]; the world's time is added to `map_ms`, the stage times of both
    /// decisions are summed. `first` stands when the world cannot be built.
    fn decide_again(
        &mut self,
        pose: &Pose,
        tight: bool,
        first: Answer,
        map_ms: &mut f64,
    ) -> Answer {
        let t = Instant::now();
        let Ok(world) = self.world(pose, tight) else {
            return first;
        };
        *map_ms += ms(t);
        let retry = self.decide(&world, pose);
        Answer {
            timings: StageMs {
                plan: first.timings.plan + retry.timings.plan,
                control: first.timings.control + retry.timings.control,
                ..retry.timings
            },
            ..retry
        }
    }

    /// [`Session::decide_again`] with the planner's margin, then, still `NoPath`, without it.
    fn decide_margin_first(&mut self, pose: &Pose, first: Answer, map_ms: &mut f64) -> Answer {
        let answer = self.decide_again(pose, false, first, map_ms);
        if answer.reason == Reason::NoPath {
            return self.decide_again(pose, true, answer, map_ms);
        }
        answer
    }

    /// Maps the overhangs among this frame's boundary `columns` (seen from `pose` through
    /// `camera`) nearer ([`SessionConfig::overhang_min_factor`]), and keeps the frame's
    /// boundary for the next frames. A column counts when the median factor of it and its
    /// two neighbours on each side (at least three found) is at least `min_factor`, and the
    /// estimate moved more than twice what one image row of error would give at its range
    /// (`range^2 / (h fy)`) plus a centimetre.
    fn correct_overhangs(
        &mut self,
        columns: &mut [ColumnDistance],
        pose: &Pose2,
        camera: &Intrinsics,
        min_factor: f64,
    ) {
        let trace = BoundaryTrace {
            camera_m: [pose.x, pose.y],
            points_m: columns
                .iter()
                .map(|c| match c.boundary {
                    Boundary::Row(_) => c
                        .flat_floor_point
                        .map(|p| pose.to_world(p.forward_m, p.left_m)),
                    _ => None,
                })
                .collect(),
        };
        let moved = |t: &BoundaryTrace| (t.camera_m[0] - pose.x).hypot(t.camera_m[1] - pose.y);
        if let Some(previous) = self
            .traces
            .iter()
            .rev()
            .find(|t| moved(t) >= PARALLAX_BASELINE_M)
        {
            let baseline = moved(previous);
            let factors = height_factors(&trace, previous, &ParallaxParams::default());
            let n = columns.len();
            for (i, column) in columns.iter_mut().enumerate() {
                let mut window: Vec<f64> = factors[i.saturating_sub(2)..(i + 3).min(n)]
                    .iter()
                    .flatten()
                    .copied()
                    .collect();
                let Some(range) = column.flat_floor_m else {
                    continue;
                };
                if window.len() < 3 {
                    continue;
                }
                window.sort_by(f64::total_cmp);
                let k = window[window.len() / 2];
                let row_error_m = range * range / (self.mount.height_m * camera.fy.max(1.0));
                if k >= min_factor && (k - 1.0) * baseline >= 2.0 * row_error_m + 0.01 {
                    let corrected = range / k;
                    if column.flow_m.is_none_or(|f| f > corrected) {
                        column.flow_m = Some(corrected);
                        column.agree = false;
                        self.overhang_columns += 1;
                    }
                }
            }
        }
        self.traces.push_back(trace);
        if self.traces.len() > PARALLAX_HISTORY {
            self.traces.pop_front();
        }
    }

    /// The planning world of the current map, shaped around the car at `pose`; `tight`
    /// drops the planner's margin (its layer is the car's radius and half a cell). Its point
    /// checks, which the tracker makes, measure the car's radius from the point to each
    /// occupied cell's square ([`Clearance`]), relieved near a car that already stands nearer.
    fn world(&self, pose: &Pose, tight: bool) -> Result<World, groundnav_plan::world::WorldError> {
        let (w, h) = (self.width, self.height);
        let grid = self.map.to_grid();
        let mut occupied: Vec<bool> = grid
            .cells()
            .iter()
            .zip(&self.fixed)
            .zip(&self.contacts)
            .map(|((&c, &f), &t)| c == Cell::Occupied || f || t)
            .collect();
        // The car's footprint is free (map cells only; a declared obstacle stays).
        let car = grid.cell_at(pose.x_m, pose.y_m);
        // An occupied cell's obstacle may reach its edge: half a cell more than the radius
        // between cell centres.
        let r_cells = self.radius_m / self.cell_m + 0.5;
        if let Some((cc, cr)) = car {
            for_disc(cc, cr, 0.5, w, h, |i| occupied[i] &= self.fixed[i]);
        }
        let margin_cells = self.planner_layer_cells();
        // Near a car that already stands within an obstacle's layer, within this many cells of
        // it, the cells (and points) at least as clear as the car are allowed.
        let relief_window = margin_cells.ceil() + 2.0;
        let mut hard = inflate(&occupied, w, h, r_cells);
        let mut soft = if tight {
            hard.clone()
        } else {
            inflate(&occupied, w, h, margin_cells)
        };
        if let Some((cc, cr)) = car
            && soft[cr * w + cc]
        {
            // Free the cells near the car that are at least as clear of obstacles as the car.
            let win = relief_window as isize;
            let reach = win + margin_cells.ceil() as isize + 1;
            let (c0, r0) = (cc as isize, cr as isize);
            let mut near = Vec::new();
            for r in (r0 - reach).max(0)..=(r0 + reach).min(h as isize - 1) {
                for c in (c0 - reach).max(0)..=(c0 + reach).min(w as isize - 1) {
                    if occupied[r as usize * w + c as usize] {
                        near.push((c, r));
                    }
                }
            }
            let clearance = |c: isize, r: isize| {
                near.iter()
                    .map(|&(oc, or)| (((oc - c).pow(2) + (or - r).pow(2)) as f64).sqrt())
                    .fold(f64::INFINITY, f64::min)
            };
            let own = clearance(c0, r0);
            for r in (r0 - win).max(0)..=(r0 + win).min(h as isize - 1) {
                for c in (c0 - win).max(0)..=(c0 + win).min(w as isize - 1) {
                    let i = r as usize * w + c as usize;
                    if !occupied[i] && clearance(c, r) >= own - 1e-9 {
                        hard[i] = false;
                        soft[i] = false;
                    }
                }
            }
        }
        let mut regions = self.regions.clone();
        if let Some(last) = regions.last_mut() {
            last.shape = RegionShape::Cells(
                occupied
                    .iter()
                    .enumerate()
                    .filter(|(_, o)| **o)
                    .map(|(i, _)| [i % w, h - 1 - i / w])
                    .collect(),
            );
        }
        let world = World::with_layers(w, h, self.cell_m, self.origin_m, hard, soft, regions)?;
        let car_point = world.from_metres([pose.x_m, pose.y_m]);
        let clearance = Clearance::new(w, h, occupied, self.radius_m / self.cell_m)?
            .relieved_around(car_point, relief_window);
        world.with_clearance(clearance)
    }

    fn obs_bit(&self) -> u64 {
        1u64 << (self.regions.len() - 1)
    }

    fn note_entry(&mut self, world: &World, prev: u64, now: u64, changed: bool) {
        for (k, r) in world.regions().iter().enumerate() {
            let bit = 1u64 << k;
            if now & bit != 0
                && prev & bit == 0
                && self.positive.contains(&r.name)
                && (changed || !self.seen.contains(&r.name))
            {
                self.goals_reached.push(r.name.clone());
                self.seen.insert(r.name.clone());
            }
        }
    }

    /// Steps the mission run along the car's motion; true when its state changed.
    fn advance_run(
        &mut self,
        world: &World,
        point: [f64; 2],
        mask_of: impl Fn(usize) -> u64,
    ) -> bool {
        let cell_index = |p: [f64; 2]| world.cell_of(p[0], p[1]).map(|(c, r)| world.index(c, r));
        let Some(here) = cell_index(point) else {
            return false;
        };
        let Some(run) = self.run.as_mut() else {
            let run = match MissionRun::new(&self.mission.automaton, world, mask_of(here)) {
                Ok(r) => r,
                Err(_) => return false,
            };
            self.run = Some(run);
            let m = mask_of(here);
            self.note_entry(world, 0, m, true);
            self.last_mask = m;
            return true;
        };
        let from = self.last_point.unwrap_or(point);
        let len = ((point[0] - from[0]).powi(2) + (point[1] - from[1]).powi(2)).sqrt();
        let samples = ((len / 0.25).ceil() as usize).clamp(1, 4000);
        let mut last = cell_index(from);
        let mut changed_any = false;
        let mut entries = Vec::new();
        for s in 1..=samples {
            let t = s as f64 / samples as f64;
            let p = [
                from[0] + t * (point[0] - from[0]),
                from[1] + t * (point[1] - from[1]),
            ];
            let Some(c) = cell_index(p) else { continue };
            if Some(c) == last {
                continue;
            }
            last = Some(c);
            let m = mask_of(c);
            let step = run.step(m);
            if step == RunStep::Violated {
                tracing::debug!(
                    cell = c,
                    "the trajectory violates the mission here; letter ignored"
                );
            }
            let changed = step == RunStep::Changed;
            changed_any |= changed;
            entries.push((m, changed));
        }
        for (m, changed) in entries {
            let prev = self.last_mask;
            self.note_entry(world, prev, m, changed);
            self.last_mask = m;
        }
        changed_any
    }

    fn decide(&mut self, world: &World, pose: &Pose) -> Answer {
        let mut timings = StageMs::default();
        let point = world.from_metres([pose.x_m, pose.y_m]);
        let Some((col, row)) = world.cell_of(point[0], point[1]) else {
            self.last_point = None;
            return self.stop_answer(Reason::OutsideArea);
        };
        let here = world.index(col, row);
        let obs_bit = self.obs_bit();
        let masks = world.region_masks().to_vec();
        let mask_of = |i: usize| masks[i] & !obs_bit;
        let progressed = self.advance_run(world, point, mask_of);
        self.last_point = Some(point);
        let Some(run) = self.run.as_ref() else {
            return self.stop_answer(Reason::NoPath);
        };
        if run.started() && run.can_stay(mask_of(here)) {
            self.active = None;
            return Answer {
                timings,
                ..self.stop_answer(Reason::Done)
            };
        }
        let plan_pose = PlanPose {
            x_m: pose.x_m,
            y_m: pose.y_m,
            heading_rad: pose.yaw_rad,
        };
        if self.reversing_left > 0 {
            self.reversing_left -= 1;
            if let Some(answer) = self.back_off(world, plan_pose, timings) {
                return answer;
            }
            self.reversing_left = 0;
        }
        let blocked_ahead = self.active.as_ref().is_some_and(|a| {
            a.cells[a.progress.vertex.min(a.cells.len())..]
                .iter()
                .any(|&c| world.blocked()[c])
        });
        let approaching = self.active.as_ref().is_some_and(|a| a.approach);
        let mut replan = self.active.is_none() || progressed || blocked_ahead || approaching;
        let mut replanned = false;
        let mut decision = None;
        for _ in 0..2 {
            if replan {
                let t = Instant::now();
                let ok = self.replan(world, (col, row));
                timings.plan += ms(t);
                if !ok {
                    return Answer {
                        timings,
                        ..self.stop_answer(Reason::NoPath)
                    };
                }
                replanned = true;
            }
            let t = Instant::now();
            let Some(active) = self.active.as_mut() else {
                break;
            };
            let d = self
                .stepper
                .decide(world, &active.track, &mut active.progress, plan_pose);
            timings.control += ms(t);
            let off = d.off_path_cells * self.cell_m > self.config.replan_off_path_m;
            if (d.completed || off) && !replanned {
                replan = true;
                continue;
            }
            decision = Some(d);
            break;
        }
        let Some(d) = decision else {
            return Answer {
                timings,
                ..self.stop_answer(Reason::NoPath)
            };
        };
        if d.completed {
            return Answer {
                timings,
                ..self.stop_answer(Reason::NoPath)
            };
        }
        let next_goal = self.next_goal(world);
        if d.forced {
            // Already within the car's radius of a mapped obstacle (seen late): every motion
            // stays too close. Back off first (the car has a reversible motor, and behind it
            // lies the floor it came over), for several periods, then plan again from there;
            // else creep off forwards along a motion that touches nothing; else stop.
            if self.config.remember_contacts {
                self.remember_contacts(pose);
            }
            self.back_off_aim = Some(world.to_metres(d.aim));
            let repeated = self.back_off_starts.iter().any(|p| {
                (p.x_m - plan_pose.x_m).hypot(p.y_m - plan_pose.y_m) <= REPEAT_BACK_OFF_M
                    && angle_between(p.heading_rad, plan_pose.heading_rad) <= REPEAT_BACK_OFF_RAD
            });
            self.back_off_turning = self.config.back_off_toward_aim
                || (self.config.turn_on_repeated_back_off && repeated);
            if self.back_off_starts.len() == BACK_OFF_HISTORY {
                self.back_off_starts.pop_front();
            }
            self.back_off_starts.push_back(plan_pose);
            if self.config.reverse_periods > 0
                && let Some(answer) = self.back_off(world, plan_pose, timings)
            {
                self.reversing_left = self.config.reverse_periods - 1;
                return answer;
            }
            if let Some(u) = self.escape(world, plan_pose, 0.5, None) {
                return Answer {
                    steering_rad: u,
                    speed_m_s: 0.5 * self.speed_m_s,
                    stop: false,
                    reason: Reason::Escaping,
                    goals_reached: self.goals_reached.clone(),
                    next_goal,
                    plan_version: self.plan_version,
                    timings,
                    map_cleared: false,
                    contact_cells_added: 0,
                    partial_plan: false,
                    approach_plan: false,
                    camera_pan_rad: None,
                };
            }
            return Answer {
                next_goal,
                timings,
                ..self.stop_answer(Reason::Blocked)
            };
        }
        Answer {
            steering_rad: d.input_rad.clamp(-self.max_steer_rad, self.max_steer_rad),
            speed_m_s: self.speed_m_s,
            stop: false,
            reason: if replanned {
                Reason::Replanned
            } else {
                Reason::Tracking
            },
            goals_reached: self.goals_reached.clone(),
            next_goal,
            plan_version: self.plan_version,
            timings,
            map_cleared: false,
            contact_cells_added: 0,
            partial_plan: false,
            approach_plan: false,
            camera_pan_rad: None,
        }
    }

    /// Keeps the mapped obstacles the car is too close to occupied for good
    /// ([`SessionConfig::remember_contacts`]): the occupied cells within the car's radius,
    /// one period's travel and a cell of its position (counted in `contact_cells`).
    fn remember_contacts(&mut self, pose: &Pose) {
        let grid = self.map.to_grid();
        let Some((col, row)) = grid.cell_at(pose.x_m, pose.y_m) else {
            return;
        };
        // The cells whose inflation can reach one period's motion: the radius and half a
        // cell (the tracker's layer), the travel, and half a cell for the grid's rounding.
        let reach_m = self.radius_m + self.speed_m_s * self.config.period_s + self.cell_m;
        let cells = grid.cells();
        let mut added = 0;
        for_disc(
            col,
            row,
            reach_m / self.cell_m,
            self.width,
            self.height,
            |i| {
                if cells[i] == Cell::Occupied && !self.contacts[i] {
                    self.contacts[i] = true;
                    added += 1;
                }
            },
        );
        self.contact_cells += added;
    }

    fn replan(&mut self, world: &World, start: (usize, usize)) -> bool {
        let Some(run) = self.run.as_ref() else {
            return false;
        };
        let states = run.started().then(|| run.states());
        let result = match self.plan_for {
            PlanFor::Approach => {
                let target = self.unreached_goal_cells(world);
                let approach = self.planner.plan_approach(
                    world,
                    run.automaton(),
                    start,
                    states,
                    &target,
                    APPROACH_MIN_GAIN_M / self.cell_m,
                );
                if approach.is_ok() {
                    self.approach_plans += 1;
                    tracing::debug!("no plan for the mission: an approach plan");
                }
                approach
            }
            PlanFor::Part => {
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
            PlanFor::Mission => match states {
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
                    approach: self.plan_for == PlanFor::Approach,
                });
                self.plan_version += 1;
                true
            }
            Err(e) => {
                tracing::debug!(error = %e, "no plan from the car's cell");
                self.active = None;
                false
            }
        }
    }

    /// The cells of the mission's regions not reached yet (of all of them once every one has
    /// been), one flag per cell of `world`.
    fn unreached_goal_cells(&self, world: &World) -> Vec<bool> {
        let bits = |all: bool| -> u64 {
            world
                .regions()
                .iter()
                .enumerate()
                .filter(|(_, r)| {
                    self.positive.contains(&r.name) && (all || !self.seen.contains(&r.name))
                })
                .fold(0, |m, (k, _)| m | 1u64 << k)
        };
        let wanted = match bits(false) {
            0 => bits(true),
            some => some,
        };
        world
            .region_masks()
            .iter()
            .map(|m| m & wanted != 0)
            .collect()
    }

    /// One period of backing off at the cruise speed, when a reversing motion stays
    /// clear ([`Session::escape`]); the plan is dropped so that the car plans again from
    /// where it stops reversing.
    fn back_off(&mut self, world: &World, pose: PlanPose, timings: StageMs) -> Option<Answer> {
        let toward = self.back_off_aim.filter(|_| self.back_off_turning);
        // A turning back-off swings the car's back off the trail it came on: only over floor
        // the map has seen; when no turning motion keeps to it, the car reverses as usual.
        let u = self
            .escape(world, pose, -1.0, toward)
            .or_else(|| toward.and_then(|_| self.escape(world, pose, -1.0, None)))?;
        self.active = None;
        Some(Answer {
            steering_rad: u,
            speed_m_s: -self.speed_m_s,
            stop: false,
            reason: Reason::Reversing,
            goals_reached: self.goals_reached.clone(),
            next_goal: None,
            plan_version: self.plan_version,
            timings,
            map_cleared: false,
            contact_cells_added: 0,
            partial_plan: false,
            approach_plan: false,
            camera_pan_rad: None,
        })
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
        let obs = self.obs_bit();
        let masks = world.region_masks();
        let reach = ((self.radius_m + self.config.margin_m) / self.cell_m).ceil() as isize + 2;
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
        let grid = toward.map(|_| self.map.to_grid());
        let footprint_m = self.radius_m;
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
                footprint_m / self.cell_m,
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

    /// The planner's layer round an occupied cell, in cells between cell centres: the car's
    /// radius, the margin, and half a cell (an obstacle may reach its cell's edge).
    fn planner_layer_cells(&self) -> f64 {
        (self.radius_m + self.config.margin_m) / self.cell_m + 0.5
    }

    /// The first mission region among the gates still ahead on the plan.
    fn next_goal(&self, world: &World) -> Option<String> {
        let a = self.active.as_ref()?;
        a.track.gates[a.progress.gates_passed.min(a.track.gates.len())..]
            .iter()
            .find_map(|g| {
                world
                    .region_names(g.mask & !self.obs_bit())
                    .into_iter()
                    .find(|n| self.positive.contains(n))
            })
    }
}

/// Every `s`-th column of `mask` (the middle one of each block of `s`, `s` odd) and the
/// intrinsics of that narrower image, with `s` as large as keeps neighbouring columns within
/// half a cell of each other at `max_range_m` (at most 9). Mapping cost is per column, and a
/// 640-pixel-wide frame has about five columns per 5 cm cell at 2.5 m.
fn decimate_columns(
    mask: &FloorMask,
    k: &Intrinsics,
    cell_m: f64,
    max_range_m: f64,
) -> (FloorMask, Intrinsics) {
    let fit = (0.5 * cell_m * k.fx / max_range_m.max(1e-3)).floor() as usize;
    let mut s = fit.clamp(1, 9);
    if s.is_multiple_of(2) {
        s -= 1;
    }
    let w = mask.width() / s;
    if s == 1 || w < 2 {
        return (mask.clone(), *k);
    }
    let half = (s - 1) / 2;
    let narrow = FloorMask::from_fn(w, mask.height(), |i, y| mask.is_floor(s * i + half, y));
    let kn = Intrinsics {
        width: w as u32,
        height: k.height,
        fx: k.fx / s as f64,
        fy: k.fy,
        cx: (k.cx - half as f64) / s as f64,
        cy: k.cy,
    };
    (narrow, kn)
}

/// Calls `f` with the flat index of every cell within `radius` cells of `(col, row)`.
fn for_disc(col: usize, row: usize, radius: f64, w: usize, h: usize, mut f: impl FnMut(usize)) {
    let r = radius.floor() as isize;
    let (c0, r0) = (col as isize, row as isize);
    for dr in -r..=r {
        for dc in -r..=r {
            let (c, rr) = (c0 + dc, r0 + dr);
            if c < 0 || rr < 0 || c >= w as isize || rr >= h as isize {
                continue;
            }
            if ((dc * dc + dr * dr) as f64) <= radius * radius {
                f(rr as usize * w + c as usize);
            }
        }
    }
}

/// The absolute difference of two angles, radians in `[0, π]`.
fn angle_between(a: f64, b: f64) -> f64 {
    wrap_angle(a - b).abs()
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

#[cfg(test)]
mod tests {
    use super::super::hello::tests::hello;
    use super::super::hello::{HelloLimits, validate};
    use super::*;

    fn session() -> Session {
        session_with(SessionConfig::default())
    }

    fn session_with(config: SessionConfig) -> Session {
        let setup = validate(&hello(), &HelloLimits::default()).unwrap();
        Session::new(setup, config).unwrap()
    }

    /// The default configuration with partial plans on.
    fn partial() -> SessionConfig {
        SessionConfig {
            partial_plans: true,
            ..stopping()
        }
    }

    /// The default configuration without approach plans: a car with no plan stops.
    fn stopping() -> SessionConfig {
        SessionConfig {
            approach_closed_goals: false,
            ..SessionConfig::default()
        }
    }

    fn pose(x: f64, y: f64, yaw: f64) -> Pose {
        Pose {
            x_m: x,
            y_m: y,
            yaw_rad: yaw,
        }
    }

    /// Floor on every row below `first_floor_row` (all rows when 0).
    fn mask_from_row(k: &Intrinsics, first_floor_row: usize) -> FloorMask {
        FloorMask::from_fn(k.width as usize, k.height as usize, |_, y| {
            y >= first_floor_row
        })
    }

    #[test]
    fn a_floor_mask_maps_free_floor_ahead_and_an_obstacle_at_its_edge() {
        let mut s = session();
        let k = *s.camera();
        // Floor from row 200 down: the boundary (first non-floor pixel) is row 199.
        let mask = mask_from_row(&k, 200);
        let mount = s.mount;
        let edge = mount.pixel_to_floor(&k, k.cx, 199.5).unwrap()[0];
        let near = mount.pixel_to_floor(&k, k.cx, 479.0).unwrap()[0];
        assert!(edge > 0.5 && edge < 2.0, "edge at {edge} m");
        let a = s.step(&pose(1.0, 1.5, 0.0), &mask, &k);
        assert!(!a.stop, "{a:?}");
        // Free between the nearest visible floor and the edge, straight ahead (+x).
        for f in [near + 0.1, 0.5 * (near + edge), edge - 0.06] {
            let l = s.log_odds_at(1.0 + f, 1.5).unwrap();
            assert_eq!(l, -0.4, "free once at {f} m ahead");
        }
        // Occupied at the edge, unknown beyond it and behind the car's footprint.
        assert_eq!(s.log_odds_at(1.0 + edge, 1.5).unwrap(), 0.85);
        assert_eq!(s.log_odds_at(1.0 + edge + 0.2, 1.5).unwrap(), 0.0);
        assert_eq!(s.log_odds_at(0.6, 1.5).unwrap(), 0.0);
        // The footprint is free.
        assert_eq!(s.log_odds_at(1.0, 1.5).unwrap(), -0.4);
        // Facing +y instead, the same mask maps to the north.
        s.step(&pose(1.0, 1.5, std::f64::consts::FRAC_PI_2), &mask, &k);
        assert_eq!(s.log_odds_at(1.0, 1.5 + edge).unwrap(), 0.85);
    }

    #[test]
    fn the_tracker_checks_a_point_against_the_radius_from_each_obstacle_cells_square() {
        // A wall mapped ahead; the planning world's point checks (which the tracker makes for
        // each motion) must say whether the point itself comes nearer than the car's radius
        // to an occupied cell's square, not whether its cell is in the inflated layer.
        let mut s = session();
        let k = *s.camera();
        let at = pose(1.0, 1.5, 0.0);
        s.step(&at, &mask_from_row(&k, 200), &k);
        let world = s.world(&at, false).unwrap();
        let grid = s.map.to_grid();
        let occupied: Vec<[f64; 2]> = (0..grid.cells().len())
            .filter(|&i| grid.cells()[i] == Cell::Occupied)
            .map(|i| world.centre(i % grid.width(), i / grid.width()))
            .collect();
        assert!(occupied.len() > 5, "{} occupied cells", occupied.len());
        let radius = s.radius_m / s.cell_m;
        let (mut checked, mut unlike_layer) = (0, 0);
        for &[ox, oy] in &occupied {
            for a in 0..24 {
                for b in 0..24 {
                    let (x, y) = (ox - 3.0 + 0.26 * a as f64, oy - 3.0 + 0.26 * b as f64);
                    let d = occupied
                        .iter()
                        .map(|&[cx, cy]| {
                            let dx = ((cx - x).abs() - 0.5).max(0.0);
                            let dy = ((cy - y).abs() - 0.5).max(0.0);
                            dx.hypot(dy)
                        })
                        .fold(f64::INFINITY, f64::min);
                    if (d - radius).abs() < 1e-6 {
                        continue;
                    }
                    assert_eq!(world.point_impassable(x, y), d < radius, "({x}, {y}) d {d}");
                    checked += 1;
                    let (c, r) = world.cell_of(x, y).unwrap();
                    unlike_layer +=
                        (world.impassable()[world.index(c, r)] != (d < radius)) as usize;
                }
            }
        }
        assert!(
            checked > 1000 && unlike_layer > 0,
            "{checked} {unlike_layer}"
        );
    }

    /// A session whose hello declares a pan servo of `max_pan_rad`.
    fn panned_session(max_pan_rad: f64) -> Session {
        let mut h = hello();
        h.camera.max_pan_rad = Some(max_pan_rad);
        let setup = validate(&h, &HelloLimits::default()).unwrap();
        Session::new(setup, SessionConfig::default()).unwrap()
    }

    #[test]
    fn a_panned_frame_is_mapped_along_the_camera_and_the_footprint_stays_put() {
        let mut s = panned_session(1.0);
        let k = *s.camera();
        let mask = mask_from_row(&k, 200);
        let edge = s.mount.pixel_to_floor(&k, k.cx, 199.5).unwrap()[0];
        // Facing +x with the camera panned 0.8 rad to the left.
        let pan = 0.8f64;
        s.step_looking(&pose(1.0, 1.0, 0.0), pan, &mask, &k);
        let (c, sn) = (pan.cos(), pan.sin());
        assert_eq!(
            s.log_odds_at(1.0 + edge * c, 1.0 + edge * sn).unwrap(),
            0.85
        );
        let mid = 0.5 * edge;
        assert_eq!(s.log_odds_at(1.0 + mid * c, 1.0 + mid * sn).unwrap(), -0.4);
        // Nothing is mapped straight ahead of the car, where the camera did not look.
        assert_eq!(s.log_odds_at(1.0 + edge, 1.0).unwrap(), 0.0);
        assert_eq!(s.log_odds_at(1.0 + mid, 1.0).unwrap(), 0.0);
        // The footprint is the car's own cell.
        assert_eq!(s.log_odds_at(1.0, 1.0).unwrap(), -0.4);
    }

    #[test]
    fn a_pan_servo_is_pointed_along_the_plan_and_a_fixed_camera_gets_none() {
        // The car stands in s (south-west corner) facing north; g1 lies east, g3 north. The
        // plan's first goal decides where it heads; the camera looks where the plan goes
        // 0.6 m on, within the servo's range.
        let mut s = panned_session(1.0);
        let k = *s.camera();
        let mask = mask_from_row(&k, 0);
        let p = pose(0.4, 0.4, std::f64::consts::FRAC_PI_2);
        let a = s.step_looking(&p, 0.0, &mask, &k);
        assert!(!a.stop, "{a:?}");
        let pan = a.camera_pan_rad.expect("a pan servo gets a pan");
        assert!(pan.abs() < 1.0, "not at the servo's limit here: {pan}");
        // The camera's ray passes through the plan within 0.6 m of the car: some point of
        // the ray lies on the path's polyline (the plan's vertices in metres).
        let active = s.active.as_ref().unwrap();
        let path: Vec<[f64; 2]> = active.track.points[active.progress.vertex..]
            .iter()
            .map(|q| {
                [
                    s.origin_m[0] + q[0] * s.cell_m,
                    s.origin_m[1] + q[1] * s.cell_m,
                ]
            })
            .collect();
        let to_segment = |x: [f64; 2], a: [f64; 2], b: [f64; 2]| {
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len2 = (dx * dx + dy * dy).max(1e-12);
            let t = (((x[0] - a[0]) * dx + (x[1] - a[1]) * dy) / len2).clamp(0.0, 1.0);
            (x[0] - a[0] - t * dx).hypot(x[1] - a[1] - t * dy)
        };
        let dir = p.yaw_rad + pan;
        let nearest = (50..=600)
            .map(|mm| {
                let r = mm as f64 / 1000.0;
                let x = [0.4 + r * dir.cos(), 0.4 + r * dir.sin()];
                path.windows(2)
                    .map(|w| to_segment(x, w[0], w[1]))
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(f64::INFINITY, f64::min);
        assert!(nearest < 2e-3, "the camera looks {nearest} m off the plan");
        // Stopped (outside the area), the camera is centred.
        let out = s.step_looking(&pose(-5.0, -5.0, 0.0), 0.0, &mask, &k);
        assert_eq!(out.reason, Reason::OutsideArea);
        assert_eq!(out.camera_pan_rad, Some(0.0));
        // A fixed camera gets no pan at all.
        let mut fixed = session();
        let a = fixed.step(&p, &mask, &k);
        assert_eq!(a.camera_pan_rad, None);
        assert_eq!(fixed.stop_answer(Reason::Overloaded).camera_pan_rad, None);
    }

    /// Drives straight along +x from (1.0, 1.5) in three frames 7.5 cm apart towards an edge
    /// `height_m` above the floor whose face is 0.60 m ahead of the first frame's camera, the
    /// floor seen up to the edge (a cabinet on legs when the height is above 0), and returns
    /// the map's occupied cells straight ahead after the last frame (metres ahead of it).
    fn drive_at_an_edge(config: SessionConfig, height_m: f64) -> (Vec<f64>, u64) {
        let mut s = session_with(config);
        let k = *s.camera();
        let mount = s.mount;
        let factor = mount.height_m / (mount.height_m - height_m);
        let mut last_x = 0.0;
        for i in 0..3 {
            let x = 1.0 + 0.075 * i as f64;
            // The edge appears where the floor point `factor` times as far does.
            let ahead = 0.60 - 0.075 * i as f64;
            let (_, v) = mount.floor_to_pixel(&k, factor * ahead, 0.0).unwrap();
            s.step(
                &pose(x, 1.5, 0.0),
                &mask_from_row(&k, v.ceil() as usize),
                &k,
            );
            last_x = x;
        }
        let occupied = (0..150)
            .map(|j| 0.01 * j as f64)
            .filter(|&f| s.log_odds_at(last_x + f, 1.5).is_some_and(|l| l > 0.0))
            .collect();
        (occupied, s.overhang_columns())
    }

    #[test]
    fn an_overhang_is_mapped_where_it_is_once_the_car_has_moved() {
        let off = SessionConfig {
            overhang_min_factor: None,
            ..SessionConfig::default()
        };
        let low = SessionConfig {
            overhang_min_factor: Some(1.25),
            ..SessionConfig::default()
        };
        // A wall standing on the floor, its face 0.45 m ahead of the last frame: the map marks
        // the cells a few centimetres either side of it, with or without the parallax.
        let (wall, _) = drive_at_an_edge(off.clone(), 0.0);
        assert!(
            !wall.is_empty() && wall.iter().all(|&f| (f - 0.45).abs() <= 0.045),
            "{wall:?}"
        );
        assert_eq!(drive_at_an_edge(low.clone(), 0.0), (wall.clone(), 0));
        assert_eq!(drive_at_an_edge(SessionConfig::default(), 0.0), (wall, 0));
        // An edge 4.5 cm up (factor 1.8) is mapped at 0.81 m and beyond by flat-floor
        // geometry alone, and at the face by its parallax once the car has moved 15 cm (the
        // cells beyond it, marked from the first two frames, lie under the cabinet).
        let (plain, _) = drive_at_an_edge(off, 0.045);
        assert!(plain.iter().all(|&f| f > 0.75), "{plain:?}");
        // Every column of the last frame (the first two had moved less than the baseline).
        let s = session();
        let k = *s.camera();
        let (narrow, _) =
            decimate_columns(&mask_from_row(&k, 300), &k, s.cell_m, s.config.max_range_m);
        for config in [low, SessionConfig::default()] {
            let (seen, columns) = drive_at_an_edge(config, 0.045);
            assert_eq!(columns, narrow.width() as u64);
            let near: Vec<f64> = seen.iter().copied().filter(|&f| f < 0.75).collect();
            assert!(
                !near.is_empty() && near.iter().all(|&f| (f - 0.45).abs() <= 0.045),
                "{seen:?}"
            );
        }
    }

    #[test]
    fn floor_and_its_end_are_mapped_within_one_and_a_half_metres_by_default() {
        // The floor ends along the image row of a point 2.2 m straight ahead: the default
        // session maps the floor free up to 1.5 m and not beyond, and the end not at all; with
        // the ranges of before (2.5 m and 2.0 m) the floor is free up to the end and the end is
        // still not an obstacle (beyond 2.0 m).
        let scan = |config: SessionConfig| {
            let mut s = session_with(config);
            let k = *s.camera();
            let mount = s.mount;
            let (_, v) = mount.floor_to_pixel(&k, 2.2, 0.0).unwrap();
            s.step(
                &pose(1.0, 1.5, 0.0),
                &mask_from_row(&k, v.ceil() as usize),
                &k,
            );
            let at = |f: f64| s.log_odds_at(1.0 + f, 1.5).unwrap_or(0.0);
            let free_to = (30..250)
                .map(|j| 0.01 * j as f64)
                .take_while(|&f| at(f) < 0.0)
                .last()
                .unwrap_or(0.0);
            let occupied = (30..250).filter(|&j| at(0.01 * j as f64) > 0.0).count();
            (free_to, occupied)
        };
        let (free_to, occupied) = scan(SessionConfig::default());
        assert!((1.4..=1.5).contains(&free_to), "free to {free_to} m");
        assert_eq!(occupied, 0);
        let (free_to, occupied) = scan(SessionConfig {
            max_range_m: 2.5,
            obstacle_range_m: 2.0,
            ..SessionConfig::default()
        });
        assert!((2.1..=2.2).contains(&free_to), "free to {free_to} m");
        assert_eq!(occupied, 0);
    }

    #[test]
    fn speckle_on_the_floor_is_not_an_obstacle_but_a_solid_region_is() {
        let mut s = session();
        let k = *s.camera();
        let mount = s.mount;
        // Floor from row 200 down, with isolated non-floor pixels on every 7th row between
        // 260 and 400 (one row of speckle per 7: never 6 of 8 rows above a pixel).
        let speckled = FloorMask::from_fn(k.width as usize, k.height as usize, |_, y| {
            y >= 200 && !((260..400).contains(&y) && y % 7 == 0)
        });
        s.step(&pose(1.0, 1.5, 0.0), &speckled, &k);
        let edge = mount.pixel_to_floor(&k, k.cx, 199.5).unwrap()[0];
        let speck = mount.pixel_to_floor(&k, k.cx, 301.5).unwrap()[0];
        assert!(speck < edge - 0.1, "speckle at {speck} m, edge at {edge} m");
        assert_eq!(s.log_odds_at(1.0 + speck, 1.5).unwrap(), -0.4);
        assert_eq!(s.log_odds_at(1.0 + edge, 1.5).unwrap(), 0.85);
        // The same rows solid from 294 to 301 (8 rows): an obstacle's foot at row 301.
        let mut s = session();
        let solid = FloorMask::from_fn(k.width as usize, k.height as usize, |_, y| {
            y >= 200 && !(294..=301).contains(&y)
        });
        s.step(&pose(1.0, 1.5, 0.0), &solid, &k);
        assert_eq!(s.log_odds_at(1.0 + speck, 1.5).unwrap(), 0.85);
        assert_eq!(s.log_odds_at(1.0 + edge, 1.5).unwrap(), 0.0);
    }

    #[test]
    fn reaching_g1_is_reported_and_the_car_heads_for_another_goal() {
        let mut s = session();
        let k = *s.camera();
        let open = mask_from_row(&k, 0);
        let a = s.step(&pose(0.4, 0.4, 0.0), &open, &k);
        assert!(!a.stop, "{a:?}");
        assert_eq!(a.reason, Reason::Replanned);
        assert_eq!(a.plan_version, 1);
        assert_eq!(a.goals_reached, vec!["s".to_string()]);
        assert!(a.steering_rad.is_finite() && a.steering_rad.abs() <= 30f64.to_radians() + 1e-9);
        assert_eq!(a.speed_m_s, 0.3);
        let first = a.next_goal.clone().unwrap();
        assert!(["g1", "g2", "g3"].contains(&first.as_str()), "{first}");
        // Same cell again: the plan is kept.
        let b = s.step(&pose(0.41, 0.4, 0.0), &open, &k);
        assert_eq!((b.reason, b.plan_version), (Reason::Tracking, 1));
        // The car is now in g1.
        let c = s.step(&pose(3.4, 0.4, 0.0), &open, &k);
        assert_eq!(c.goals_reached, vec!["s".to_string(), "g1".to_string()]);
        assert_eq!(c.reason, Reason::Replanned);
        assert_eq!(c.plan_version, 2);
        let next = c.next_goal.unwrap();
        assert!(["g2", "g3"].contains(&next.as_str()), "{next}");
    }

    #[test]
    fn back_in_s_after_every_goal_the_car_stops_done() {
        let mut s = session();
        let k = *s.camera();
        let open = mask_from_row(&k, 0);
        for (x, y) in [(0.4, 0.4), (3.4, 0.4), (3.4, 2.6), (0.4, 2.6)] {
            let a = s.step(&pose(x, y, 0.0), &open, &k);
            assert!(!a.stop, "at ({x}, {y}): {a:?}");
        }
        let done = s.step(&pose(0.4, 0.4, 0.0), &open, &k);
        assert!(done.stop && done.speed_m_s == 0.0, "{done:?}");
        assert_eq!(done.reason, Reason::Done);
        assert_eq!(done.goals_reached, ["s", "g1", "g2", "g3", "s"]);
        // Staying there stays done.
        assert_eq!(
            s.step(&pose(0.41, 0.4, 0.0), &open, &k).reason,
            Reason::Done
        );
    }

    #[test]
    fn a_walled_off_goal_answers_no_path_or_a_partial_plan_to_the_others() {
        let mut s = session_with(stopping());
        let k = *s.camera();
        // A wall from (2.8, 0) up to (2.8, 1.0) and along to (4.0, 1.0): g1 (3.2..3.6,
        // 0.2..0.6) is enclosed by it and the area's edges.
        wall_off_g1(&mut s, 0.0..0.0);
        let a = s.step(&pose(0.4, 0.4, 0.0), &mask_from_row(&k, 0), &k);
        assert!(a.stop, "{a:?}");
        assert_eq!(a.reason, Reason::NoPath);
        assert_eq!((a.plan_version, a.partial_plan), (0, false));
        // With partial plans the car drives on to the goals it can reach.
        let mut s = session_with(partial());
        wall_off_g1(&mut s, 0.0..0.0);
        let a = s.step(&pose(0.4, 0.4, 0.0), &mask_from_row(&k, 0), &k);
        assert!(!a.stop, "{a:?}");
        assert_eq!((a.reason, a.plan_version), (Reason::Replanned, 1));
        assert!(a.partial_plan && s.partial_plans() == 1, "{a:?}");
        assert!(matches!(a.next_goal.as_deref(), Some("g2" | "g3")), "{a:?}");
        // The plan is kept while it holds: the next frame from the same pose plans nothing.
        let b = s.step(&pose(0.4, 0.4, 0.0), &mask_from_row(&k, 0), &k);
        assert!(!b.stop && !b.partial_plan, "{b:?}");
        assert_eq!((b.plan_version, s.partial_plans()), (1, 1));
    }

    /// Walls the session knows from the start: x in 2.8..2.9 m below y = 1.0 m but for a gap
    /// of cells whose centres lie in `gap` (metres of y), and y in 0.9..1.0 m east of x = 2.8.
    /// g1 (3.2..3.6, 0.2..0.6) lies behind them.
    fn wall_off_g1(s: &mut Session, gap: std::ops::Range<f64>) {
        let grid = s.map.to_grid();
        for (i, f) in s.fixed.iter_mut().enumerate() {
            let [x, y] = grid.cell_centre(i % grid.width(), i / grid.width());
            let west = (2.8..=2.9).contains(&x) && y <= 1.0 && !gap.contains(&y);
            let north = (0.9..=1.0).contains(&y) && x >= 2.8;
            *f = west || north;
        }
    }

    /// `wall_off_g1`'s walls (no gap) as mapped obstacles instead of declared ones (seen
    /// occupied in two frames: log-odds 1.7), and one mapped obstacle cell at `near`.
    fn map_walls_around_g1(s: &mut Session, near: [f64; 2]) {
        wall_off_g1(s, 0.0..0.0);
        let grid = s.map.to_grid();
        let mut seen = FrameObservation::default();
        for (i, f) in s.fixed.iter_mut().enumerate() {
            if std::mem::take(f) {
                let [x, y] = grid.cell_centre(i % grid.width(), i / grid.width());
                seen.occupied.push(FloorPoint {
                    forward_m: x,
                    left_m: y,
                });
            }
        }
        seen.occupied.push(FloorPoint {
            forward_m: near[0],
            left_m: near[1],
        });
        for _ in 0..2 {
            s.map.integrate(&seen, &Pose2::new(0.0, 0.0, 0.0));
        }
    }

    #[test]
    fn a_closed_off_goal_is_approached_until_the_walls_before_it_clear() {
        let approach = SessionConfig::default();
        let west = pose(0.4, 0.4, std::f64::consts::PI);
        // Walls mapped (not declared) round g1; the extra obstacle cell is out of the way.
        let mut off = session_with(stopping());
        let k = *off.camera();
        let blind = mask_from_row(&k, k.height as usize);
        map_walls_around_g1(&mut off, [0.05, 2.95]);
        let a = off.step(&west, &blind, &k);
        assert_eq!((a.stop, a.reason), (true, Reason::NoPath), "{a:?}");
        // With approach plans the car drives instead, towards a goal it has not reached.
        let mut s = session_with(approach);
        map_walls_around_g1(&mut s, [0.05, 2.95]);
        let a = s.step(&west, &blind, &k);
        assert!(!a.stop, "{a:?}");
        assert_eq!(
            (a.reason, s.approach_plans()),
            (Reason::Replanned, 1),
            "{a:?}"
        );
        assert!(a.approach_plan && !a.partial_plan, "{a:?}");
        // Before the west wall and facing it, the car sees floor through it. Every frame
        // plans the whole mission first and, while the wall stands, approaches again; once
        // the floor seen has cleared the wall, the mission's plan takes over.
        let east = pose(2.4, 0.4, 0.0);
        let floor = mask_from_row(&k, 0);
        let mut approaches = vec![s.approach_plans()];
        let mut cleared = None;
        for frame in 0..12 {
            let a = s.step(&east, &floor, &k);
            assert!(!a.stop, "frame {frame}: {a:?}");
            approaches.push(s.approach_plans());
            assert_eq!(a.approach_plan, approaches[frame + 1] > approaches[frame]);
            if approaches[frame + 1] == approaches[frame] {
                cleared = Some(frame);
                break;
            }
        }
        let cleared = cleared.unwrap_or_else(|| panic!("never cleared: {approaches:?}"));
        assert!(
            cleared >= 1,
            "the wall cleared in one frame: {approaches:?}"
        );
        // The wall's cells are no longer taken for occupied (on the fourth frame of floor).
        assert_eq!(approaches, [1, 2, 3, 4, 4]);
        for y in [0.1, 0.4, 0.7] {
            assert!(s.log_odds_at(2.85, y).unwrap() < s.map_opts.decision_threshold);
        }
        let active = s.active.as_ref().unwrap();
        assert!(!active.approach);
        // The mission's plan goes through where the wall was, to g1.
        assert!(active.cells.iter().any(|&c| {
            let [x, y] = s.map.to_grid().cell_centre(c % s.width, c / s.width);
            (3.2..3.6).contains(&x) && (0.2..0.6).contains(&y)
        }));
    }

    #[test]
    fn mapped_walls_that_close_the_mission_off_are_forgotten_far_from_the_car() {
        let near = [1.0, 0.9];
        // Facing west out of the area, seeing no floor: the frames add nothing to the map.
        let p = pose(0.4, 0.4, std::f64::consts::PI);
        let lo = |s: &Session, at: [f64; 2]| s.log_odds_at(at[0], at[1]).unwrap();
        // Partial plans off: this is about the recovery that plans the whole mission.
        let off = SessionConfig {
            clear_beyond_m: None,
            partial_plans: false,
            ..stopping()
        };
        let mut s = session_with(off);
        let k = *s.camera();
        let blind = mask_from_row(&k, k.height as usize);
        map_walls_around_g1(&mut s, near);
        let a = s.step(&p, &blind, &k);
        assert_eq!(
            (a.stop, a.reason, a.map_cleared),
            (true, Reason::NoPath, false)
        );
        assert_eq!(lo(&s, [2.85, 0.5]), 1.7);
        // With the recovery, the walls (1.5 m and more from the car) are forgotten and the
        // mission planned; the obstacle 0.78 m away is kept.
        let on = SessionConfig {
            clear_beyond_m: Some(1.0),
            partial_plans: false,
            ..stopping()
        };
        let mut s = session_with(on.clone());
        map_walls_around_g1(&mut s, near);
        let a = s.step(&p, &blind, &k);
        assert!(!a.stop, "{a:?}");
        assert_eq!(
            (a.reason, a.map_cleared, s.map_clears()),
            (Reason::Replanned, true, 1)
        );
        assert_eq!(lo(&s, [2.85, 0.5]), 0.0);
        assert_eq!(lo(&s, [3.5, 0.95]), 0.0);
        assert_eq!(lo(&s, near), 1.7);
        // Declared obstacles are not the map's: they are never forgotten.
        let mut s = session_with(on);
        wall_off_g1(&mut s, 0.0..0.0);
        let a = s.step(&p, &blind, &k);
        assert_eq!(
            (a.reason, a.map_cleared, s.map_clears()),
            (Reason::NoPath, false, 0)
        );
    }

    #[test]
    fn far_obstacles_seen_from_near_are_kept_when_the_far_ones_are_forgotten() {
        // One frame facing +x from (1.0, 1.5) maps an obstacle `edge` metres ahead; then the
        // walls around g1 are mapped (never seen from near) and the car, 1.6 m and more
        // from both, finds no plan.
        let run = |keep_within_m: Option<f64>| {
            let mut s = session_with(SessionConfig {
                clear_beyond_m: Some(1.0),
                clear_keep_seen_within_m: keep_within_m,
                partial_plans: false,
                ..SessionConfig::default()
            });
            let k = *s.camera();
            let edge = s.mount.pixel_to_floor(&k, k.cx, 199.5).unwrap()[0];
            let a = s.step(&pose(1.0, 1.5, 0.0), &mask_from_row(&k, 200), &k);
            assert_eq!(a.reason, Reason::Replanned, "{a:?}");
            map_walls_around_g1(&mut s, [1.0, 0.9]);
            let blind = mask_from_row(&k, k.height as usize);
            let a = s.step(&pose(0.4, 0.4, std::f64::consts::PI), &blind, &k);
            assert_eq!(
                (a.reason, a.map_cleared),
                (Reason::Replanned, true),
                "{a:?}"
            );
            let seen = s.log_odds_at(1.0 + edge, 1.5).unwrap();
            (edge, seen, s.log_odds_at(2.85, 0.5).unwrap())
        };
        let (edge, forgotten, wall) = run(None);
        assert!(edge > 0.5 && edge < 1.5, "edge at {edge} m");
        assert_eq!((forgotten, wall), (0.0, 0.0));
        // Seen from `edge` metres: kept when that is within the range, forgotten when not.
        assert_eq!(run(Some(edge + 0.05)), (edge, 0.85, 0.0));
        assert_eq!(run(Some(edge - 0.05)), (edge, 0.0, 0.0));
    }

    #[test]
    fn a_gap_the_margin_closes_is_planned_through_with_the_radius_alone() {
        // Radius 0.15 m = 3 cells, margin 0.05 m: the planner keeps 4 cells from a wall. A gap
        // of 8 cells (0.4 m) has free centre cells for the radius, none for the margin.
        let mut s = session();
        let k = *s.camera();
        wall_off_g1(&mut s, 0.3..0.7);
        let p = pose(0.4, 0.4, 0.0);
        let grid = s.map.to_grid();
        let (gc, gr) = grid.cell_at(2.85, 0.5).unwrap();
        let gap_centre = gr * grid.width() + gc;
        assert!(s.world(&p, false).unwrap().blocked()[gap_centre]);
        assert!(!s.world(&p, true).unwrap().blocked()[gap_centre]);
        let a = s.step(&p, &mask_from_row(&k, 0), &k);
        assert!(!a.stop, "{a:?}");
        // g1 is reachable only through the gap, so a plan of the whole mission passes it.
        assert_eq!(a.reason, Reason::Replanned);
        // A gap of 6 cells (0.3 m) is too narrow for the car itself: no path for the whole
        // mission; a partial plan to the other goals only when those are on.
        let mut s = session_with(partial());
        wall_off_g1(&mut s, 0.35..0.65);
        let a = s.step(&p, &mask_from_row(&k, 0), &k);
        assert!(!a.stop && a.partial_plan, "{a:?}");
        let mut s = session_with(stopping());
        wall_off_g1(&mut s, 0.35..0.65);
        let a = s.step(&p, &mask_from_row(&k, 0), &k);
        assert_eq!((a.stop, a.reason), (true, Reason::NoPath));
    }

    /// The masks, car and start of the wall tests: the floor ending 0.2 m ahead (a wall's
    /// foot), a mask with no floor at all, the hello's default vehicle as a bicycle, and the
    /// car at (2.0, 1.5) facing +x.
    fn wall_ahead(s: &Session) -> (FloorMask, FloorMask, Vehicle, PlanPose) {
        let k = *s.camera();
        let (_, v) = s.mount.floor_to_pixel(&k, 0.2, 0.0).unwrap();
        (
            mask_from_row(&k, v.ceil() as usize),
            mask_from_row(&k, k.height as usize),
            Vehicle::Bicycle {
                wheelbase_m: 0.16,
                max_steer_rad: 30f64.to_radians(),
                step_rad: 0.01,
            },
            PlanPose {
                x_m: 2.0,
                y_m: 1.5,
                heading_rad: 0.0,
            },
        )
    }

    /// A wall 0.2 m ahead across the view (about 0.24 m wide) in the first frame, then
    /// frames that see no floor (the map keeps the wall); the car (radius 0.15 m) drives by
    /// the answers for up to 30 frames. The reasons, and the car centre's nearest distance to
    /// the wall's foot, metres.
    fn drive_at_a_wall(config: SessionConfig) -> (Vec<Reason>, f64) {
        let mut s = session_with(config);
        let k = *s.camera();
        let (wall, blind, bike, mut p) = wall_ahead(&s);
        let mut reasons = Vec::new();
        let mut nearest = f64::INFINITY;
        for f in 0..30 {
            let mask = if f == 0 { &wall } else { &blind };
            let a = s.step(&pose(p.x_m, p.y_m, p.heading_rad), mask, &k);
            reasons.push(a.reason);
            if a.stop {
                break;
            }
            p = bike.step(p, a.steering_rad, a.speed_m_s, 0.25);
            // Distance to the wall's foot: x in 2.2..2.25 m (one cell), |y - 1.5| <= 0.13.
            let dy = ((p.y_m - 1.5).abs() - 0.13).max(0.0);
            let dx = (2.2 - p.x_m).max(p.x_m - 2.25).max(0.0);
            nearest = nearest.min(dx.hypot(dy));
        }
        (reasons, nearest)
    }

    #[test]
    fn a_wall_just_ahead_is_backed_off_from_then_driven_around_without_touching_it() {
        // Too close to turn away (the turning radius is 0.28 m): it reverses for the four
        // periods of the default, plans again and drives on past the wall.
        let (reasons, nearest) = drive_at_a_wall(SessionConfig::default());
        let backing_off = [
            Reason::Reversing,
            Reason::Reversing,
            Reason::Reversing,
            Reason::Reversing,
            Reason::Replanned,
        ];
        assert_eq!(reasons[..5], backing_off, "{reasons:?}");
        assert_eq!(reasons.len(), 30, "it never stops: {reasons:?}");
        assert!(
            reasons[5..]
                .iter()
                .all(|r| *r == Reason::Tracking || *r == Reason::Replanned),
            "{reasons:?}"
        );
        assert!(nearest > 0.15, "came within {nearest} m of the wall");
    }

    #[test]
    fn backing_off_keeps_the_planners_layer_from_a_wall_mapped_behind() {
        let mut s = session();
        let k = *s.camera();
        let (wall, blind, bike, mut p) = wall_ahead(&s);
        // Looking back first: the floor ends 0.35 m behind the car.
        let (_, v) = s.mount.floor_to_pixel(&k, 0.35, 0.0).unwrap();
        let back = mask_from_row(&k, v.ceil() as usize);
        s.step(&pose(p.x_m, p.y_m, std::f64::consts::PI), &back, &k);
        let grid = s.map_grid();
        let behind: Vec<[f64; 2]> = (0..grid.height())
            .flat_map(|r| (0..grid.width()).map(move |c| (c, r)))
            .filter(|&(c, r)| grid.get(c, r) == Some(Cell::Occupied))
            .map(|(c, r)| grid.cell_centre(c, r))
            .filter(|c| c[0] < p.x_m)
            .collect();
        assert!(!behind.is_empty(), "the wall behind is mapped");
        let nearest = |p: &PlanPose| {
            (behind.iter())
                .map(|c| (c[0] - p.x_m).hypot(c[1] - p.y_m))
                .fold(f64::INFINITY, f64::min)
        };
        // The hello's car has a radius of 0.15 m; the margin is 0.05 m, half a cell 0.025 m.
        let layer = 0.15 + 0.05 + 0.025;
        let start = nearest(&p);
        assert!(start > layer + 0.1, "{start} m behind at the start");
        // Then the wall 0.2 m ahead: too close to drive on, the car backs off towards the
        // wall behind, but stops reversing before the planner's layer round it (four periods
        // at 0.25 m/s would take it 0.25 m back, past the layer).
        let mut a = s.step(&pose(p.x_m, p.y_m, p.heading_rad), &wall, &k);
        let mut periods = 0;
        while a.reason == Reason::Reversing {
            periods += 1;
            p = bike.step(p, a.steering_rad, a.speed_m_s, 0.25);
            assert!(
                nearest(&p) >= layer - 1e-9,
                "period {periods}: {} m from the wall behind",
                nearest(&p)
            );
            a = s.step(&pose(p.x_m, p.y_m, p.heading_rad), &blind, &k);
        }
        assert!(
            (1..4).contains(&periods),
            "{periods} periods backing off, then {a:?}"
        );
    }

    /// Frames of floor only: from 0.8 m north and south of `start` and 0.4 m west of it,
    /// facing south and north, and from `start` facing back, so that the floor west of the
    /// car and beside it has been seen, but not the wall of [`wall_ahead`] (x >= 2.2 m).
    fn look_around_from(s: &mut Session, start: &PlanPose) {
        let k = *s.camera();
        let floor = mask_from_row(&k, 0);
        let half_pi = 0.5 * std::f64::consts::PI;
        for (x, y, yaw) in [
            (start.x_m - 0.4, start.y_m + 0.8, -half_pi),
            (start.x_m - 0.4, start.y_m - 0.8, half_pi),
            (start.x_m, start.y_m, std::f64::consts::PI),
        ] {
            s.step(&pose(x, y, yaw), &floor, &k);
        }
    }

    #[test]
    fn backing_off_towards_the_aim_turns_the_heading_towards_it_every_period() {
        let config = SessionConfig {
            back_off_toward_aim: true,
            ..SessionConfig::default()
        };
        let mut s = session_with(config);
        let k = *s.camera();
        let (wall, blind, bike, mut p) = wall_ahead(&s);
        // The floor behind and beside the car has been seen (a turning back-off keeps to it).
        look_around_from(&mut s, &p);
        let a = s.step(&pose(p.x_m, p.y_m, p.heading_rad), &wall, &k);
        assert_eq!(a.reason, Reason::Reversing, "{a:?}");
        let aim = s.back_off_aim.expect("the aim is kept");
        let error =
            |p: &PlanPose| angle_between((aim[1] - p.y_m).atan2(aim[0] - p.x_m), p.heading_rad);
        let side = (aim[1] - p.y_m).atan2(aim[0] - p.x_m);
        assert!(
            side.abs() > 0.1,
            "the plan goes round the wall: aim at {side} rad"
        );
        // Reversing on the opposite lock turns the heading towards the aim's side.
        assert!(
            a.steering_rad * side < 0.0,
            "{} against {side}",
            a.steering_rad
        );
        let mut answer = a;
        for period in 0..4 {
            let before = error(&p);
            p = bike.step(p, answer.steering_rad, answer.speed_m_s, 0.25);
            assert!(
                error(&p) < before,
                "period {period}: {} -> {}",
                before,
                error(&p)
            );
            answer = s.step(&pose(p.x_m, p.y_m, p.heading_rad), &blind, &k);
            if period < 3 {
                assert_eq!(answer.reason, Reason::Reversing, "{answer:?}");
            }
        }
        assert!(
            answer.speed_m_s > 0.0,
            "forwards again after four periods: {answer:?}"
        );
    }

    /// Backs off the wall ahead of [`wall_ahead`] twice from the same pose (the car put back
    /// where it first had to, as if it had driven the same arc forwards again): the first
    /// reversing answer of each, and the aim's bearing from the start, radians.
    /// With `look_around`, the car first looks back and to both sides from the start, seeing
    /// floor everywhere there (frames of floor only).
    fn back_off_twice(config: SessionConfig, look_around: bool) -> (Answer, Answer, f64) {
        let mut s = session_with(config);
        let k = *s.camera();
        let (wall, blind, bike, start) = wall_ahead(&s);
        let at = |p: &PlanPose| pose(p.x_m, p.y_m, p.heading_rad);
        if look_around {
            look_around_from(&mut s, &start);
        }
        let first = s.step(&at(&start), &wall, &k);
        let aim = s
            .back_off_aim
            .unwrap_or_else(|| panic!("the aim is kept: {first:?}"));
        let mut p = start;
        let mut answer = first.clone();
        for _ in 0..4 {
            assert_eq!(answer.reason, Reason::Reversing, "{answer:?}");
            p = bike.step(p, answer.steering_rad, answer.speed_m_s, 0.25);
            answer = s.step(&at(&p), &blind, &k);
        }
        let second = s.step(&at(&start), &wall, &k);
        assert_eq!(second.reason, Reason::Reversing, "{second:?}");
        (
            first,
            second,
            (aim[1] - start.y_m).atan2(aim[0] - start.x_m),
        )
    }

    #[test]
    fn a_back_off_repeated_from_the_same_spot_turns_towards_the_aim() {
        // Without the rule the second back-off reverses along the first one's motion, the arc
        // the car will drive forwards again.
        let retracing = SessionConfig {
            turn_on_repeated_back_off: false,
            ..SessionConfig::default()
        };
        let (first, second, side) = back_off_twice(retracing, true);
        assert!(
            side.abs() > 0.1,
            "the plan goes round the wall: aim at {side} rad"
        );
        assert_eq!(second.steering_rad, first.steering_rad);
        assert!(
            first.steering_rad * side >= 0.0,
            "the first back-off does not turn towards the aim: {} against {side}",
            first.steering_rad
        );
        // With the rule (the default), the first is the same, the repeat reverses on the
        // opposite lock, turning the heading towards the aim's side: a three-point turn.
        let turning = SessionConfig::default();
        let (first_t, second_t, _) = back_off_twice(turning.clone(), true);
        assert_eq!(first_t.steering_rad, first.steering_rad);
        assert!(
            second_t.steering_rad * side < 0.0,
            "{} against {side}",
            second_t.steering_rad
        );
        // A car that has not seen the floor behind and beside it does not swing its back
        // through it: the repeat reverses as the first did.
        let (blind_first, blind_second, _) = back_off_twice(turning, false);
        assert_eq!(blind_second.steering_rad, blind_first.steering_rad);
    }

    #[test]
    fn angles_between_wrap_round() {
        assert!((angle_between(3.0, -3.0) - (std::f64::consts::TAU - 6.0)).abs() < 1e-12);
        assert!((angle_between(0.5, -0.25) - 0.75).abs() < 1e-12);
        assert_eq!(angle_between(1.0, 1.0), 0.0);
    }

    /// A wall's foot seen 0.2 m ahead once (the car backs off from it), then four frames
    /// of floor all the way up from the same pose (a wall whose foot the segmentation takes
    /// for floor): the first answer; for each cell the first frame mapped occupied, what it
    /// is after the floor frames and whether it was remembered; how many cells were.
    fn wall_then_floor(config: SessionConfig) -> (Reason, Vec<(Cell, bool)>, u64) {
        let mut s = session_with(config);
        let k = *s.camera();
        let (_, v) = s.mount.floor_to_pixel(&k, 0.2, 0.0).unwrap();
        let wall = mask_from_row(&k, v.ceil() as usize);
        let floor = mask_from_row(&k, 0);
        let at = pose(2.0, 1.5, 0.0);
        let first = s.step(&at, &wall, &k);
        // Every remembered cell was added while answering the first frame.
        assert_eq!(first.contact_cells_added, s.contact_cells());
        let first = first.reason;
        let walled: Vec<usize> = (s.map_grid().cells().iter().enumerate())
            .filter(|(_, c)| **c == Cell::Occupied)
            .map(|(i, _)| i)
            .collect();
        for _ in 0..4 {
            s.step(&at, &floor, &k);
        }
        let after = s.map_grid();
        let cells = walled
            .iter()
            .map(|&i| (after.cells()[i], s.contacts[i]))
            .collect();
        (first, cells, s.contact_cells())
    }

    #[test]
    fn a_wall_the_car_backed_off_from_stays_mapped_when_later_frames_see_floor_there() {
        // The default remembers contacts.
        let remembered = SessionConfig::default();
        assert!(remembered.remember_contacts);
        // The wall's foot: one column of six cells at x 2.15..2.2 m, 0.15 m either side, all
        // within 4.25 cells (radius 0.1 m + one period 0.0625 m + a cell) of the car's cell.
        let (first, cells, contacts) = wall_then_floor(remembered);
        assert_eq!(first, Reason::Reversing);
        assert_eq!(cells.len(), 6, "{cells:?}");
        assert_eq!(contacts, 6);
        assert!(
            cells.iter().all(|c| *c == (Cell::Occupied, true)),
            "{cells:?}"
        );
        // Without the memory, four frames of floor clear every one of them.
        let (first, cells, contacts) = wall_then_floor(SessionConfig {
            remember_contacts: false,
            ..SessionConfig::default()
        });
        assert_eq!(first, Reason::Reversing);
        assert_eq!(contacts, 0);
        assert!(cells.iter().all(|c| *c == (Cell::Free, false)), "{cells:?}");
    }

    #[test]
    fn without_reversing_the_car_creeps_off_the_wall_then_stops_short_of_it() {
        let (reasons, nearest) = drive_at_a_wall(SessionConfig {
            reverse_periods: 0,
            ..SessionConfig::default()
        });
        assert_eq!(reasons[0], Reason::Escaping, "{reasons:?}");
        assert_eq!(reasons.last(), Some(&Reason::Blocked), "{reasons:?}");
        assert!(nearest > 0.05, "came within {nearest} m of the wall");
    }

    #[test]
    fn decimated_columns_see_the_same_floor_points() {
        let k = Intrinsics::raspberry_pi_640x480();
        let mask = FloorMask::from_fn(640, 480, |x, y| y >= 200 + x / 10);
        let (narrow, kn) = decimate_columns(&mask, &k, 0.05, 2.5);
        // 0.5 * 0.05 * 532.6 / 2.5 = 5.3: every fifth column, the middle one of each five.
        assert_eq!((narrow.width(), kn.width), (128, 128));
        let mount = CameraMount {
            height_m: 0.1,
            pitch_rad: 0.2,
        };
        for i in [0usize, 17, 127] {
            let u = 5 * i + 2;
            assert_eq!(
                narrow.is_floor(i, 200 + u / 10),
                mask.is_floor(u, 200 + u / 10)
            );
            let a = mount.pixel_to_floor(&k, u as f64, 300.0).unwrap();
            let b = mount.pixel_to_floor(&kn, i as f64, 300.0).unwrap();
            assert!((a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12);
        }
    }

    #[test]
    fn a_pose_outside_the_area_stops_the_car() {
        let mut s = session();
        let k = *s.camera();
        let a = s.step(&pose(-1.0, 1.0, 0.0), &mask_from_row(&k, 0), &k);
        assert_eq!((a.stop, a.reason), (true, Reason::OutsideArea));
    }
}

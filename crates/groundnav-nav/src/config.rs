//! The session's settings ([`SessionConfig`]): every one with its unit and its default, and
//! their check ([`SessionConfig::validate`]). The measurements behind each default are in
//! `docs/experiments/drive-tuning.md`.

use groundnav_depth::floor_geometry::SolidRule;

/// How the session maps, plans and steers (server-side settings, not in the hello).
/// [`SessionConfig::default`] gives the defaults named on each field.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionConfig {
    /// Extra clearance the planner keeps beyond the car's radius, metres (default 0.05).
    pub margin_m: f64,
    /// The period one command is simulated over when choosing it, seconds (default 0.25).
    pub period_s: f64,
    /// Pure-pursuit lookahead, metres (default 0.3).
    pub lookahead_m: f64,
    /// Floor farther than this from the camera is not mapped, metres (default 1.5): from
    /// farther, a camera 10 cm up sees the floor under a sofa on 5 cm feet all the way to the
    /// wall behind it, with no parallax to tell.
    pub max_range_m: f64,
    /// The floor's end (an obstacle's foot) is mapped only this near the camera, metres
    /// (default 1.5; `MapParams::obstacle_range_m`).
    pub obstacle_range_m: f64,
    /// Distance from the path beyond which the session replans, metres (default 0.3).
    pub replan_off_path_m: f64,
    /// Which non-floor pixels of a (decimated) mask column end its floor: isolated ones are
    /// segmentation speckle on the floor, not an obstacle's foot (default: 6 of the 8 pixels
    /// above).
    pub solid: SolidRule,
    /// Periods the car backs off for when it is too close to an obstacle to drive on (default
    /// 4; 0: never reverse, it then creeps away forwards, or stops `blocked`).
    pub reverse_periods: u32,
    /// While backing off, steer so that the car's heading turns towards the point the plan
    /// aimed at when it had to back off (the pure-pursuit aim): the back-off and the drive
    /// forwards then make a three-point turn. Without it the back-off steers to end farthest
    /// from every obstacle, which often is the same lock as the forward turn that follows.
    /// A turning back-off keeps the car's footprint over floor the map has seen (or where the
    /// car stands); when no turning motion does, it reverses as usual. Off by default: it
    /// swings the car's back through floor the camera never saw.
    pub back_off_toward_plan: bool,
    /// When no plan exists even on the collision layer, the obstacles mapped farther than
    /// this from the car are forgotten and the session plans again, metres (default `None`:
    /// never; `LogOddsMap::forget_occupied_beyond`).
    pub map_clear_beyond_m: Option<f64>,
    /// With [`SessionConfig::map_clear_beyond_m`]: an obstacle cell seen occupied at least
    /// once from within this range of the camera is kept when the far obstacles are
    /// forgotten, metres (default `None`: every far obstacle is forgotten). An obstacle seen
    /// only from afar, where one image row spans centimetres to tens of centimetres, may be a
    /// phantom; one seen from near is not forgotten because the car has since driven away.
    pub map_clear_keep_seen_within_m: Option<f64>,
    /// Overhangs seen by motion parallax (`groundnav_depth::parallax`): where a column's
    /// floor boundary, compared with an earlier frame's at least [`PARALLAX_BASELINE_M`]
    /// away, has a height factor `k = h / (h − g)` of at least this (a point `g` above the
    /// floor seen from a camera `h` above it), it is mapped at `1 / k` of its flat-floor
    /// range, and the floor seen beyond it (under the overhang) is not mapped free (default
    /// [`DEFAULT_OVERHANG_MIN_FACTOR`]; `None`: never).
    pub overhang_min_factor: Option<f64>,
    /// Obstacles the car came too close to are remembered: when every motion comes within the
    /// car's radius of a mapped obstacle (the car backs off), the occupied cells within the
    /// car's radius plus one period's travel plus a cell are kept occupied for the rest of
    /// the session, whatever later frames see there (a wall whose foot the segmentation takes
    /// for floor when the car is close would otherwise be cleared and driven into again).
    /// On by default.
    pub remember_contacts: bool,
    /// When no plan satisfies the whole mission, the car still makes the progress the map
    /// allows: it drives to where the mission's automaton has the fewest obligations left
    /// that it can reach (`Planner::plan_progress`), and plans the whole mission again from
    /// there. Off by default: such a car stops (`no_path`), or approaches the goals
    /// ([`SessionConfig::approach_closed_goals`]).
    pub partial_plans: bool,
    /// When still no plan exists, the car drives towards the goals it has not reached: to the
    /// reachable cell nearest them (`Planner::plan_approach`), if that is at least
    /// [`APPROACH_MIN_GAIN_M`] nearer than where it stands, planning the whole mission again
    /// every frame on the way, so that walls mapped from afar that close a goal off are
    /// looked at from nearer. On by default; without it the car stops (`no_path`).
    pub approach_closed_goals: bool,
    /// How far along the plan a pan-mounted camera looks, metres (default 0.6;
    /// [`crate::pan_toward_path`]; only for a hello that declares `camera.max_pan_rad`).
    pub pan_lookahead_m: f64,
    /// A back-off that starts within [`REPEAT_BACK_OFF_M`] and [`REPEAT_BACK_OFF_RAD`] of
    /// where one of the last [`BACK_OFF_HISTORY`] started steers, among the same safe
    /// reversing motions, to turn the car's heading towards the plan's aim (as
    /// [`SessionConfig::back_off_toward_plan`] does for every back-off): a three-point turn
    /// instead of reversing along the arc it came on and driving the same arc into the same
    /// spot again. On by default.
    pub turn_on_repeated_back_off: bool,
    /// Fraction of every map cell's log-odds lost each frame, towards unknown (default
    /// [`DEFAULT_MAP_DECAY_PER_FRAME`], 0: never; with 0.005 a cell no frame sees any more
    /// goes from the upper bound to unknown in 460 frames). What the map believes fades
    /// unless frames keep seeing it, so obstacles mapped where drift or a misread put them go
    /// away (`groundnav_depth::evidence`). Off by default: with 0.005 and a far weight of 0.4
    /// the guard room 1 was no longer clean (docs/experiments/2026-12-25-map-evidence.md).
    pub map_decay_per_frame: f32,
    /// The weight of a map sighting at [`SessionConfig::max_range_m`], between 0 and 1
    /// (default [`DEFAULT_MAP_FAR_WEIGHT`], 1: every sighting weighs fully; with 0.4 an
    /// obstacle seen once at 1.5 m is not yet occupied, seen twice it is). It falls linearly
    /// from 1 at [`SessionConfig::map_full_weight_within_m`].
    pub map_far_weight: f32,
    /// Map sightings within this range of the camera weigh fully, metres (default 0.6).
    pub map_full_weight_within_m: f64,
}

/// The default of [`SessionConfig::map_decay_per_frame`].
pub const DEFAULT_MAP_DECAY_PER_FRAME: f32 = 0.0;

/// The default of [`SessionConfig::map_far_weight`].
pub const DEFAULT_MAP_FAR_WEIGHT: f32 = 1.0;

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
            back_off_toward_plan: false,
            map_clear_beyond_m: None,
            map_clear_keep_seen_within_m: None,
            overhang_min_factor: Some(DEFAULT_OVERHANG_MIN_FACTOR),
            remember_contacts: true,
            partial_plans: false,
            approach_closed_goals: true,
            pan_lookahead_m: 0.6,
            turn_on_repeated_back_off: true,
            map_decay_per_frame: DEFAULT_MAP_DECAY_PER_FRAME,
            map_far_weight: DEFAULT_MAP_FAR_WEIGHT,
            map_full_weight_within_m: 0.6,
        }
    }
}

/// A setting outside its range: the field's name and what it must be.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{setting} must be {must_be}")]
pub struct SettingError {
    /// The field of [`SessionConfig`], e.g. `overhang_min_factor`.
    pub setting: &'static str,
    /// What its value must be, e.g. `a factor above 1`.
    pub must_be: &'static str,
}

impl SessionConfig {
    /// Checks every setting's range: positive finite distances and periods, an overhang
    /// factor above 1 (1 is the floor itself), clearing distances of 0 or more, the map's
    /// decay and far weight between 0 and 1, and
    /// [`SessionConfig::map_clear_keep_seen_within_m`] only with
    /// [`SessionConfig::map_clear_beyond_m`].
    pub fn validate(&self) -> Result<(), SettingError> {
        let err = |setting, must_be| Err(SettingError { setting, must_be });
        for (setting, v) in [
            ("margin_m", self.margin_m),
            ("replan_off_path_m", self.replan_off_path_m),
            ("pan_lookahead_m", self.pan_lookahead_m),
            ("map_full_weight_within_m", self.map_full_weight_within_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return err(setting, "a distance of 0 metres or more");
            }
        }
        for (setting, v) in [
            ("period_s", self.period_s),
            ("lookahead_m", self.lookahead_m),
            ("max_range_m", self.max_range_m),
            ("obstacle_range_m", self.obstacle_range_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return err(setting, "a positive finite number");
            }
        }
        for (setting, v) in [
            ("map_clear_beyond_m", self.map_clear_beyond_m),
            (
                "map_clear_keep_seen_within_m",
                self.map_clear_keep_seen_within_m,
            ),
        ] {
            if v.is_some_and(|m| !(m.is_finite() && m >= 0.0)) {
                return err(setting, "a distance of 0 metres or more");
            }
        }
        if self.map_clear_keep_seen_within_m.is_some() && self.map_clear_beyond_m.is_none() {
            return err(
                "map_clear_keep_seen_within_m",
                "given only with map_clear_beyond_m",
            );
        }
        for (setting, v) in [
            ("map_decay_per_frame", self.map_decay_per_frame),
            ("map_far_weight", self.map_far_weight),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return err(setting, "a fraction between 0 and 1");
            }
        }
        if self
            .overhang_min_factor
            .is_some_and(|k| !(k.is_finite() && k > 1.0))
        {
            return err("overhang_min_factor", "a factor above 1");
        }
        Ok(())
    }
}

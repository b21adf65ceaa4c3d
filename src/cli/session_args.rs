//! The stream session's flags, defined once and flattened into `serve`, `sim drive` and
//! `eval-drive`; [`SessionArgs::config`] turns them into a checked [`SessionConfig`]. Each
//! can also be set by the environment variable named. What each setting does and its
//! default are documented on [`SessionConfig`]; the measurements in
//! `docs/experiments/drive-tuning.md`.

use clap::Args;
use groundnav_nav::SessionConfig;

/// How stream sessions map, plan and steer (for `sim drive` and `eval-drive`: the sessions of
/// the server started in this process).
#[derive(Debug, Clone, Default, PartialEq, Args)]
pub struct SessionArgs {
    /// Stream sessions that find no plan forget the obstacles mapped farther than this from
    /// the car, metres, and plan again (default: never).
    #[arg(long, env = "GROUNDNAV_MAP_CLEAR_BEYOND_M")]
    pub map_clear_beyond_m: Option<f64>,
    /// With --map-clear-beyond-m: the obstacles a car saw at least once from within this
    /// range of its camera are kept when the far ones are forgotten, metres (default: none is
    /// kept).
    #[arg(
        long,
        env = "GROUNDNAV_MAP_CLEAR_KEEP_SEEN_WITHIN_M",
        requires = "map_clear_beyond_m"
    )]
    pub map_clear_keep_seen_within_m: Option<f64>,
    /// Stream sessions map a floor boundary at its true distance when its motion parallax
    /// between frames says it is above the floor by a height factor of at least this (an
    /// overhang, such as a sofa on short feet) [default: 1.6].
    #[arg(
        long,
        env = "GROUNDNAV_OVERHANG_MIN_FACTOR",
        conflicts_with = "no_overhangs"
    )]
    pub overhang_min_factor: Option<f64>,
    /// Stream sessions map every floor boundary by flat-floor geometry, overhangs too
    /// (default: overhangs seen by motion parallax are mapped at their distance).
    #[arg(long, env = "GROUNDNAV_NO_OVERHANGS")]
    pub no_overhangs: bool,
    /// Stream sessions forget, as later frames see them, the obstacles a car came too close
    /// to (default: they are kept occupied for good).
    #[arg(long, env = "GROUNDNAV_NO_CONTACT_MEMORY")]
    pub no_contact_memory: bool,
    /// When nothing satisfies the whole mission on a stream session's map, the car drives to
    /// the goals it can reach and plans the whole mission again from there (default: it
    /// approaches the goals, or stops `no_path`).
    #[arg(long, env = "GROUNDNAV_PARTIAL_PLANS")]
    pub partial_plans: bool,
    /// When a stream session still has no plan, the car stops (`no_path`) (default: it drives
    /// towards the goals it has not reached, to look at the walls that close them off from
    /// nearer).
    #[arg(long, env = "GROUNDNAV_NO_APPROACH_CLOSED_GOALS")]
    pub no_approach_closed_goals: bool,
    /// A car that must back off steers so that its heading turns towards where its plan
    /// aimed, a three-point turn (default: it backs off along the motion that ends farthest
    /// from obstacles).
    #[arg(long, env = "GROUNDNAV_BACK_OFF_TOWARD_PLAN")]
    pub back_off_toward_plan: bool,
    /// A car backs off along the motion that ends farthest from obstacles every time
    /// (default: a back-off that starts within 10 cm and 30° of where one of its last eight
    /// started steers towards where its plan aimed, over floor its map has seen).
    #[arg(long, env = "GROUNDNAV_NO_TURN_ON_REPEATED_BACK_OFF")]
    pub no_turn_on_repeated_back_off: bool,
    /// Fraction of every map cell's log-odds lost each frame, towards unknown, e.g. 0.005
    /// (a cell no frame sees fades from certain to unknown in 460 frames) [default: 0, the
    /// map never forgets].
    #[arg(long, env = "GROUNDNAV_MAP_DECAY_PER_FRAME")]
    pub map_decay_per_frame: Option<f32>,
    /// The weight of a map sighting at the mapping range (1.5 m), from 1 at
    /// --map-full-weight-within-m, e.g. 0.4 [default: 1, every sighting weighs fully].
    #[arg(long, env = "GROUNDNAV_MAP_FAR_WEIGHT")]
    pub map_far_weight: Option<f32>,
    /// Map sightings within this range of the camera weigh fully, metres [default: 0.6].
    #[arg(long, env = "GROUNDNAV_MAP_FULL_WEIGHT_WITHIN_M")]
    pub map_full_weight_within_m: Option<f64>,
}

impl SessionArgs {
    /// The session's settings with these flags over the defaults, checked
    /// ([`SessionConfig::validate`]); an error names the flag.
    pub fn config(&self) -> anyhow::Result<SessionConfig> {
        let defaults = SessionConfig::default();
        let config = SessionConfig {
            map_clear_beyond_m: self.map_clear_beyond_m,
            map_clear_keep_seen_within_m: self.map_clear_keep_seen_within_m,
            overhang_min_factor: if self.no_overhangs {
                None
            } else {
                self.overhang_min_factor.or(defaults.overhang_min_factor)
            },
            remember_contacts: !self.no_contact_memory,
            partial_plans: self.partial_plans,
            approach_closed_goals: !self.no_approach_closed_goals,
            back_off_toward_plan: self.back_off_toward_plan,
            turn_on_repeated_back_off: !self.no_turn_on_repeated_back_off,
            map_decay_per_frame: self
                .map_decay_per_frame
                .unwrap_or(defaults.map_decay_per_frame),
            map_far_weight: self.map_far_weight.unwrap_or(defaults.map_far_weight),
            map_full_weight_within_m: self
                .map_full_weight_within_m
                .unwrap_or(defaults.map_full_weight_within_m),
            ..defaults
        };
        config.validate().map_err(|e| {
            anyhow::anyhow!("--{} must be {}", e.setting.replace('_', "-"), e.must_be)
        })?;
        Ok(config)
    }
}

#[cfg(test)]
mod tests {
    use super::SessionArgs;
    use groundnav_nav::{DEFAULT_OVERHANG_MIN_FACTOR, SessionConfig};

    #[test]
    fn no_flags_give_the_sessions_defaults() {
        assert_eq!(
            SessionArgs::default().config().unwrap(),
            SessionConfig::default()
        );
    }

    #[test]
    fn the_overhang_flags_give_the_default_a_factor_or_none() {
        let factor = |k: Option<f64>, no_overhangs: bool| {
            SessionArgs {
                overhang_min_factor: k,
                no_overhangs,
                ..SessionArgs::default()
            }
            .config()
            .map(|c| c.overhang_min_factor)
        };
        assert_eq!(
            factor(None, false).unwrap(),
            Some(DEFAULT_OVERHANG_MIN_FACTOR)
        );
        assert_eq!(factor(Some(2.5), false).unwrap(), Some(2.5));
        assert_eq!(factor(None, true).unwrap(), None);
        for bad in [1.0, 0.5, f64::NAN, f64::INFINITY] {
            let e = factor(Some(bad), false).unwrap_err().to_string();
            assert_eq!(e, "--overhang-min-factor must be a factor above 1", "{bad}");
        }
    }

    #[test]
    fn each_switch_turns_its_setting() {
        let c = SessionArgs {
            map_clear_beyond_m: Some(0.5),
            map_clear_keep_seen_within_m: Some(1.5),
            no_contact_memory: true,
            partial_plans: true,
            no_approach_closed_goals: true,
            back_off_toward_plan: true,
            no_turn_on_repeated_back_off: true,
            ..SessionArgs::default()
        }
        .config()
        .unwrap();
        let d = SessionConfig::default();
        assert_eq!(c.map_clear_beyond_m, Some(0.5));
        assert_eq!(c.map_clear_keep_seen_within_m, Some(1.5));
        assert_eq!(c.remember_contacts, !d.remember_contacts);
        assert_eq!(c.partial_plans, !d.partial_plans);
        assert_eq!(c.approach_closed_goals, !d.approach_closed_goals);
        assert_eq!(c.back_off_toward_plan, !d.back_off_toward_plan);
        assert_eq!(c.turn_on_repeated_back_off, !d.turn_on_repeated_back_off);
    }

    #[test]
    fn the_map_evidence_flags_set_their_settings_and_are_checked() {
        let c = SessionArgs {
            map_decay_per_frame: Some(0.005),
            map_far_weight: Some(0.4),
            map_full_weight_within_m: Some(0.3),
            ..SessionArgs::default()
        }
        .config()
        .unwrap();
        assert_eq!(c.map_decay_per_frame, 0.005);
        assert_eq!(c.map_far_weight, 0.4);
        assert_eq!(c.map_full_weight_within_m, 0.3);
        let e = SessionArgs {
            map_far_weight: Some(1.5),
            ..SessionArgs::default()
        }
        .config()
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "--map-far-weight must be a fraction between 0 and 1"
        );
    }

    #[test]
    fn a_negative_clearing_distance_names_its_flag() {
        let e = SessionArgs {
            map_clear_beyond_m: Some(-1.0),
            ..SessionArgs::default()
        }
        .config()
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "--map-clear-beyond-m must be a distance of 0 metres or more"
        );
    }
}

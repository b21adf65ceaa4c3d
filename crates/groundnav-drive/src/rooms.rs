//! Many drives at once (`groundnav eval-drive`): the list of rooms, the drives run a few at a
//! time, and the tally that issue #7's bar reads (rooms where the car reached every goal of the
//! mission with no collision).

use super::summary::Summary;
use super::{DriveConfig, DriveError, DriveOutcome};
use serde::Serialize;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Most rooms one list may name.
pub const MAX_ROOMS: usize = 1000;

/// Why a room list was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RoomListError {
    /// The list names no room.
    #[error("the room list is empty")]
    Empty,
    /// A part is neither a seed nor a range `A-B`.
    #[error("`{0}` is not a room seed or a range A-B of seeds")]
    NotASeed(String),
    /// A range runs backwards.
    #[error("the range `{0}` runs backwards")]
    Backwards(String),
    /// A seed is named twice.
    #[error("room {0} is named twice")]
    Repeated(u64),
    /// The list names more rooms than [`MAX_ROOMS`].
    #[error("the list names more than {MAX_ROOMS} rooms")]
    TooMany,
}

/// The room seeds of a list such as `1-5`, `1,3,7-9` (comma-separated seeds and inclusive
/// ranges, in the order given; spaces around the parts are allowed).
pub fn parse_rooms(text: &str) -> Result<Vec<u64>, RoomListError> {
    let mut rooms = Vec::new();
    for part in text.split(',').map(str::trim) {
        if part.is_empty() {
            continue;
        }
        let seed = |s: &str| {
            s.trim()
                .parse::<u64>()
                .map_err(|_| RoomListError::NotASeed(part.to_string()))
        };
        let (first, last) = match part.split_once('-') {
            Some((a, b)) => (seed(a)?, seed(b)?),
            None => {
                let s = seed(part)?;
                (s, s)
            }
        };
        if last < first {
            return Err(RoomListError::Backwards(part.to_string()));
        }
        if last - first >= MAX_ROOMS as u64 || rooms.len() + (last - first) as usize >= MAX_ROOMS {
            return Err(RoomListError::TooMany);
        }
        for room in first..=last {
            if rooms.contains(&room) {
                return Err(RoomListError::Repeated(room));
            }
            rooms.push(room);
        }
    }
    if rooms.is_empty() {
        return Err(RoomListError::Empty);
    }
    Ok(rooms)
}

/// A clean drive: the server said the mission is done and the car never touched an obstacle.
pub fn is_clean(s: &Summary) -> bool {
    s.mission_done && s.collisions == 0
}

/// The tally over a set of drives.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Tally {
    /// Rooms driven (drives that failed to run included).
    pub rooms: usize,
    /// Rooms whose drive was clean ([`is_clean`]).
    pub clean: usize,
    /// The clean rooms' seeds, in the order given.
    pub clean_rooms: Vec<u64>,
    /// Collision events over every drive.
    pub collision_events: usize,
    /// Rooms with at least one collision.
    pub rooms_with_collisions: usize,
    /// Rooms whose mission was not done (frame limit, stuck, or the drive failed).
    pub not_done: usize,
    /// Drives that could not run (their error is in the room's entry).
    pub failed: usize,
    /// Frames driven without an answer over every drive: the server was gone, or answered
    /// later than the client's link timeout (too many drives at once for the machine), and the
    /// outcomes may then differ from those of single drives.
    pub frames_without_answer: usize,
    /// Lowest map IoU of free cells over the drives that have one.
    pub map_iou_free_min: Option<f64>,
    /// Mean map IoU of free cells over the drives that have one.
    pub map_iou_free_mean: Option<f64>,
    /// Largest final pose error of the server's estimate over the drives, percent of the
    /// distance driven ([`crate::pose_error::PoseError::final_pct`]).
    pub pose_error_pct_max: Option<f64>,
}

/// One room's result: its summary, or why the drive could not run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RoomResult {
    /// Room seed.
    pub room: u64,
    /// The drive's summary (`None` when it could not run).
    pub summary: Option<Summary>,
    /// Why the drive could not run, or its outputs could not be written.
    pub error: Option<String>,
    /// [`is_clean`] of the summary (false without one).
    pub clean: bool,
    /// This is a second drive, alone, after the first (beside others) drove frames without
    /// an answer ([`RoomResult::needs_rerun_alone`]).
    pub rerun_alone: bool,
}

impl RoomResult {
    /// The result of a drive that ran.
    pub fn of(summary: Summary) -> Self {
        RoomResult {
            room: summary.room,
            clean: is_clean(&summary),
            summary: Some(summary),
            error: None,
            rerun_alone: false,
        }
    }

    /// The result of a drive that failed.
    pub fn failed(room: u64, error: impl std::fmt::Display) -> Self {
        RoomResult {
            room,
            summary: None,
            error: Some(error.to_string()),
            clean: false,
            rerun_alone: false,
        }
    }

    /// Whether a drive that ran beside others should be driven again alone: it drove frames
    /// without an answer (the server answered later than the client's link timeout, so the
    /// client reconnected), and its outcome may not be the one a single drive has.
    pub fn needs_rerun_alone(&self) -> bool {
        !self.rerun_alone
            && self
                .summary
                .as_ref()
                .is_some_and(|s| s.frames_without_answer > 0)
    }
}

/// The tally of `results`.
pub fn tally(results: &[RoomResult]) -> Tally {
    let summaries: Vec<&Summary> = results.iter().filter_map(|r| r.summary.as_ref()).collect();
    let ious: Vec<f64> = summaries.iter().filter_map(|s| s.map_iou_free).collect();
    Tally {
        rooms: results.len(),
        clean: results.iter().filter(|r| r.clean).count(),
        clean_rooms: results.iter().filter(|r| r.clean).map(|r| r.room).collect(),
        collision_events: summaries.iter().map(|s| s.collisions).sum(),
        rooms_with_collisions: summaries.iter().filter(|s| s.collisions > 0).count(),
        not_done: results
            .iter()
            .filter(|r| r.summary.as_ref().is_none_or(|s| !s.mission_done))
            .count(),
        failed: results.iter().filter(|r| r.summary.is_none()).count(),
        frames_without_answer: summaries.iter().map(|s| s.frames_without_answer).sum(),
        map_iou_free_min: ious.iter().copied().reduce(f64::min),
        map_iou_free_mean: (!ious.is_empty()).then(|| ious.iter().sum::<f64>() / ious.len() as f64),
        pose_error_pct_max: summaries
            .iter()
            .filter_map(|s| s.pose_error.as_ref().map(|e| e.final_pct))
            .reduce(f64::max),
    }
}

/// Runs the drive of every configuration, at most `jobs` at once (each on its own thread, with
/// its own server unless the configuration names one), and hands each finished drive to
/// `finished` (on the drive's thread, as it ends, in any order; its last argument says whether
/// this is a drive again alone, below). The results come back in the order of `configs`.
///
/// A drive's outcome does not depend on how many run beside it (only its latencies do), as
/// long as each answer comes before the client drops the link (5 s). When drives ran beside
/// each other, every one that drove frames without an answer
/// ([`RoomResult::needs_rerun_alone`]) is driven again alone, once, after the others, and that
/// drive is its result ([`RoomResult::rerun_alone`]).
pub fn run_all<F>(configs: &[DriveConfig], jobs: usize, finished: F) -> Vec<RoomResult>
where
    F: Fn(&DriveConfig, Result<DriveOutcome, DriveError>, bool) -> RoomResult + Sync,
{
    let jobs = jobs.clamp(1, configs.len().max(1));
    let mut results = run_side_by_side(configs, jobs, &finished);
    if jobs > 1 {
        for (r, cfg) in results.iter_mut().zip(configs) {
            if r.needs_rerun_alone() {
                *r = RoomResult {
                    rerun_alone: true,
                    ..finished(cfg, super::run(cfg), true)
                };
            }
        }
    }
    results
}

/// The drives of `configs`, `jobs` at once, each handed to `finished` as it ends.
fn run_side_by_side<F>(configs: &[DriveConfig], jobs: usize, finished: &F) -> Vec<RoomResult>
where
    F: Fn(&DriveConfig, Result<DriveOutcome, DriveError>, bool) -> RoomResult + Sync,
{
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<RoomResult>>> = Mutex::new(vec![None; configs.len()]);
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(cfg) = configs.get(i) else {
                        break;
                    };
                    let result = finished(cfg, super::run(cfg), false);
                    if let Ok(mut all) = results.lock() {
                        all[i] = Some(result);
                    }
                }
            });
        }
    });
    let results = results.into_inner().unwrap_or_else(|e| e.into_inner());
    results
        .into_iter()
        .zip(configs)
        .map(|(r, cfg)| r.unwrap_or_else(|| RoomResult::failed(cfg.room, "the drive did not end")))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    #[test]
    fn room_lists_are_seeds_and_inclusive_ranges_in_order() {
        assert_eq!(parse_rooms("1-5"), Ok(vec![1, 2, 3, 4, 5]));
        assert_eq!(parse_rooms("7"), Ok(vec![7]));
        assert_eq!(parse_rooms(" 9, 1-3 ,20-20,"), Ok(vec![9, 1, 2, 3, 20]));
        assert_eq!(parse_rooms("0-0"), Ok(vec![0]));
    }

    #[test]
    fn bad_room_lists_are_refused_naming_the_part() {
        assert_eq!(parse_rooms(""), Err(RoomListError::Empty));
        assert_eq!(parse_rooms(" , "), Err(RoomListError::Empty));
        assert_eq!(
            parse_rooms("1,x"),
            Err(RoomListError::NotASeed("x".to_string()))
        );
        assert_eq!(
            parse_rooms("-3"),
            Err(RoomListError::NotASeed("-3".to_string()))
        );
        assert_eq!(
            parse_rooms("1-2-3"),
            Err(RoomListError::NotASeed("1-2-3".to_string()))
        );
        assert_eq!(
            parse_rooms("5-1"),
            Err(RoomListError::Backwards("5-1".to_string()))
        );
        assert_eq!(parse_rooms("1-3,2"), Err(RoomListError::Repeated(2)));
        assert_eq!(parse_rooms("0-999"), Ok((0..1000).collect()));
        assert_eq!(parse_rooms("0-1000"), Err(RoomListError::TooMany));
        assert_eq!(parse_rooms("0-998,2000-2001"), Err(RoomListError::TooMany));
        assert_eq!(
            parse_rooms(&format!("0-{}", u64::MAX)),
            Err(RoomListError::TooMany)
        );
    }

    fn summary(room: u64, done: bool, collisions: usize, iou: Option<f64>) -> Summary {
        let frames_without_answer = (room == 2) as usize * 3;
        Summary {
            room,
            formula: String::new(),
            goals_total: 4,
            goals_reached: if done { 4 } else { 2 },
            goals_reached_names: Vec::new(),
            regions_entered: Vec::new(),
            mission_done: done,
            collisions,
            frames: 100,
            sim_time_s: 25.0,
            distance_m: 5.0,
            latency: None,
            server_time: None,
            map_iou_free: iou,
            map_cells_compared: 0,
            ended_by: if done { "done" } else { "stuck" }.to_string(),
            odometry_error_m: 0.0,
            stops: BTreeMap::new(),
            frames_without_answer,
            odometry: "encoders".into(),
            pose_error: None,
        }
    }

    #[test]
    fn a_room_is_clean_only_when_its_mission_is_done_without_a_collision() {
        let results = vec![
            RoomResult::of(summary(1, true, 0, Some(0.8))),
            RoomResult::of(summary(2, true, 2, Some(0.9))),
            RoomResult::of(summary(3, false, 0, Some(0.7))),
            RoomResult::of(summary(4, false, 1, None)),
            RoomResult::failed(5, "no server"),
            RoomResult::of(summary(6, true, 0, Some(0.6))),
        ];
        let t = tally(&results);
        assert_eq!(t.rooms, 6);
        assert_eq!(t.clean, 2);
        assert_eq!(t.clean_rooms, vec![1, 6]);
        assert_eq!(t.collision_events, 3);
        assert_eq!(t.rooms_with_collisions, 2);
        assert_eq!(t.not_done, 3);
        assert_eq!(t.failed, 1);
        assert_eq!(t.frames_without_answer, 3);
        assert_eq!(t.map_iou_free_min, Some(0.6));
        let mean = t.map_iou_free_mean.unwrap();
        assert!((mean - 0.75).abs() < 1e-12, "{mean}");
        assert_eq!(results[4].error.as_deref(), Some("no server"));
        // Room 2 drove 3 frames without an answer: it is driven again alone, once.
        let again: Vec<u64> = results
            .iter()
            .filter(|r| r.needs_rerun_alone())
            .map(|r| r.room)
            .collect();
        assert_eq!(again, vec![2]);
        let rerun = RoomResult {
            rerun_alone: true,
            ..results[1].clone()
        };
        assert!(!rerun.needs_rerun_alone());
    }

    #[test]
    fn an_empty_set_tallies_to_nothing() {
        let t = tally(&[]);
        assert_eq!((t.rooms, t.clean, t.not_done), (0, 0, 0));
        assert_eq!(t.map_iou_free_mean, None);
    }

    #[test]
    fn every_configuration_is_run_once_and_results_keep_the_given_order() {
        // Drives that fail at once (a zero frame budget) still pass through the runner.
        let configs: Vec<DriveConfig> = [4, 2, 9, 1, 3]
            .iter()
            .map(|&room| {
                let mut cfg = DriveConfig::new(room);
                cfg.max_frames = 0;
                cfg
            })
            .collect();
        let calls = AtomicUsize::new(0);
        let results = run_all(&configs, 3, |cfg, outcome, alone| {
            assert!(!alone, "a drive that failed is not driven again");
            calls.fetch_add(1, Ordering::Relaxed);
            match outcome {
                Ok(o) => RoomResult::of(o.summary),
                Err(e) => RoomResult::failed(cfg.room, e),
            }
        });
        assert_eq!(calls.load(Ordering::Relaxed), 5);
        let rooms: Vec<u64> = results.iter().map(|r| r.room).collect();
        assert_eq!(rooms, vec![4, 2, 9, 1, 3]);
        assert!(
            results
                .iter()
                .all(|r| r.error.as_deref().is_some_and(|e| e.contains("max frames")))
        );
        assert_eq!(tally(&results).failed, 5);
    }
}

//! The observation tap: what each stream session saw and decided, for observers (the web page
//! at `/`, over `GET /v1/observe/{session}`, see [`socket`]).
//!
//! Every open session has a [`SessionTap`] in the server's [`Observers`]. After a frame has
//! been answered, the session's processing loop hands the tap what it has at hand (the frame's
//! bytes as received, the command, and what its pool job kept: the floor mask, the free-space
//! boundary, the plan, the stage times). The tap puts one [`Observation`] into a
//! `tokio::sync::watch` channel, which holds only the newest: publishing never waits and never
//! queues, however slow or stuck an observer is; an observer that falls behind skips to the
//! newest. While nobody watches (the channel has no receiver), the tap keeps nothing but the
//! frame count and the car's trail (a few points, see [`TRAIL_POINTS`]): no copy of the mask,
//! no plan, no observation is built.

pub mod encode;
pub mod socket;

use groundnav_nav::{Answer, Session, Setup};
use groundnav_protocol::{Command, FrameHeader, MapSnapshot, Pose, Rect};
use serde::Serialize;
use std::collections::{BTreeMap, VecDeque};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Instant;
use tokio::sync::watch;

/// The most trail points a session keeps (the oldest are forgotten).
pub const TRAIL_POINTS: usize = 2000;
/// The trail gains a point when the car has moved at least this far from the last, metres.
pub const TRAIL_STEP_M: f64 = 0.02;

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    match m.lock() {
        Ok(g) => g,
        Err(poisoned) => poisoned.into_inner(),
    }
}

/// What a session is, from its hello: fixed for its life.
#[derive(Debug, Clone, Serialize)]
pub struct SessionInfo {
    /// The session's id (as in `ready`).
    pub session: String,
    /// The hello's `car_id`.
    pub car_id: String,
    /// The mission's formula as given.
    pub mission: String,
    /// The mapped area, metres.
    pub area: Rect,
    /// The mission's regions by name, metres.
    pub regions: BTreeMap<String, Rect>,
    /// Side of a map cell, metres.
    pub cell_m: f64,
}

impl SessionInfo {
    /// The description of session `session` of car `car_id` with the checked hello `setup`.
    pub fn new(session: &str, car_id: &str, setup: &Setup) -> Self {
        Self {
            session: session.to_string(),
            car_id: car_id.to_string(),
            mission: setup.mission.text.clone(),
            area: setup.area,
            regions: setup.regions.iter().cloned().collect(),
            cell_m: setup.cell_m,
        }
    }
}

/// One session's line in `GET /v1/sessions`.
#[derive(Debug, Clone, Serialize)]
pub struct SessionSummary {
    /// The session's id.
    pub session: String,
    /// The hello's `car_id`.
    pub car_id: String,
    /// The mission's formula.
    pub mission: String,
    /// Frames answered with a command so far.
    pub frames: u64,
    /// Time since the session opened, seconds.
    pub uptime_s: f64,
    /// Observers connected now.
    pub observers: usize,
}

/// Stage times of one frame, milliseconds (0 for a stage that did not run).
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq)]
pub struct Latency {
    /// Decoding the image.
    pub decode: f64,
    /// Segmenting the floor.
    pub segment: f64,
    /// Perception and map fusion.
    pub map: f64,
    /// Planning (0 when the frame did not replan).
    pub plan: f64,
    /// The controller.
    pub control: f64,
    /// From the frame's arrival to its command (the command's `server_ms`).
    pub frame: f64,
}

/// The floor mask of a frame, as segmentation gave it.
#[derive(Debug, Clone)]
pub struct MaskSeen {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Row-major, `true` = floor.
    pub floor: Vec<bool>,
    /// Per column, the row where the free floor seen from the bottom ends (the free-space
    /// boundary; `height` when the column has no floor at its bottom).
    pub boundary_rows: Vec<u32>,
}

/// What a frame's pool job keeps for the tap (only while someone watches).
#[derive(Debug, Clone)]
struct Kept {
    seq: u64,
    mask: MaskSeen,
    latency: Latency,
    plan_m: Vec<[f64; 2]>,
}

/// One answered frame as observers see it.
#[derive(Debug, Clone)]
pub struct Observation {
    /// The frame's `seq`.
    pub seq: u64,
    /// The pose the frame was taken at.
    pub pose: Pose,
    /// The image as the car sent it (JPEG or PNG bytes).
    pub image: axum::body::Bytes,
    /// The command the car got for it, without its map snapshot (see [`map`](Self::map)).
    pub command: Command,
    /// The stage times (absent for a frame the server was too busy to look at).
    pub latency: Option<Latency>,
    /// The floor mask and free-space boundary (absent as `latency`).
    pub mask: Option<MaskSeen>,
    /// The plan still ahead, room metres.
    pub plan_m: Vec<[f64; 2]>,
    /// The car's trail so far, room metres, oldest first.
    pub trail_m: Vec<[f64; 2]>,
    /// The newest map snapshot and its version (incremented per snapshot). The tap takes the
    /// snapshot the stream attaches to some commands, so the map is as rate-limited as the
    /// stream's own, and costs the tap no map of its own.
    pub map: Option<(u64, Arc<MapSnapshot>)>,
    /// Frames the session had answered with this one.
    pub frames: u64,
    /// Session uptime at this frame, seconds.
    pub uptime_s: f64,
}

/// One session's tap (see the module documentation).
#[derive(Debug)]
pub struct SessionTap {
    info: SessionInfo,
    opened: Instant,
    frames: AtomicU64,
    tx: watch::Sender<Option<Arc<Observation>>>,
    kept: Mutex<Option<Kept>>,
    trail: Mutex<VecDeque<[f64; 2]>>,
    map: Mutex<Option<(u64, Arc<MapSnapshot>)>>,
}

impl SessionTap {
    fn new(info: SessionInfo) -> Self {
        Self {
            info,
            opened: Instant::now(),
            frames: AtomicU64::new(0),
            tx: watch::Sender::new(None),
            kept: Mutex::new(None),
            trail: Mutex::new(VecDeque::new()),
            map: Mutex::new(None),
        }
    }

    /// The session's description.
    pub fn info(&self) -> &SessionInfo {
        &self.info
    }

    /// Whether an observer is connected.
    pub fn watched(&self) -> bool {
        self.tx.receiver_count() > 0
    }

    /// A receiver of the newest observation (`None` until a frame is observed).
    pub fn subscribe(&self) -> watch::Receiver<Option<Arc<Observation>>> {
        self.tx.subscribe()
    }

    /// Observers connected now.
    pub fn observers(&self) -> usize {
        self.tx.receiver_count()
    }

    /// Frames answered with a command so far.
    pub fn frames(&self) -> u64 {
        self.frames.load(Ordering::Relaxed)
    }

    /// Time since the session opened, seconds.
    pub fn uptime_s(&self) -> f64 {
        self.opened.elapsed().as_secs_f64()
    }

    /// Called by a frame's pool job after the session's step, the session still locked:
    /// keeps the mask, the boundary, the plan and the stage times of frame `seq` for the
    /// next [`publish`](Self::publish), only while someone watches (else does nothing).
    /// `decode_ms` and `segment_ms` are the job's first stage times.
    pub fn keep(
        &self,
        seq: u64,
        seg: &groundnav_segment::Segmentation,
        (decode_ms, segment_ms): (f64, f64),
        answer: &Answer,
        session: &Session,
    ) {
        if !self.watched() {
            return;
        }
        let kept = Kept {
            seq,
            mask: MaskSeen {
                width: seg.width,
                height: seg.height,
                floor: seg.mask.clone(),
                boundary_rows: seg.free_space_rows.clone(),
            },
            latency: Latency {
                decode: decode_ms,
                segment: segment_ms,
                map: answer.timings.map,
                plan: answer.timings.plan,
                control: answer.timings.control,
                frame: 0.0,
            },
            plan_m: session.plan_ahead_m(),
        };
        *lock(&self.kept) = Some(kept);
    }

    /// Called once the car's command for the frame `header` (image bytes `image`) is built:
    /// counts the frame, extends the trail and, while someone watches, replaces the
    /// observation in the channel (never waits).
    pub fn publish(&self, header: &FrameHeader, image: &axum::body::Bytes, command: &Command) {
        let frames = self.frames.fetch_add(1, Ordering::Relaxed) + 1;
        let p = [header.pose.x_m, header.pose.y_m];
        let trail_m = {
            let mut trail = lock(&self.trail);
            let far = trail
                .back()
                .is_none_or(|q| (q[0] - p[0]).hypot(q[1] - p[1]) >= TRAIL_STEP_M);
            if far {
                if trail.len() == TRAIL_POINTS {
                    trail.pop_front();
                }
                trail.push_back(p);
            }
            if !self.watched() {
                return;
            }
            trail.iter().copied().collect()
        };
        let map = {
            let mut map = lock(&self.map);
            if let Some(snapshot) = &command.map {
                let version = map.as_ref().map_or(1, |(v, _)| v + 1);
                *map = Some((version, Arc::new(snapshot.clone())));
            }
            map.clone()
        };
        let kept = lock(&self.kept).take().filter(|k| k.seq == header.seq);
        let (latency, mask, plan_m) = match kept {
            Some(k) => (
                Some(Latency {
                    frame: command.server_ms,
                    ..k.latency
                }),
                Some(k.mask),
                k.plan_m,
            ),
            None => (None, None, Vec::new()),
        };
        let observation = Observation {
            seq: header.seq,
            pose: header.pose,
            image: image.clone(),
            command: Command {
                map: None,
                ..command.clone()
            },
            latency,
            mask,
            plan_m,
            trail_m,
            map,
            frames,
            uptime_s: self.uptime_s(),
        };
        self.tx.send_replace(Some(Arc::new(observation)));
    }
}

/// The taps of the sessions in service.
#[derive(Debug, Default)]
pub struct Observers {
    sessions: Mutex<BTreeMap<String, Arc<SessionTap>>>,
}

impl Observers {
    /// Registers a session; it is removed when the returned guard drops (however the
    /// session ends). Observers connected then see the channel close.
    pub fn open(self: &Arc<Self>, info: SessionInfo) -> TapGuard {
        let tap = Arc::new(SessionTap::new(info));
        lock(&self.sessions).insert(tap.info.session.clone(), tap.clone());
        TapGuard {
            observers: self.clone(),
            tap,
        }
    }

    /// The tap of session `id`, if it is in service.
    pub fn get(&self, id: &str) -> Option<Arc<SessionTap>> {
        lock(&self.sessions).get(id).cloned()
    }

    /// The sessions in service, ordered by id.
    pub fn list(&self) -> Vec<SessionSummary> {
        lock(&self.sessions)
            .values()
            .map(|t| SessionSummary {
                session: t.info.session.clone(),
                car_id: t.info.car_id.clone(),
                mission: t.info.mission.clone(),
                frames: t.frames(),
                uptime_s: t.uptime_s(),
                observers: t.observers(),
            })
            .collect()
    }
}

/// A session's registration in [`Observers`] (see [`Observers::open`]).
#[derive(Debug)]
pub struct TapGuard {
    observers: Arc<Observers>,
    tap: Arc<SessionTap>,
}

impl TapGuard {
    /// The session's tap.
    pub fn tap(&self) -> &Arc<SessionTap> {
        &self.tap
    }
}

impl Drop for TapGuard {
    fn drop(&mut self) {
        lock(&self.observers.sessions).remove(&self.tap.info.session);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use groundnav_protocol::Reason;

    fn info(id: &str) -> SessionInfo {
        let r = Rect {
            min_x_m: 0.0,
            min_y_m: 0.0,
            max_x_m: 2.0,
            max_y_m: 1.0,
        };
        SessionInfo {
            session: id.into(),
            car_id: "car".into(),
            mission: "<> g1".into(),
            area: r,
            regions: [("g1".to_string(), r)].into_iter().collect(),
            cell_m: 0.05,
        }
    }

    fn header(seq: u64, x: f64) -> FrameHeader {
        FrameHeader {
            seq,
            pose: Pose {
                x_m: x,
                y_m: 0.5,
                yaw_rad: 0.0,
            },
            captured_ms: None,
            camera_pan_rad: None,
            pose_source: None,
        }
    }

    fn command(seq: u64, map: Option<MapSnapshot>) -> Command {
        Command {
            seq,
            steering_rad: 0.1 * seq as f64,
            speed_m_s: 0.2,
            stop: false,
            reason: Reason::Tracking,
            goals_reached: vec![],
            next_goal: Some("g1".into()),
            plan_version: 1,
            frames_dropped: 0,
            server_ms: 12.0,
            captured_ms: None,
            camera_pan_rad: None,
            map,
            pose_estimate: None,
            pose_quality: None,
        }
    }

    /// Unwatched, a tap counts frames and keeps the trail but publishes nothing; watched, the
    /// newest observation replaces the older ones (a receiver that never read sees only the
    /// last), its command without the map, the map versioned apart.
    #[test]
    fn only_the_newest_observation_is_kept_and_only_while_watched() {
        let observers = Arc::new(Observers::default());
        let guard = observers.open(info("s1"));
        let tap = guard.tap().clone();
        let image = axum::body::Bytes::from_static(b"\xff\xd8jpeg");
        tap.publish(&header(1, 0.1), &image, &command(1, None));
        assert_eq!(tap.frames(), 1);
        assert!(
            tap.subscribe().borrow().is_none(),
            "nothing built unwatched"
        );
        let rx = tap.subscribe();
        let snapshot = MapSnapshot {
            width: 2,
            height: 1,
            resolution_m: 0.05,
            origin_m: [0.0, 0.0],
            rows: vec![".#".into()],
        };
        for seq in 2..=5 {
            let map = (seq == 3).then(|| snapshot.clone());
            // 1.5 cm apart: the trail gains a point only every 2 cm.
            tap.publish(
                &header(seq, 0.1 + 0.015 * seq as f64),
                &image,
                &command(seq, map),
            );
        }
        let seen = rx.borrow().clone().expect("an observation");
        assert_eq!(seen.seq, 5);
        assert_eq!(seen.frames, 5);
        assert_eq!(seen.command, command(5, None));
        assert_eq!(
            seen.map.as_ref().map(|(v, m)| (*v, m.rows.clone())),
            Some((1, vec![".#".to_string()]))
        );
        assert_eq!(seen.trail_m.len(), 3, "{:?}", seen.trail_m);
        assert!(seen.latency.is_none(), "no pool job kept anything");
        assert_eq!(observers.list()[0].observers, 1);
        drop(rx);
        drop(guard);
        assert!(observers.get("s1").is_none());
        assert!(observers.list().is_empty());
    }
}

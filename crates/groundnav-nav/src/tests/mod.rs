//! The session's tests, by concern. They reach into the session's state (the map, the plan),
//! so they live inside the crate.

mod evidence;
mod manoeuvre;
mod mission;
mod perception;
mod recovery;
mod tracking;

pub(super) use crate::geometry::angle_between;
pub(super) use crate::hello::tests::hello;
pub(super) use crate::hello::{HelloLimits, validate};
pub(super) use crate::perception::decimate_columns;
pub(super) use crate::{Answer, Session, SessionConfig};
pub(super) use groundnav_core::camera::{CameraMount, Intrinsics, Pose2};
pub(super) use groundnav_core::grid::Cell;
pub(super) use groundnav_depth::floor_geometry::{FloorMask, FloorPoint};
pub(super) use groundnav_depth::mapping::FrameObservation;
pub(super) use groundnav_plan::control::{Pose as PlanPose, Vehicle};
pub(super) use groundnav_protocol::{Pose, Reason};

pub(super) fn session() -> Session {
    session_with(SessionConfig::default())
}

pub(super) fn session_with(config: SessionConfig) -> Session {
    let setup = validate(&hello(), &HelloLimits::default()).unwrap();
    Session::new(setup, config).unwrap()
}

/// The default configuration with partial plans on.
pub(super) fn partial() -> SessionConfig {
    SessionConfig {
        partial_plans: true,
        ..stopping()
    }
}

/// The default configuration without approach plans: a car with no plan stops.
pub(super) fn stopping() -> SessionConfig {
    SessionConfig {
        approach_closed_goals: false,
        ..SessionConfig::default()
    }
}

/// A cell's log-odds after one sighting `range_m` from the camera (occupied when `hit`) under
/// `s`'s evidence rule (`groundnav_depth::evidence`).
pub(super) fn once(s: &Session, range_m: f64, hit: bool) -> f32 {
    use groundnav_depth::evidence::{range_weight, updated};
    let p = &s.memory.params;
    updated(p, 0.0, hit, range_weight(p, range_m))
}

/// Whether `l` is within 0.02 of `expect` (a cell's nearest sample in a frame may lie up to a
/// cell nearer than the point asked for: a few hundredths of weight).
pub(super) fn near(l: f32, expect: f32) -> bool {
    (l - expect).abs() < 0.02
}

pub(super) fn pose(x: f64, y: f64, yaw: f64) -> Pose {
    Pose {
        x_m: x,
        y_m: y,
        yaw_rad: yaw,
    }
}

/// Floor on every row below `first_floor_row` (all rows when 0).
pub(super) fn mask_from_row(k: &Intrinsics, first_floor_row: usize) -> FloorMask {
    FloorMask::from_fn(k.width as usize, k.height as usize, |_, y| {
        y >= first_floor_row
    })
}

pub(super) fn panned_session(max_pan_rad: f64) -> Session {
    let mut h = hello();
    h.camera.max_pan_rad = Some(max_pan_rad);
    let setup = validate(&h, &HelloLimits::default()).unwrap();
    Session::new(setup, SessionConfig::default()).unwrap()
}

pub(super) fn wall_ahead(s: &Session) -> (FloorMask, FloorMask, Vehicle, PlanPose) {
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
pub(super) fn drive_at_a_wall(config: SessionConfig) -> (Vec<Reason>, f64) {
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

/// Walls the session knows from the start: x in 2.8..2.9 m below y = 1.0 m but for a gap
/// of cells whose centres lie in `gap` (metres of y), and y in 0.9..1.0 m east of x = 2.8.
/// g1 (3.2..3.6, 0.2..0.6) lies behind them.
pub(super) fn wall_off_g1(s: &mut Session, gap: std::ops::Range<f64>) {
    let grid = s.memory.map.to_grid();
    for (i, f) in s.memory.fixed.iter_mut().enumerate() {
        let [x, y] = grid.cell_centre(i % grid.width(), i / grid.width());
        let west = (2.8..=2.9).contains(&x) && y <= 1.0 && !gap.contains(&y);
        let north = (0.9..=1.0).contains(&y) && x >= 2.8;
        *f = west || north;
    }
}

/// `wall_off_g1`'s walls (no gap) as mapped obstacles instead of declared ones (seen
/// occupied in two frames from their own cell, at full weight: log-odds 1.7), and one mapped
/// obstacle cell at `near`.
pub(super) fn map_walls_around_g1(s: &mut Session, near: [f64; 2]) {
    wall_off_g1(s, 0.0..0.0);
    let grid = s.memory.map.to_grid();
    let mut cells = vec![near];
    for (i, f) in s.memory.fixed.iter_mut().enumerate() {
        if std::mem::take(f) {
            cells.push(grid.cell_centre(i % grid.width(), i / grid.width()));
        }
    }
    let seen = FrameObservation {
        free: Vec::new(),
        occupied: vec![FloorPoint {
            forward_m: 0.0,
            left_m: 0.0,
        }],
    };
    for [x, y] in cells {
        for _ in 0..2 {
            s.memory.map.integrate(&seen, &Pose2::new(x, y, 0.0));
        }
    }
}

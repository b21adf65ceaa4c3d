//! The map's evidence over a short drive through a synthetic scene whose floor masks are made
//! by brute force: a pixel is floor when its ray meets the floor and no leg (a square post
//! taller than the camera) stands between the camera and that floor point in plan view.

use super::*;

/// A square post taller than the camera: its centre (room metres) and half its side.
struct Leg {
    centre: [f64; 2],
    half_m: f64,
}

impl Leg {
    /// Whether the plan-view segment from `a` to `b` (room metres) meets the post's square
    /// (the slab test).
    fn blocks(&self, a: [f64; 2], b: [f64; 2]) -> bool {
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for axis in 0..2 {
            let d = b[axis] - a[axis];
            let lo = self.centre[axis] - self.half_m - a[axis];
            let hi = self.centre[axis] + self.half_m - a[axis];
            if d.abs() < 1e-12 {
                if lo > 0.0 || hi < 0.0 {
                    return false;
                }
                continue;
            }
            let (mut u, mut v) = (lo / d, hi / d);
            if u > v {
                std::mem::swap(&mut u, &mut v);
            }
            t0 = t0.max(u);
            t1 = t1.min(v);
        }
        t0 <= t1
    }
}

/// The floor mask of camera `k` on `mount` at `pose` among `legs`, pixel by pixel.
fn brute_force_mask(k: &Intrinsics, mount: &CameraMount, pose: &Pose, legs: &[&Leg]) -> FloorMask {
    let p = Pose2::new(pose.x_m, pose.y_m, pose.yaw_rad);
    FloorMask::from_fn(k.width as usize, k.height as usize, |u, v| {
        let Some([f, l]) = mount.pixel_to_floor(k, u as f64 + 0.5, v as f64 + 0.5) else {
            return false;
        };
        let floor = p.to_world(f, l);
        legs.iter()
            .all(|leg| !leg.blocks([pose.x_m, pose.y_m], floor))
    })
}

/// Whether any map cell within `reach_m` of room point `at` is occupied.
fn occupied_near(s: &Session, at: [f64; 2], reach_m: f64) -> bool {
    let g = s.map_grid();
    (0..g.height()).any(|r| {
        (0..g.width()).any(|c| {
            let [x, y] = g.cell_centre(c, r);
            (x - at[0]).hypot(y - at[1]) <= reach_m && g.get(c, r) == Some(Cell::Occupied)
        })
    })
}

/// A car drives 1.3 m along y = 1.5 past a 2.5 cm post 27.5 cm to its left; in the first
/// frame only, a 6 cm post (a phantom: what a misread mask would put there) stands 20 cm to
/// its right, 0.8 m ahead. Returns the session after the drive, the leg and the phantom.
fn drive_past_a_leg(config: SessionConfig) -> (Session, Leg, Leg) {
    let mut s = session_with(config);
    let k = s.camera().scaled_to(320, 240);
    let mount = s.mount;
    let leg = Leg {
        centre: [2.025, 1.775],
        half_m: 0.0125,
    };
    let phantom = Leg {
        centre: [1.425, 1.275],
        half_m: 0.03,
    };
    for i in 0..27 {
        let at = pose(0.6 + 0.05 * i as f64, 1.5, 0.0);
        let legs: Vec<&Leg> = if i == 0 {
            vec![&leg, &phantom]
        } else {
            vec![&leg]
        };
        s.step(&at, &brute_force_mask(&k, &mount, &at, &legs), &k);
    }
    (s, leg, phantom)
}

/// The evidence rule of `--map-decay-per-frame 0.005 --map-far-weight 0.4`.
fn weighted_and_decaying() -> SessionConfig {
    SessionConfig {
        map_decay_per_frame: 0.005,
        map_far_weight: 0.4,
        ..SessionConfig::default()
    }
}

#[test]
fn a_thin_leg_stays_occupied_and_a_phantom_seen_once_is_cleared() {
    for config in [weighted_and_decaying(), SessionConfig::default()] {
        thin_leg_kept_phantom_cleared(config);
    }
}

fn thin_leg_kept_phantom_cleared(config: SessionConfig) {
    let (s, leg, phantom) = drive_past_a_leg(config);
    let cell = 0.05;
    // The leg stays in the map after it left the view (at x ≈ 1.58, six frames before the
    // end), within a cell of where it stands.
    assert!(
        occupied_near(&s, leg.centre, 1.5 * cell),
        "the leg was cleared"
    );
    // Nothing else is occupied: the phantom was seen free from nearer in later frames.
    assert!(
        !occupied_near(&s, phantom.centre, 3.0 * cell),
        "the phantom stayed"
    );
    let g = s.map_grid();
    let (c, r) = g.cell_at(phantom.centre[0], phantom.centre[1]).unwrap();
    assert_eq!(g.get(c, r), Some(Cell::Free));
    let stray = (0..g.height())
        .flat_map(|r| (0..g.width()).map(move |c| (c, r)))
        .filter(|&(c, r)| g.get(c, r) == Some(Cell::Occupied))
        .filter(|&(c, r)| {
            let [x, y] = g.cell_centre(c, r);
            (x - leg.centre[0]).hypot(y - leg.centre[1]) > 2.0 * cell
        })
        .count();
    assert_eq!(stray, 0, "occupied cells away from the leg");
    // The floor beside the leg, between it and the car's path, is free.
    let (c, r) = g.cell_at(2.025, 1.625).unwrap();
    assert_eq!(g.get(c, r), Some(Cell::Free));
}

#[test]
fn the_sessions_evidence_settings_reach_its_map() {
    // One frame of floor up to row 200 (its edge 0.8 m ahead), twice: with the far weight
    // the edge's cell gets 0.87 · 0.85 per frame, decayed by 0.5 % in between.
    let mut s = session_with(weighted_and_decaying());
    let k = *s.camera();
    let edge = s.mount.pixel_to_floor(&k, k.cx, 199.5).unwrap()[0];
    let mask = mask_from_row(&k, 200);
    s.step(&pose(1.0, 1.5, 0.0), &mask, &k);
    let first = s.log_odds_at(1.0 + edge, 1.5).unwrap();
    assert!(near(first, once(&s, edge, true)), "{first}");
    assert!(first < 0.8, "{first}: not weighted");
    s.step(&pose(1.0, 1.5, 0.0), &mask, &k);
    let second = s.log_odds_at(1.0 + edge, 1.5).unwrap();
    assert!((second - (0.995 * first + first)).abs() < 1e-5, "{second}");
    // With the defaults: no weighting, no decay.
    let mut s = session();
    s.step(&pose(1.0, 1.5, 0.0), &mask, &k);
    s.step(&pose(1.0, 1.5, 0.0), &mask, &k);
    assert_eq!(s.log_odds_at(1.0 + edge, 1.5).unwrap(), 1.7);
}

//! Occupancy maps: one frame, two frames fused across a known pose, a simulator scene.

use groundnav_core::camera::{CameraMount, Intrinsics, Pose2};
use groundnav_core::grid::Cell;
use groundnav_depth::evidence::{decayed, frames_until_below, range_weight, updated};
use groundnav_depth::floor_geometry::{ColumnParams, FloorMask, FloorPoint, column_distances};
use groundnav_depth::mapping::{
    FrameObservation, LogOddsMap, MapParams, local_grid, observe_frame,
};

/// A wall across the view at `d` metres ahead: free floor up to it, occupied on it.
fn wall_ahead(d: f64) -> FrameObservation {
    let mut obs = FrameObservation::default();
    for i in -20..=20 {
        let left = i as f64 * 0.01;
        for j in 1..(d / 0.01) as i32 {
            obs.free.push(FloorPoint {
                forward_m: j as f64 * 0.01,
                left_m: left,
            });
        }
        obs.occupied.push(FloorPoint {
            forward_m: d,
            left_m: left,
        });
    }
    obs
}

#[test]
fn two_frames_fuse_across_a_known_pose() {
    let opts = MapParams {
        resolution_m: 0.1,
        ..MapParams::default()
    };
    let mut map = LogOddsMap::covering(0.0, -1.0, 4.0, 1.0, opts).unwrap();
    // From x = 0.5 facing +x the wall is 2 m ahead; after driving 1 m forward, 1 m ahead.
    map.integrate(&wall_ahead(2.0), &Pose2::new(0.5, 0.0, 0.0));
    map.integrate(&wall_ahead(1.0), &Pose2::new(1.5, 0.0, 0.0));
    let g = map.to_grid();
    let at = |x: f64, y: f64| {
        let (c, r) = g.cell_at(x, y).unwrap();
        g.get(c, r).unwrap()
    };
    assert_eq!(at(2.5, 0.0), Cell::Occupied);
    assert_eq!(at(1.0, 0.0), Cell::Free);
    assert_eq!(at(2.0, 0.1), Cell::Free);
    assert_eq!(at(3.0, 0.0), Cell::Unknown);
    assert_eq!(at(1.0, 0.8), Cell::Unknown);
    // Seen occupied twice: 2 * 0.85; seen free twice: 2 * -0.4.
    let (c, r) = map.cell_at(2.5, 0.0).unwrap();
    assert!((map.log_odds(c, r).unwrap() - 1.7).abs() < 1e-6);
    let (c, r) = map.cell_at(2.0, 0.0).unwrap();
    assert!((map.log_odds(c, r).unwrap() + 0.8).abs() < 1e-6);
    // Only the first frame saw x = 1 m (the second stood at 1.5 m).
    let (c, r) = map.cell_at(1.0, 0.0).unwrap();
    assert!((map.log_odds(c, r).unwrap() + 0.4).abs() < 1e-6);
}

#[test]
fn a_turned_pose_places_the_wall_on_the_side() {
    let opts = MapParams {
        resolution_m: 0.1,
        ..MapParams::default()
    };
    let mut map = LogOddsMap::covering(-2.0, -2.0, 2.0, 2.0, opts).unwrap();
    // Facing +y (90 degrees), a wall 1.5 m ahead is at y = 1.5.
    map.integrate(
        &wall_ahead(1.5),
        &Pose2::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
    );
    let g = map.to_grid();
    let (c, r) = g.cell_at(0.0, 1.5).unwrap();
    assert_eq!(g.get(c, r), Some(Cell::Occupied));
    let (c, r) = g.cell_at(1.5, 0.0).unwrap();
    assert_eq!(g.get(c, r), Some(Cell::Unknown));
}

#[test]
fn log_odds_stay_bounded_and_a_moved_obstacle_clears() {
    let opts = MapParams {
        resolution_m: 0.1,
        ..MapParams::default()
    };
    let mut map = LogOddsMap::covering(0.0, -1.0, 4.0, 1.0, opts).unwrap();
    let pose = Pose2::new(0.0, 0.0, 0.0);
    for _ in 0..50 {
        map.integrate(&wall_ahead(1.0), &pose);
    }
    let (c, r) = map.cell_at(1.0, 0.0).unwrap();
    assert_eq!(map.log_odds(c, r), Some(opts.log_odds_max));
    // The obstacle goes away: the cell is seen free from then on and flips within
    // (max + threshold) / 0.4 = 10 frames, not 50.
    let mut frames = 0;
    while map.to_grid().get(c, r) != Some(Cell::Free) {
        map.integrate(&wall_ahead(2.0), &pose);
        frames += 1;
        assert!(frames <= 10, "still not free after {frames} frames");
    }
    assert_eq!(frames, 10);
}

/// The Pi camera at 640x480, 0.1 m above the floor, pitched 0.15 rad down.
fn low_camera() -> (Intrinsics, CameraMount) {
    let mount = CameraMount {
        height_m: 0.1,
        pitch_rad: 0.15,
    };
    (Intrinsics::raspberry_pi_640x480(), mount)
}

#[test]
fn one_frame_maps_free_floor_up_to_the_boundary_in_the_cars_frame() {
    let (k, mount) = low_camera();
    // A wall standing 1.2 m ahead across the whole view: the floor ends at its foot.
    let (_, v_wall) = mount.floor_to_pixel(&k, 1.2, 0.0).unwrap();
    let mask = FloorMask::from_fn(640, 480, |u, v| {
        let foot = mount
            .floor_to_pixel(&k, 1.2, -(u as f64 - k.cx) / k.fx * 1.2)
            .unwrap()
            .1;
        (v as f64) > foot.max(v_wall - 50.0)
    });
    let cols = column_distances(&k, &mount, &mask, None, &ColumnParams::default());
    let opts = MapParams::default();
    let obs = observe_frame(&k, &mount, &mask, &cols, &opts);
    for p in &obs.occupied {
        assert!((p.forward_m - 1.2).abs() < 0.02, "{p:?}");
    }
    assert!(obs.free.iter().all(|p| p.forward_m < 1.21));
    let g = local_grid(&obs, &opts).unwrap();
    let cell = |f: f64, l: f64| {
        let (c, r) = g.cell_at(f, l).unwrap();
        g.get(c, r).unwrap()
    };
    assert_eq!(cell(1.2, 0.0), Cell::Occupied);
    assert_eq!(cell(0.8, 0.0), Cell::Free);
    assert_eq!(cell(0.8, 0.3), Cell::Free);
    assert_eq!(cell(2.0, 0.0), Cell::Unknown);
    // Behind the camera and outside the field of view nothing is known.
    assert_eq!(cell(0.3, 1.0), Cell::Unknown);
}

#[test]
fn a_boundary_beyond_the_obstacle_range_ends_the_free_floor_but_is_not_an_obstacle() {
    let (k, mount) = low_camera();
    // The floor ends along the image row of a point 2.0 m straight ahead.
    let (_, v_end) = mount.floor_to_pixel(&k, 2.0, 0.0).unwrap();
    let mask = FloorMask::from_fn(640, 480, |_, v| (v as f64) > v_end);
    let cols = column_distances(&k, &mount, &mask, None, &ColumnParams::default());
    let observe = |obstacle_range_m: f64| {
        let opts = MapParams {
            obstacle_range_m,
            ..MapParams::default()
        };
        observe_frame(&k, &mount, &mask, &cols, &opts)
    };
    let far = observe(4.0);
    let near_only = observe(1.5);
    // Within range: one occupied point per column on the row (2.0 m ahead in the centre, to
    // the row's half-pixel, which spans ~8 cm there; farther to the sides along the same row).
    assert_eq!(far.occupied.len(), cols.len());
    assert!(
        far.occupied
            .iter()
            .all(|p| p.forward_m > 1.9 && p.forward_m < 2.1 && p.range_m() < 2.6)
    );
    // Beyond it: no obstacle at all, and the same free floor up to the row.
    assert!(near_only.occupied.is_empty());
    assert_eq!(near_only.free, far.free);
    assert!(near_only.free.iter().any(|p| p.forward_m > 1.9));
    assert!(near_only.free.iter().all(|p| p.forward_m < 2.1));
}

#[test]
fn the_map_of_a_simulator_scene_matches_its_true_map() {
    let k = Intrinsics::raspberry_pi_640x480();
    let mut free_ok = 0usize;
    let mut free_total = 0usize;
    let mut occ_ok = 0usize;
    let mut occ_total = 0usize;
    for index in 0..2 {
        let scene = groundnav_sim::scene::generate_scene(5, index, &k);
        let meta = &scene.data.meta;
        let truth = meta.map_grid(scene.data.map.as_ref().unwrap()).unwrap();
        let mask = FloorMask::from_gray(scene.data.floor0.as_ref().unwrap());
        let mount = meta.mount();
        let cols = column_distances(&k, &mount, &mask, None, &ColumnParams::default());
        let opts = MapParams::default();
        let obs = observe_frame(&k, &mount, &mask, &cols, &opts);
        let mut map =
            LogOddsMap::new(truth.width(), truth.height(), truth.origin_m(), opts).unwrap();
        map.integrate(&obs, &meta.pose());
        let ours = map.to_grid();
        let near_obstacle = |c: usize, r: usize| {
            (c.saturating_sub(2)..=c + 2).any(|cc| {
                (r.saturating_sub(2)..=r + 2).any(|rr| truth.get(cc, rr) == Some(Cell::Occupied))
            })
        };
        for r in 0..ours.height() {
            for c in 0..ours.width() {
                match ours.get(c, r) {
                    Some(Cell::Free) => {
                        free_total += 1;
                        // The true map marks cells within half a cell of an obstacle.
                        if truth.get(c, r) == Some(Cell::Free) || near_obstacle(c, r) {
                            free_ok += 1;
                        }
                    }
                    Some(Cell::Occupied) => {
                        occ_total += 1;
                        if near_obstacle(c, r) {
                            occ_ok += 1;
                        }
                    }
                    _ => {}
                }
            }
        }
    }
    assert!(free_total > 1000, "{free_total} free cells");
    let free_precision = free_ok as f64 / free_total as f64;
    let occ_precision = occ_ok as f64 / occ_total as f64;
    assert!(
        free_precision > 0.98,
        "free cells free in truth: {free_precision}"
    );
    // Overhangs (a table top seen above the floor) put the boundary beyond the true obstacle.
    assert!(
        occ_precision > 0.7,
        "occupied cells near a true obstacle: {occ_precision} of {occ_total}"
    );
}

/// The session's evidence rule: 5 cm cells, range weighting to 0.4 at 1.5 m, decay 0.005.
fn evidence_params() -> MapParams {
    MapParams {
        resolution_m: 0.05,
        max_range_m: 1.5,
        obstacle_range_m: 1.5,
        full_weight_within_m: 0.6,
        far_weight: 0.4,
        decay_per_frame: 0.005,
        ..MapParams::default()
    }
}

#[test]
fn the_weight_is_one_near_and_the_far_weight_at_the_maximum_range() {
    let p = evidence_params();
    assert_eq!(range_weight(&p, 0.2), 1.0);
    assert_eq!(range_weight(&p, 0.6), 1.0);
    assert!((range_weight(&p, 1.05) - 0.7).abs() < 1e-6);
    assert!((range_weight(&p, 1.5) - 0.4).abs() < 1e-6);
    assert!((range_weight(&p, 3.0) - 0.4).abs() < 1e-6);
}

#[test]
fn the_evidence_rules_documented_figures_hold() {
    let p = evidence_params();
    let t = p.decision_threshold;
    // Seen once at 1.5 m: 0.34, not occupied; twice: occupied.
    let once = updated(&p, 0.0, true, range_weight(&p, 1.5));
    assert!(once <= t, "{once}");
    let twice = updated(&p, decayed(&p, once), true, range_weight(&p, 1.5));
    assert!(twice > t, "{twice}");
    // A phantom at the bound seen free from near: 8 frames to leave "occupied".
    let n = frames_until_below(&p, p.log_odds_max, p.log_odds_free, t);
    assert_eq!(n, Some(8));
    // Not seen at all: 460 frames from the bound to unknown (3.5 · 0.995^n ≤ 0.35).
    let fade = frames_until_below(&p, p.log_odds_max, 0.0, t).unwrap();
    let closed = ((t / p.log_odds_max).ln() / (1.0 - p.decay_per_frame).ln()).ceil();
    assert_eq!(fade as f32, closed);
    assert_eq!(fade, 460);
}

/// One frame through the map: decay, then the observation.
fn frame(map: &mut LogOddsMap, obs: &FrameObservation, pose: &Pose2) {
    map.decay();
    map.integrate(obs, pose);
}

fn point(forward_m: f64, left_m: f64) -> FloorPoint {
    FloorPoint { forward_m, left_m }
}

#[test]
fn a_phantom_at_the_bound_is_cleared_after_the_documented_frames_of_free_evidence() {
    let p = evidence_params();
    let mut map = LogOddsMap::covering(0.0, -1.0, 2.0, 1.0, p).unwrap();
    let pose = Pose2::new(0.0, 0.0, 0.0);
    // Seen occupied from 0.4 m (full weight) until it is at the upper bound.
    let hit = FrameObservation {
        free: vec![],
        occupied: vec![point(0.425, 0.025)],
    };
    for _ in 0..10 {
        frame(&mut map, &hit, &pose);
    }
    let (c, r) = map.cell_at(0.425, 0.025).unwrap();
    assert_eq!(map.log_odds(c, r), Some(p.log_odds_max));
    // Then seen free from as near: 3.5 · 0.995^n − 0.4 · (1 − 0.995^n) / 0.005 ≤ 0.35 first
    // at n = 8 (7 frames leave 0.62).
    let n = frames_until_below(&p, p.log_odds_max, p.log_odds_free, p.decision_threshold);
    assert_eq!(n, Some(8));
    let miss = FrameObservation {
        free: vec![point(0.425, 0.025)],
        occupied: vec![],
    };
    let state = |map: &LogOddsMap| map.to_grid().get(c, r).unwrap();
    for i in 1..=8 {
        frame(&mut map, &miss, &pose);
        let expect = if i < 8 { Cell::Occupied } else { Cell::Unknown };
        assert_eq!(state(&map), expect, "after {i} free frames");
    }
    // Two more make it free: 0.22 → −0.18 → −0.58.
    frame(&mut map, &miss, &pose);
    frame(&mut map, &miss, &pose);
    assert_eq!(state(&map), Cell::Free);
}

#[test]
fn far_sightings_weigh_less_and_a_cell_hit_every_frame_stays_occupied_under_decay() {
    let p = evidence_params();
    let mut map = LogOddsMap::covering(0.0, -1.0, 2.0, 1.0, p).unwrap();
    let pose = Pose2::new(0.0, 0.0, 0.0);
    // One sighting at 1.49 m: weight 0.41, 0.41 · 0.85 = 0.35-, not occupied; at 0.48 m:
    // 0.85, occupied.
    let obs = FrameObservation {
        free: vec![],
        occupied: vec![point(1.49, 0.025), point(0.475, -0.025)],
    };
    frame(&mut map, &obs, &pose);
    let far = map.cell_at(1.49, 0.025).unwrap();
    let near = map.cell_at(0.475, -0.025).unwrap();
    let range = 1.49f64.hypot(0.025);
    let w = 1.0 - (range - 0.6) / 0.9 * 0.6;
    let l_far = map.log_odds(far.0, far.1).unwrap();
    assert!((l_far - 0.85 * w as f32).abs() < 1e-5, "{l_far}");
    assert_eq!(map.to_grid().get(far.0, far.1), Some(Cell::Unknown));
    assert_eq!(map.log_odds(near.0, near.1), Some(0.85));
    // Hit every frame for 2000 frames (ten half-lives of the decay): both stay occupied, at
    // the bound.
    for _ in 0..2000 {
        frame(&mut map, &obs, &pose);
    }
    assert_eq!(map.log_odds(far.0, far.1), Some(p.log_odds_max));
    assert_eq!(map.log_odds(near.0, near.1), Some(p.log_odds_max));
    // No longer seen: unknown after 460 frames (3.5 · 0.995^n ≤ 0.35), not before.
    let empty = FrameObservation::default();
    for _ in 0..459 {
        frame(&mut map, &empty, &pose);
    }
    assert_eq!(map.to_grid().get(near.0, near.1), Some(Cell::Occupied));
    frame(&mut map, &empty, &pose);
    assert_eq!(map.to_grid().get(near.0, near.1), Some(Cell::Unknown));
}

//! Perception and mapping: what a frame's floor mask puts in the map.

use super::*;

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
        assert!(
            super::near(l, once(&s, f, false)),
            "free once at {f} m ahead: {l}"
        );
        assert!(l < -0.35, "{l}");
    }
    // Occupied at the edge (weighted by its range), unknown beyond it and behind the car's
    // footprint.
    let at_edge = s.log_odds_at(1.0 + edge, 1.5).unwrap();
    assert!(super::near(at_edge, once(&s, edge, true)), "{at_edge}");
    assert!(at_edge > 0.35, "{at_edge}");
    assert_eq!(s.log_odds_at(1.0 + edge + 0.2, 1.5).unwrap(), 0.0);
    assert_eq!(s.log_odds_at(0.6, 1.5).unwrap(), 0.0);
    // The footprint is free.
    assert_eq!(s.log_odds_at(1.0, 1.5).unwrap(), -0.4);
    // Facing +y instead, the same mask maps to the north.
    s.step(&pose(1.0, 1.5, std::f64::consts::FRAC_PI_2), &mask, &k);
    let north = s.log_odds_at(1.0, 1.5 + edge).unwrap();
    assert!(super::near(north, once(&s, edge, true)), "{north}");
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
    let at_edge = s.log_odds_at(1.0 + edge * c, 1.0 + edge * sn).unwrap();
    assert!(near(at_edge, once(&s, edge, true)), "{at_edge}");
    let mid = 0.5 * edge;
    let l = s.log_odds_at(1.0 + mid * c, 1.0 + mid * sn).unwrap();
    assert!(near(l, once(&s, mid, false)), "{l}");
    // Nothing is mapped straight ahead of the car, where the camera did not look.
    assert_eq!(s.log_odds_at(1.0 + edge, 1.0).unwrap(), 0.0);
    assert_eq!(s.log_odds_at(1.0 + mid, 1.0).unwrap(), 0.0);
    // The footprint is the car's own cell.
    assert_eq!(s.log_odds_at(1.0, 1.0).unwrap(), -0.4);
}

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
    let (narrow, _) = decimate_columns(
        &mask_from_row(&k, 300),
        &k,
        s.memory.cell_m,
        s.config.max_range_m,
    );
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
    let at_edge = s.log_odds_at(1.0 + edge, 1.5).unwrap();
    assert!(near(at_edge, once(&s, edge, true)), "{at_edge}");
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

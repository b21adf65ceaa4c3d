//! The tracker's checks, the pan servo, the collision layer and the area.

use super::*;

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
    let grid = s.memory.map.to_grid();
    let occupied: Vec<[f64; 2]> = (0..grid.cells().len())
        .filter(|&i| grid.cells()[i] == Cell::Occupied)
        .map(|i| world.centre(i % grid.width(), i / grid.width()))
        .collect();
    assert!(occupied.len() > 5, "{} occupied cells", occupied.len());
    let radius = s.car.radius_m / s.memory.cell_m;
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
                unlike_layer += (world.impassable()[world.index(c, r)] != (d < radius)) as usize;
            }
        }
    }
    assert!(
        checked > 1000 && unlike_layer > 0,
        "{checked} {unlike_layer}"
    );
}

/// A session whose hello declares a pan servo of `max_pan_rad`.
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
    let active = s.plan.active.as_ref().unwrap();
    let path: Vec<[f64; 2]> = active.track.points[active.progress.vertex..]
        .iter()
        .map(|q| {
            [
                s.memory.origin_m[0] + q[0] * s.memory.cell_m,
                s.memory.origin_m[1] + q[1] * s.memory.cell_m,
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
#[test]
fn a_gap_the_margin_closes_is_planned_through_with_the_radius_alone() {
    // Radius 0.15 m = 3 cells, margin 0.05 m: the planner keeps 4 cells from a wall. A gap
    // of 8 cells (0.4 m) has free centre cells for the radius, none for the margin.
    let mut s = session();
    let k = *s.camera();
    wall_off_g1(&mut s, 0.3..0.7);
    let p = pose(0.4, 0.4, 0.0);
    let grid = s.memory.map.to_grid();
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
#[test]
fn a_pose_outside_the_area_stops_the_car() {
    let mut s = session();
    let k = *s.camera();
    let a = s.step(&pose(-1.0, 1.0, 0.0), &mask_from_row(&k, 0), &k);
    assert_eq!((a.stop, a.reason), (true, Reason::OutsideArea));
}

#[test]
fn the_plan_is_given_in_room_metres_from_the_car_on() {
    let mut s = session();
    assert!(s.plan_path_m().is_empty(), "no plan before the first frame");
    let k = *s.camera();
    let at = pose(0.4, 0.4, std::f64::consts::FRAC_PI_2);
    s.step(&at, &mask_from_row(&k, 0), &k);
    let plan = s.plan_path_m();
    let world = s.world(&at, false).unwrap();
    let active = s.plan.active.as_ref().expect("a plan on open floor");
    let want: Vec<[f64; 2]> = active.track.points[active.progress.vertex..]
        .iter()
        .map(|&p| world.to_metres(p))
        .collect();
    assert_eq!(plan.len(), want.len());
    assert!(plan.len() > 5, "{plan:?}");
    for (p, w) in plan.iter().zip(&want) {
        assert!(
            (p[0] - w[0]).abs() < 1e-9 && (p[1] - w[1]).abs() < 1e-9,
            "{p:?} {w:?}"
        );
    }
    let d = (plan[0][0] - at.x_m).hypot(plan[0][1] - at.y_m);
    assert!(d < 0.2, "the plan starts {d} m from the car");
}

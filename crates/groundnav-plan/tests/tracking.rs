//! Tracking: known geometry (a straight path is followed on the line), gates (a path that only
//! grazes a region still takes the car inside it), repeatable noise, and the bicycle's turning
//! radius.

use groundnav_plan::control::{
    Kinematics, Pose, Stepper, TrackPlan, TrackProgress, TrackerParams, Vehicle, track,
};
use groundnav_plan::mission::Mission;
use groundnav_plan::report::regions_visited;
use groundnav_plan::search::Planner;
use groundnav_plan::world::{Clearance, Region, RegionShape, World, inflate};

fn open_world(regions: Vec<Region>) -> World {
    World::new(60, 30, 0.1, [0.0, 0.0], vec![false; 1800], regions, 0.0).unwrap()
}

#[test]
fn a_straight_path_is_followed_on_the_line() {
    let world = open_world(vec![]);
    let plan = TrackPlan {
        points: (5..=50).map(|i| [i as f64, 15.0]).collect(),
        gates: vec![],
    };
    let start = Pose {
        x_m: 0.5,
        y_m: 1.5,
        heading_rad: 0.0,
    };
    for vehicle in [Vehicle::report_turn_model(), Vehicle::real_car()] {
        let kin = Kinematics {
            vehicle: vehicle.clone(),
            ..Kinematics::report()
        };
        let t = track(&world, &plan, start, &kin, &TrackerParams::default()).unwrap();
        assert!(t.completed);
        // The report's candidates (-45, -43, ..., 45 degrees) have no zero turn: the car
        // alternates +-1 degree and stays within 0.15 m * sin(1 deg) = 2.6 mm of the line. The
        // bicycle's (-30, -28, ..., 30) include zero: it drives exactly on the line.
        let (tol, turn) = match vehicle {
            Vehicle::Turn { .. } => (0.0027, 1f64.to_radians()),
            Vehicle::Bicycle { .. } => (1e-9, 0.0),
        };
        for s in &t.samples {
            assert!(
                (s.pose.y_m - 1.5).abs() < tol,
                "{vehicle:?} left the line: {s:?}"
            );
        }
        // 4.5 m at 0.15 m per period: 30 periods (within one period of the finish tolerance).
        assert!(
            (29..=31).contains(&t.controls.len()),
            "{}",
            t.controls.len()
        );
        assert!(
            t.controls
                .iter()
                .all(|c| (c.input_rad.abs() - turn).abs() < 1e-9 && c.speed_m_s == 0.5)
        );
        assert_eq!(t.samples.len(), t.controls.len() + 1);
    }
}

#[test]
fn a_path_grazing_a_region_still_takes_the_car_inside() {
    // Region a is a 7 x 7 block whose nearest cell to the start is its corner (40, 6).
    let a = Region {
        name: "a".into(),
        shape: RegionShape::Rect {
            x: 40.0,
            y: 0.0,
            width: 6.0,
            height: 6.0,
        },
        impassable: false,
    };
    let world = open_world(vec![a]);
    let mission = Mission::parse("F a").unwrap();
    let start_cell = (5, 29 - 20);
    let plan = mission
        .plan(&mut Planner::new(), &world, start_cell)
        .unwrap();
    let tp = TrackPlan::from_plan(&world, &plan, 1);
    assert_eq!(tp.gates.len(), 1);
    let start = Pose {
        x_m: 0.5,
        y_m: 2.0,
        heading_rad: 0.0,
    };
    for vehicle in [Vehicle::report_turn_model(), Vehicle::real_car()] {
        let kin = Kinematics {
            vehicle,
            ..Kinematics::report()
        };
        let t = track(&world, &tp, start, &kin, &TrackerParams::default()).unwrap();
        assert!(t.completed);
        assert_eq!(t.gates_passed, 1);
        assert_eq!(regions_visited(&world, &t), vec!["a".to_string()]);
    }
}

#[test]
fn noise_is_repeatable_by_seed() {
    let world = open_world(vec![]);
    let plan = TrackPlan {
        points: (5..=50).map(|i| [i as f64, 15.0]).collect(),
        gates: vec![],
    };
    let start = Pose {
        x_m: 0.5,
        y_m: 1.5,
        heading_rad: 0.0,
    };
    let kin = Kinematics::report();
    let cfg = |seed| TrackerParams {
        position_noise_m: 0.01,
        heading_noise_rad: 0.02,
        seed,
        ..Default::default()
    };
    let a = track(&world, &plan, start, &kin, &cfg(1)).unwrap();
    let b = track(&world, &plan, start, &kin, &cfg(1)).unwrap();
    let c = track(&world, &plan, start, &kin, &cfg(2)).unwrap();
    assert_eq!(a, b);
    assert_ne!(a.samples, c.samples);
    assert!(a.completed && c.completed);
    // The controller corrects the noise: the car stays near the line.
    assert!(a.samples.iter().all(|s| (s.pose.y_m - 1.5).abs() < 0.1));
}

#[test]
fn full_lock_bicycle_turns_on_its_minimum_radius() {
    // Aim far to the left: every period takes the full steering lock, so the trajectory is a
    // circle of radius wheelbase / tan(max steer).
    let world = open_world(vec![]);
    let plan = TrackPlan {
        points: vec![[30.0, 29.0]],
        gates: vec![],
    };
    let start = Pose {
        x_m: 3.0,
        y_m: 0.5,
        heading_rad: 0.0,
    };
    let vehicle = Vehicle::Bicycle {
        wheelbase_m: 0.2,
        max_steer_rad: 0.3,
        step_rad: 0.05,
    };
    let kin = Kinematics {
        vehicle,
        speed_m_s: 0.2,
        period_s: 0.1,
    };
    let cfg = TrackerParams {
        max_periods: 5,
        ..Default::default()
    };
    let t = track(&world, &plan, start, &kin, &cfg).unwrap();
    assert!(t.controls.iter().all(|c| (c.input_rad - 0.3).abs() < 1e-9));
    let r = 0.2 / 0.3f64.tan();
    for s in &t.samples {
        let d = ((s.pose.x_m - 3.0).powi(2) + (s.pose.y_m - 0.5 - r).powi(2)).sqrt();
        assert!((d - r).abs() < 1e-9);
    }
}

#[test]
fn a_car_that_cannot_stop_keeps_a_way_out_in_a_small_room() {
    // 2 m x 1 m at 5 cm cells with a wall; the real car turns on a 0.28 m radius (5.5 cells),
    // so greedy one-period choices alone drive it off the map. With the escape check no sample
    // leaves the free space.
    let (w, h) = (40, 20);
    let mut impassable = vec![false; w * h];
    for r in 0..14 {
        impassable[r * w + 20] = true;
    }
    let rect = |name: &str, x: f64, y: f64| Region {
        name: name.into(),
        shape: RegionShape::Rect {
            x,
            y,
            width: 3.0,
            height: 3.0,
        },
        impassable: false,
    };
    let world = World::new(
        w,
        h,
        0.05,
        [0.0, 0.0],
        impassable,
        vec![rect("a", 2.0, 2.0), rect("b", 34.0, 12.0)],
        1.0,
    )
    .unwrap();
    let mission = Mission::parse("G F a && G F b").unwrap();
    let plan = mission
        .plan(&mut Planner::new(), &world, (5, h - 1 - 15))
        .unwrap();
    let tp = TrackPlan::from_plan(&world, &plan, 1);
    let kin = Kinematics {
        speed_m_s: 0.2,
        period_s: 0.1,
        vehicle: Vehicle::real_car(),
    };
    let start = Pose {
        x_m: 0.25,
        y_m: 0.75,
        heading_rad: 0.0,
    };
    let t = track(&world, &tp, start, &kin, &TrackerParams::default()).unwrap();
    assert!(t.completed);
    assert_eq!(t.forced_collisions, 0);
    for s in &t.samples {
        let [x, y] = world.from_metres([s.pose.x_m, s.pose.y_m]);
        assert!(
            !world.point_impassable(x, y),
            "sample in an impassable cell: {s:?}"
        );
    }
    assert_eq!(regions_visited(&world, &t), vec!["a", "b", "a", "b"]);
}

/// Distance (cells) from grid-frame point `p` to the square of the cell centred at `o`.
fn to_square(p: [f64; 2], o: [f64; 2]) -> f64 {
    let dx = ((p[0] - o[0]).abs() - 0.5).max(0.0);
    let dy = ((p[1] - o[1]).abs() - 0.5).max(0.0);
    dx.hypot(dy)
}

/// Unforced decisions, over a sweep of poses near a one-cell pole, whose motion comes nearer
/// than `radius` cells to the pole's square at one of the tracker's own check points.
fn motions_within_radius_of_a_pole(world: &World, pole: [f64; 2], radius: f64) -> usize {
    let kin = Kinematics {
        speed_m_s: 0.25,
        period_s: 0.25,
        vehicle: Vehicle::real_car(),
    };
    let mpc = world.metres_per_cell();
    let stepper = Stepper::new(mpc, &kin, &TrackerParams::default()).unwrap();
    let mut within = 0;
    for xi in 0..24 {
        for yi in 0..16 {
            for hi in 0..7 {
                let (x, y) = (12.0 + 0.31 * xi as f64, 10.0 + 0.29 * yi as f64);
                if to_square([x, y], pole) < radius + 0.25 {
                    continue;
                }
                let pose = Pose {
                    x_m: x * mpc,
                    y_m: y * mpc,
                    heading_rad: -0.6 + 0.2 * hi as f64,
                };
                let plan = TrackPlan {
                    points: (0..world.width()).map(|i| [i as f64, y]).collect(),
                    gates: vec![],
                };
                let mut progress = TrackProgress::default();
                let d = stepper.decide(world, &plan, &mut progress, pose);
                if d.forced || d.completed {
                    continue;
                }
                let substeps = 5; // the stepper's: 6.25 cm a period, checked every 1/4 cell
                let close = (1..=substeps).any(|s| {
                    let t = s as f64 / substeps as f64;
                    let p = kin
                        .vehicle
                        .step(pose, d.input_rad, kin.speed_m_s, kin.period_s * t);
                    to_square([p.x_m / mpc, p.y_m / mpc], pole) < radius
                });
                within += close as usize;
            }
        }
    }
    within
}

#[test]
fn with_a_clearance_the_tracker_keeps_the_radius_from_an_obstacle_square() {
    // 5 cm cells, a 10 cm car (2 cells), one obstacle cell: a thin pole at grid (20, 10).
    let (w, h) = (40, 24);
    let pole = [20.0, 10.0];
    let mut obstacle = vec![false; w * h];
    obstacle[(h - 1 - 10) * w + 20] = true;
    let radius = 2.0;
    // The stream session's layers: the radius and half a cell between cell centres for the
    // tracker, a margin more for the planner.
    let hard = inflate(&obstacle, w, h, radius + 0.5);
    let soft = inflate(&obstacle, w, h, radius + 1.5);
    let layered = World::with_layers(w, h, 0.05, [0.0; 2], hard, soft, vec![]).unwrap();
    let exact = layered
        .clone()
        .with_clearance(Clearance::new(w, h, obstacle, radius).unwrap())
        .unwrap();
    // A cell-quantised check lets some motions pass diagonally within the radius (the car's
    // point is up to half a cell's diagonal from its cell's centre); the clearance lets none.
    let by_layer = motions_within_radius_of_a_pole(&layered, pole, radius);
    assert!(
        by_layer > 0,
        "the layer alone should admit some: {by_layer}"
    );
    assert_eq!(motions_within_radius_of_a_pole(&exact, pole, radius), 0);
    // A clearance of another size is refused.
    let small = Clearance::new(3, 3, vec![false; 9], 1.0).unwrap();
    assert!(layered.with_clearance(small).is_err());
}

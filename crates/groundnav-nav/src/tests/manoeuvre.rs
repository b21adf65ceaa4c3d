//! Manoeuvres: backing off, turning out of a repeated back-off, creeping away, contacts.

use super::*;

#[test]
fn a_wall_just_ahead_is_backed_off_from_then_driven_around_without_touching_it() {
    // Too close to turn away (the turning radius is 0.28 m): it reverses for the four
    // periods of the default, plans again and drives on past the wall.
    let (reasons, nearest) = drive_at_a_wall(SessionConfig::default());
    let backing_off = [
        Reason::Reversing,
        Reason::Reversing,
        Reason::Reversing,
        Reason::Reversing,
        Reason::Replanned,
    ];
    assert_eq!(reasons[..5], backing_off, "{reasons:?}");
    assert_eq!(reasons.len(), 30, "it never stops: {reasons:?}");
    assert!(
        reasons[5..]
            .iter()
            .all(|r| *r == Reason::Tracking || *r == Reason::Replanned),
        "{reasons:?}"
    );
    assert!(nearest > 0.15, "came within {nearest} m of the wall");
}

#[test]
fn backing_off_keeps_the_planners_layer_from_a_wall_mapped_behind() {
    let mut s = session();
    let k = *s.camera();
    let (wall, blind, bike, mut p) = wall_ahead(&s);
    // Looking back first: the floor ends 0.35 m behind the car.
    let (_, v) = s.mount.floor_to_pixel(&k, 0.35, 0.0).unwrap();
    let back = mask_from_row(&k, v.ceil() as usize);
    s.step(&pose(p.x_m, p.y_m, std::f64::consts::PI), &back, &k);
    let grid = s.map_grid();
    let behind: Vec<[f64; 2]> = (0..grid.height())
        .flat_map(|r| (0..grid.width()).map(move |c| (c, r)))
        .filter(|&(c, r)| grid.get(c, r) == Some(Cell::Occupied))
        .map(|(c, r)| grid.cell_centre(c, r))
        .filter(|c| c[0] < p.x_m)
        .collect();
    assert!(!behind.is_empty(), "the wall behind is mapped");
    let nearest = |p: &PlanPose| {
        (behind.iter())
            .map(|c| (c[0] - p.x_m).hypot(c[1] - p.y_m))
            .fold(f64::INFINITY, f64::min)
    };
    // The hello's car has a radius of 0.15 m; the margin is 0.05 m, half a cell 0.025 m.
    let layer = 0.15 + 0.05 + 0.025;
    let start = nearest(&p);
    assert!(start > layer + 0.1, "{start} m behind at the start");
    // Then the wall 0.2 m ahead: too close to drive on, the car backs off towards the
    // wall behind, but stops reversing before the planner's layer round it (four periods
    // at 0.25 m/s would take it 0.25 m back, past the layer).
    let mut a = s.step(&pose(p.x_m, p.y_m, p.heading_rad), &wall, &k);
    let mut periods = 0;
    while a.reason == Reason::Reversing {
        periods += 1;
        p = bike.step(p, a.steering_rad, a.speed_m_s, 0.25);
        assert!(
            nearest(&p) >= layer - 1e-9,
            "period {periods}: {} m from the wall behind",
            nearest(&p)
        );
        a = s.step(&pose(p.x_m, p.y_m, p.heading_rad), &blind, &k);
    }
    assert!(
        (1..4).contains(&periods),
        "{periods} periods backing off, then {a:?}"
    );
}

/// Frames of floor only: from 0.8 m north and south of `start` and 0.4 m west of it,
/// facing south and north, and from `start` facing back, so that the floor west of the
/// car and beside it has been seen, but not the wall of [`wall_ahead`] (x >= 2.2 m).
fn look_around_from(s: &mut Session, start: &PlanPose) {
    let k = *s.camera();
    let floor = mask_from_row(&k, 0);
    let half_pi = 0.5 * std::f64::consts::PI;
    for (x, y, yaw) in [
        (start.x_m - 0.4, start.y_m + 0.8, -half_pi),
        (start.x_m - 0.4, start.y_m - 0.8, half_pi),
        (start.x_m, start.y_m, std::f64::consts::PI),
    ] {
        s.step(&pose(x, y, yaw), &floor, &k);
    }
}

#[test]
fn backing_off_towards_the_aim_turns_the_heading_towards_it_every_period() {
    let config = SessionConfig {
        back_off_toward_plan: true,
        ..SessionConfig::default()
    };
    let mut s = session_with(config);
    let k = *s.camera();
    let (wall, blind, bike, mut p) = wall_ahead(&s);
    // The floor behind and beside the car has been seen (a turning back-off keeps to it).
    look_around_from(&mut s, &p);
    let a = s.step(&pose(p.x_m, p.y_m, p.heading_rad), &wall, &k);
    assert_eq!(a.reason, Reason::Reversing, "{a:?}");
    let aim = s.back_off.aim().expect("the aim is kept");
    let error = |p: &PlanPose| angle_between((aim[1] - p.y_m).atan2(aim[0] - p.x_m), p.heading_rad);
    let side = (aim[1] - p.y_m).atan2(aim[0] - p.x_m);
    assert!(
        side.abs() > 0.1,
        "the plan goes round the wall: aim at {side} rad"
    );
    // Reversing on the opposite lock turns the heading towards the aim's side.
    assert!(
        a.steering_rad * side < 0.0,
        "{} against {side}",
        a.steering_rad
    );
    let mut answer = a;
    for period in 0..4 {
        let before = error(&p);
        p = bike.step(p, answer.steering_rad, answer.speed_m_s, 0.25);
        assert!(
            error(&p) < before,
            "period {period}: {} -> {}",
            before,
            error(&p)
        );
        answer = s.step(&pose(p.x_m, p.y_m, p.heading_rad), &blind, &k);
        if period < 3 {
            assert_eq!(answer.reason, Reason::Reversing, "{answer:?}");
        }
    }
    assert!(
        answer.speed_m_s > 0.0,
        "forwards again after four periods: {answer:?}"
    );
}

/// Backs off the wall ahead of [`wall_ahead`] twice from the same pose (the car put back
/// where it first had to, as if it had driven the same arc forwards again): the first
/// reversing answer of each, and the aim's bearing from the start, radians.
/// With `look_around`, the car first looks back and to both sides from the start, seeing
/// floor everywhere there (frames of floor only).
fn back_off_twice(config: SessionConfig, look_around: bool) -> (Answer, Answer, f64) {
    let mut s = session_with(config);
    let k = *s.camera();
    let (wall, blind, bike, start) = wall_ahead(&s);
    let at = |p: &PlanPose| pose(p.x_m, p.y_m, p.heading_rad);
    if look_around {
        look_around_from(&mut s, &start);
    }
    let first = s.step(&at(&start), &wall, &k);
    let aim = s
        .back_off
        .aim()
        .unwrap_or_else(|| panic!("the aim is kept: {first:?}"));
    let mut p = start;
    let mut answer = first.clone();
    for _ in 0..4 {
        assert_eq!(answer.reason, Reason::Reversing, "{answer:?}");
        p = bike.step(p, answer.steering_rad, answer.speed_m_s, 0.25);
        answer = s.step(&at(&p), &blind, &k);
    }
    let second = s.step(&at(&start), &wall, &k);
    assert_eq!(second.reason, Reason::Reversing, "{second:?}");
    (
        first,
        second,
        (aim[1] - start.y_m).atan2(aim[0] - start.x_m),
    )
}

#[test]
fn a_back_off_repeated_from_the_same_spot_turns_towards_the_aim() {
    // Without the rule the second back-off reverses along the first one's motion, the arc
    // the car will drive forwards again.
    let retracing = SessionConfig {
        turn_on_repeated_back_off: false,
        ..SessionConfig::default()
    };
    let (first, second, side) = back_off_twice(retracing, true);
    assert!(
        side.abs() > 0.1,
        "the plan goes round the wall: aim at {side} rad"
    );
    assert_eq!(second.steering_rad, first.steering_rad);
    assert!(
        first.steering_rad * side >= 0.0,
        "the first back-off does not turn towards the aim: {} against {side}",
        first.steering_rad
    );
    // With the rule (the default), the first is the same, the repeat reverses on the
    // opposite lock, turning the heading towards the aim's side: a three-point turn.
    let turning = SessionConfig::default();
    let (first_t, second_t, _) = back_off_twice(turning.clone(), true);
    assert_eq!(first_t.steering_rad, first.steering_rad);
    assert!(
        second_t.steering_rad * side < 0.0,
        "{} against {side}",
        second_t.steering_rad
    );
    // A car that has not seen the floor behind and beside it does not swing its back
    // through it: the repeat reverses as the first did.
    let (blind_first, blind_second, _) = back_off_twice(turning, false);
    assert_eq!(blind_second.steering_rad, blind_first.steering_rad);
}

#[test]
fn angles_between_wrap_round() {
    assert!((angle_between(3.0, -3.0) - (std::f64::consts::TAU - 6.0)).abs() < 1e-12);
    assert!((angle_between(0.5, -0.25) - 0.75).abs() < 1e-12);
    assert_eq!(angle_between(1.0, 1.0), 0.0);
}

/// A wall's foot seen 0.2 m ahead once (the car backs off from it), then four frames
/// of floor all the way up from the same pose (a wall whose foot the segmentation takes
/// for floor): the first answer; for each cell the first frame mapped occupied, what it
/// is after the floor frames and whether it was remembered; how many cells were.
fn wall_then_floor(config: SessionConfig) -> (Reason, Vec<(Cell, bool)>, u64) {
    let mut s = session_with(config);
    let k = *s.camera();
    let (_, v) = s.mount.floor_to_pixel(&k, 0.2, 0.0).unwrap();
    let wall = mask_from_row(&k, v.ceil() as usize);
    let floor = mask_from_row(&k, 0);
    let at = pose(2.0, 1.5, 0.0);
    let first = s.step(&at, &wall, &k);
    // Every remembered cell was added while answering the first frame.
    assert_eq!(first.contact_cells_added, s.contact_cells());
    let first = first.reason;
    let walled: Vec<usize> = (s.map_grid().cells().iter().enumerate())
        .filter(|(_, c)| **c == Cell::Occupied)
        .map(|(i, _)| i)
        .collect();
    for _ in 0..4 {
        s.step(&at, &floor, &k);
    }
    let after = s.map_grid();
    let cells = walled
        .iter()
        .map(|&i| (after.cells()[i], s.memory.contacts[i]))
        .collect();
    (first, cells, s.contact_cells())
}

#[test]
fn a_wall_the_car_backed_off_from_stays_mapped_when_later_frames_see_floor_there() {
    // The default remembers contacts.
    let remembered = SessionConfig::default();
    assert!(remembered.remember_contacts);
    // The wall's foot: one column of six cells at x 2.15..2.2 m, 0.15 m either side, all
    // within 4.25 cells (radius 0.1 m + one period 0.0625 m + a cell) of the car's cell.
    let (first, cells, contacts) = wall_then_floor(remembered);
    assert_eq!(first, Reason::Reversing);
    assert_eq!(cells.len(), 6, "{cells:?}");
    assert_eq!(contacts, 6);
    assert!(
        cells.iter().all(|c| *c == (Cell::Occupied, true)),
        "{cells:?}"
    );
    // Without the memory, four frames of floor clear every one of them.
    let (first, cells, contacts) = wall_then_floor(SessionConfig {
        remember_contacts: false,
        ..SessionConfig::default()
    });
    assert_eq!(first, Reason::Reversing);
    assert_eq!(contacts, 0);
    assert!(cells.iter().all(|c| *c == (Cell::Free, false)), "{cells:?}");
}

#[test]
fn without_reversing_the_car_creeps_off_the_wall_then_stops_short_of_it() {
    let (reasons, nearest) = drive_at_a_wall(SessionConfig {
        reverse_periods: 0,
        ..SessionConfig::default()
    });
    assert_eq!(reasons[0], Reason::Escaping, "{reasons:?}");
    assert_eq!(reasons.last(), Some(&Reason::Blocked), "{reasons:?}");
    assert!(nearest > 0.05, "came within {nearest} m of the wall");
}

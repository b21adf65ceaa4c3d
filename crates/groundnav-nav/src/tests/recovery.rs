//! The recovery chain: approach plans and forgetting far obstacles.

use super::*;

#[test]
fn a_closed_off_goal_is_approached_until_the_walls_before_it_clear() {
    let approach = SessionConfig::default();
    let west = pose(0.4, 0.4, std::f64::consts::PI);
    // Walls mapped (not declared) round g1; the extra obstacle cell is out of the way.
    let mut off = session_with(stopping());
    let k = *off.camera();
    let blind = mask_from_row(&k, k.height as usize);
    map_walls_around_g1(&mut off, [0.05, 2.95]);
    let a = off.step(&west, &blind, &k);
    assert_eq!((a.stop, a.reason), (true, Reason::NoPath), "{a:?}");
    // With approach plans the car drives instead, towards a goal it has not reached.
    let mut s = session_with(approach);
    map_walls_around_g1(&mut s, [0.05, 2.95]);
    let a = s.step(&west, &blind, &k);
    assert!(!a.stop, "{a:?}");
    assert_eq!(
        (a.reason, s.approach_plans()),
        (Reason::Replanned, 1),
        "{a:?}"
    );
    assert!(a.approach_plan && !a.partial_plan, "{a:?}");
    // Before the west wall and facing it, the car sees floor through it. Every frame
    // plans the whole mission first and, while the wall stands, approaches again; once
    // the floor seen has cleared the wall, the mission's plan takes over.
    let east = pose(2.4, 0.4, 0.0);
    let floor = mask_from_row(&k, 0);
    let mut approaches = vec![s.approach_plans()];
    let mut cleared = None;
    for frame in 0..12 {
        let a = s.step(&east, &floor, &k);
        assert!(!a.stop, "frame {frame}: {a:?}");
        approaches.push(s.approach_plans());
        assert_eq!(a.approach_plan, approaches[frame + 1] > approaches[frame]);
        if approaches[frame + 1] == approaches[frame] {
            cleared = Some(frame);
            break;
        }
    }
    let cleared = cleared.unwrap_or_else(|| panic!("never cleared: {approaches:?}"));
    assert!(
        cleared >= 1,
        "the wall cleared in one frame: {approaches:?}"
    );
    // The wall's cells are no longer taken for occupied (on the fourth frame of floor).
    assert_eq!(approaches, [1, 2, 3, 4, 4]);
    for y in [0.1, 0.4, 0.7] {
        assert!(s.log_odds_at(2.85, y).unwrap() < s.memory.params.decision_threshold);
    }
    let active = s.plan.active.as_ref().unwrap();
    assert!(!active.approach);
    // The mission's plan goes through where the wall was, to g1.
    assert!(active.cells.iter().any(|&c| {
        let [x, y] = s
            .memory
            .map
            .to_grid()
            .cell_centre(c % s.memory.width, c / s.memory.width);
        (3.2..3.6).contains(&x) && (0.2..0.6).contains(&y)
    }));
}

#[test]
fn mapped_walls_that_close_the_mission_off_are_forgotten_far_from_the_car() {
    let near = [1.0, 0.9];
    // Facing west out of the area, seeing no floor: the frames add nothing to the map.
    let p = pose(0.4, 0.4, std::f64::consts::PI);
    let lo = |s: &Session, at: [f64; 2]| s.log_odds_at(at[0], at[1]).unwrap();
    // Partial plans off: this is about the recovery that plans the whole mission.
    let off = SessionConfig {
        map_clear_beyond_m: None,
        partial_plans: false,
        ..stopping()
    };
    let mut s = session_with(off);
    let k = *s.camera();
    let blind = mask_from_row(&k, k.height as usize);
    map_walls_around_g1(&mut s, near);
    let a = s.step(&p, &blind, &k);
    assert_eq!(
        (a.stop, a.reason, a.map_cleared),
        (true, Reason::NoPath, false)
    );
    // Seen twice (1.7), then one frame's decay.
    let twice_then_a_frame = 1.7 * (1.0 - s.memory.params.decay_per_frame);
    assert_eq!(lo(&s, [2.85, 0.5]), twice_then_a_frame);
    // With the recovery, the walls (1.5 m and more from the car) are forgotten and the
    // mission planned; the obstacle 0.78 m away is kept.
    let on = SessionConfig {
        map_clear_beyond_m: Some(1.0),
        partial_plans: false,
        ..stopping()
    };
    let mut s = session_with(on.clone());
    map_walls_around_g1(&mut s, near);
    let a = s.step(&p, &blind, &k);
    assert!(!a.stop, "{a:?}");
    assert_eq!(
        (a.reason, a.map_cleared, s.map_clears()),
        (Reason::Replanned, true, 1)
    );
    assert_eq!(lo(&s, [2.85, 0.5]), 0.0);
    assert_eq!(lo(&s, [3.5, 0.95]), 0.0);
    assert_eq!(lo(&s, near), twice_then_a_frame);
    // Declared obstacles are not the map's: they are never forgotten.
    let mut s = session_with(on);
    wall_off_g1(&mut s, 0.0..0.0);
    let a = s.step(&p, &blind, &k);
    assert_eq!(
        (a.reason, a.map_cleared, s.map_clears()),
        (Reason::NoPath, false, 0)
    );
}

#[test]
fn far_obstacles_seen_from_near_are_kept_when_the_far_ones_are_forgotten() {
    // One frame facing +x from (1.0, 1.5) maps an obstacle `edge` metres ahead; then the
    // walls around g1 are mapped (never seen from near) and the car, 1.6 m and more
    // from both, finds no plan.
    let run = |keep_within_m: Option<f64>| {
        let mut s = session_with(SessionConfig {
            map_clear_beyond_m: Some(1.0),
            map_clear_keep_seen_within_m: keep_within_m,
            partial_plans: false,
            ..SessionConfig::default()
        });
        let k = *s.camera();
        let edge = s.mount.pixel_to_floor(&k, k.cx, 199.5).unwrap()[0];
        let a = s.step(&pose(1.0, 1.5, 0.0), &mask_from_row(&k, 200), &k);
        assert_eq!(a.reason, Reason::Replanned, "{a:?}");
        map_walls_around_g1(&mut s, [1.0, 0.9]);
        let blind = mask_from_row(&k, k.height as usize);
        let a = s.step(&pose(0.4, 0.4, std::f64::consts::PI), &blind, &k);
        assert_eq!(
            (a.reason, a.map_cleared),
            (Reason::Replanned, true),
            "{a:?}"
        );
        let seen = s.log_odds_at(1.0 + edge, 1.5).unwrap();
        (edge, seen, s.log_odds_at(2.85, 0.5).unwrap())
    };
    let (edge, forgotten, wall) = run(None);
    assert!(edge > 0.5 && edge < 1.5, "edge at {edge} m");
    assert_eq!((forgotten, wall), (0.0, 0.0));
    // Seen from `edge` metres: kept when that is within the range, forgotten when not.
    // Kept: still occupied (weighted by its range, decayed over the frames since).
    let (_, kept, wall) = run(Some(edge + 0.05));
    assert!(kept > 0.35, "{kept}");
    assert_eq!(wall, 0.0);
    assert_eq!(run(Some(edge - 0.05)), (edge, 0.0, 0.0));
}

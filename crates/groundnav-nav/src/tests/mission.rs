//! Mission progress: goals reached, done, and a goal walled off.

use super::*;

#[test]
fn reaching_g1_is_reported_and_the_car_heads_for_another_goal() {
    let mut s = session();
    let k = *s.camera();
    let open = mask_from_row(&k, 0);
    let a = s.step(&pose(0.4, 0.4, 0.0), &open, &k);
    assert!(!a.stop, "{a:?}");
    assert_eq!(a.reason, Reason::Replanned);
    assert_eq!(a.plan_version, 1);
    assert_eq!(a.goals_reached, vec!["s".to_string()]);
    assert!(a.steering_rad.is_finite() && a.steering_rad.abs() <= 30f64.to_radians() + 1e-9);
    assert_eq!(a.speed_m_s, 0.3);
    let first = a.next_goal.clone().unwrap();
    assert!(["g1", "g2", "g3"].contains(&first.as_str()), "{first}");
    // Same cell again: the plan is kept.
    let b = s.step(&pose(0.41, 0.4, 0.0), &open, &k);
    assert_eq!((b.reason, b.plan_version), (Reason::Tracking, 1));
    // The car is now in g1.
    let c = s.step(&pose(3.4, 0.4, 0.0), &open, &k);
    assert_eq!(c.goals_reached, vec!["s".to_string(), "g1".to_string()]);
    assert_eq!(c.reason, Reason::Replanned);
    assert_eq!(c.plan_version, 2);
    let next = c.next_goal.unwrap();
    assert!(["g2", "g3"].contains(&next.as_str()), "{next}");
}

#[test]
fn back_in_s_after_every_goal_the_car_stops_done() {
    let mut s = session();
    let k = *s.camera();
    let open = mask_from_row(&k, 0);
    for (x, y) in [(0.4, 0.4), (3.4, 0.4), (3.4, 2.6), (0.4, 2.6)] {
        let a = s.step(&pose(x, y, 0.0), &open, &k);
        assert!(!a.stop, "at ({x}, {y}): {a:?}");
    }
    let done = s.step(&pose(0.4, 0.4, 0.0), &open, &k);
    assert!(done.stop && done.speed_m_s == 0.0, "{done:?}");
    assert_eq!(done.reason, Reason::Done);
    assert_eq!(done.goals_reached, ["s", "g1", "g2", "g3", "s"]);
    // Staying there stays done.
    assert_eq!(
        s.step(&pose(0.41, 0.4, 0.0), &open, &k).reason,
        Reason::Done
    );
}

#[test]
fn a_walled_off_goal_answers_no_path_or_a_partial_plan_to_the_others() {
    let mut s = session_with(stopping());
    let k = *s.camera();
    // A wall from (2.8, 0) up to (2.8, 1.0) and along to (4.0, 1.0): g1 (3.2..3.6,
    // 0.2..0.6) is enclosed by it and the area's edges.
    wall_off_g1(&mut s, 0.0..0.0);
    let a = s.step(&pose(0.4, 0.4, 0.0), &mask_from_row(&k, 0), &k);
    assert!(a.stop, "{a:?}");
    assert_eq!(a.reason, Reason::NoPath);
    assert_eq!((a.plan_version, a.partial_plan), (0, false));
    // With partial plans the car drives on to the goals it can reach.
    let mut s = session_with(partial());
    wall_off_g1(&mut s, 0.0..0.0);
    let a = s.step(&pose(0.4, 0.4, 0.0), &mask_from_row(&k, 0), &k);
    assert!(!a.stop, "{a:?}");
    assert_eq!((a.reason, a.plan_version), (Reason::Replanned, 1));
    assert!(a.partial_plan && s.partial_plans() == 1, "{a:?}");
    assert!(matches!(a.next_goal.as_deref(), Some("g2" | "g3")), "{a:?}");
    // The plan is kept while it holds: the next frame from the same pose plans nothing.
    let b = s.step(&pose(0.4, 0.4, 0.0), &mask_from_row(&k, 0), &k);
    assert!(!b.stop && !b.partial_plan, "{b:?}");
    assert_eq!((b.plan_version, s.partial_plans()), (1, 1));
}

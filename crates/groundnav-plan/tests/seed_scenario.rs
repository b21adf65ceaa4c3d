//! The bar of issue 5: the seed scenario's *trajectory* visits g1, g2, g3, returns to s, and
//! never enters an obstacle or non-ground cell — for the report's turn model and for the
//! bicycle model of the real car.

use groundnav_plan::control::Vehicle;
use groundnav_plan::render::{auto_scale, render};
use groundnav_plan::report::{RunParams, ScenarioRun, run_scenario};
use groundnav_plan::search::Planner;
use groundnav_plan::world::{Scenario, ScenarioSpec};

const SEED: &str = include_str!("data/seed-map.json");

fn seed() -> Scenario {
    Scenario::from_spec(&ScenarioSpec::from_json(SEED).unwrap(), None, None).unwrap()
}

fn run(vehicle: Option<Vehicle>) -> (Scenario, ScenarioRun) {
    let s = seed();
    let opts = RunParams {
        vehicle,
        ..RunParams::default()
    };
    let r = run_scenario(&s, &opts, &mut Planner::new()).unwrap();
    (s, r)
}

/// Index of the first visit of `name` at or after `from`.
fn visit_after(visits: &[String], name: &str, from: usize) -> Option<usize> {
    visits
        .iter()
        .skip(from)
        .position(|v| v == name)
        .map(|p| p + from)
}

fn check_bar(s: &Scenario, r: &ScenarioRun, png: &str) {
    let rep = &r.report;
    println!("{}", serde_json::to_string_pretty(rep).unwrap());
    let img = render(
        &s.world,
        Some(&r.track_plan),
        Some(&r.trajectory),
        auto_scale(&s.world),
    );
    img.save(png).unwrap();
    assert!(rep.completed, "tracking did not finish: {rep:?}");
    assert_eq!(rep.collisions, 0, "samples inside impassable cells");
    assert_eq!(
        rep.collisions_between_samples, 0,
        "trajectory crosses impassable cells"
    );
    let v = &rep.regions_visited;
    assert_eq!(
        v.first().map(String::as_str),
        Some("s"),
        "starts in s: {v:?}"
    );
    let last_goal = ["g1", "g2", "g3"]
        .iter()
        .map(|g| visit_after(v, g, 0).unwrap_or_else(|| panic!("{g} never visited: {v:?}")))
        .max()
        .unwrap();
    assert!(
        visit_after(v, "s", last_goal + 1).is_some(),
        "no return to s after the goals: {v:?}"
    );
    assert!(!v.iter().any(|x| x == "obs"));
}

#[test]
fn report_turn_model_trajectory_meets_the_bar() {
    let (s, r) = run(None);
    check_bar(&s, &r, "/tmp/groundnav-plan-seed-turn.png");
    // The report's inputs: every turn is one of the 46 candidates.
    for c in &r.trajectory.controls {
        let deg = c.input_rad.to_degrees();
        assert!((-45.0 - 1e-9..=45.0 + 1e-9).contains(&deg));
        assert!(((deg + 45.0) / 2.0 - ((deg + 45.0) / 2.0).round()).abs() < 1e-6);
    }
}

#[test]
fn bicycle_trajectory_meets_the_bar() {
    let (s, r) = run(Some(Vehicle::real_car()));
    check_bar(&s, &r, "/tmp/groundnav-plan-seed-bicycle.png");
}

#[test]
fn the_seed_scaled_to_1000x1000_also_meets_the_bar() {
    let spec = ScenarioSpec::from_json(SEED).unwrap().scaled(10);
    let s = Scenario::from_spec(&spec, None, None).unwrap();
    let r = run_scenario(&s, &RunParams::default(), &mut Planner::new()).unwrap();
    check_bar(&s, &r, "/tmp/groundnav-plan-seed-x10.png");
    // The same room, regions and margin in metres, rasterised ten times finer: the plan's
    // length agrees with the 100 x 100 plan to within the discretisation (finer cells allow
    // more directions, so the path is a little shorter, never much longer).
    let (_, coarse) = run(None);
    let (fine_m, coarse_m) = (r.report.prefix_length_m, coarse.report.prefix_length_m);
    assert!(
        fine_m <= coarse_m * 1.01 && fine_m >= coarse_m * 0.9,
        "{fine_m} vs {coarse_m}"
    );
}

//! Benchmarks of the planner (`cargo bench -p groundnav-plan`):
//!
//! - `seed_scenario`: translation + search + tracking of shared/scenarios/seed-map.json
//!   (budget 5 ms);
//! - `seed_scenario_1000x1000`: the same scenario scaled by 10 (1000 x 1000 cells, budget 1 s),
//!   translation + search + tracking (the world is built once, outside the timing);
//! - `translate/*`: LTL to Büchi for the literature's formula families. Their state counts are
//!   printed as a table before the benchmarks run;
//! - `tracker_decision/*`: one tracker decision per pose for 100 poses in a stream session's
//!   5 m x 4 m world of 5 cm cells with scattered obstacles, the collision check looked up in
//!   the inflated layer (`layer`) or measured to the obstacle squares (`clearance`).

use groundnav_plan::buchi::translate;
use groundnav_plan::control::{
    Kinematics, Pose, SeededNoise, Stepper, TrackPlan, TrackProgress, TrackerParams, Vehicle,
};
use groundnav_plan::ltl::parse;
use groundnav_plan::report::{RunParams, run_scenario};
use groundnav_plan::search::Planner;
use groundnav_plan::world::{Clearance, Scenario, ScenarioSpec, World, inflate};

const SEED: &str = include_str!("../tests/data/seed-map.json");

/// (family, formula) pairs.
fn families() -> Vec<(String, String)> {
    let mut v = vec![
        ("response".to_string(), "G (p -> F q)".to_string()),
        ("persistence".to_string(), "F G p".to_string()),
        ("recurrence".to_string(), "G F p".to_string()),
        (
            "sequencing-3".to_string(),
            "F (a && F (b && F c))".to_string(),
        ),
        (
            "sequencing-4".to_string(),
            "F (a && F (b && F (c && F d)))".to_string(),
        ),
    ];
    for n in 2..=6 {
        let goals: Vec<String> = (1..=n).map(|i| format!("F g{i}")).collect();
        v.push((
            format!("avoidance-{n}"),
            format!("{} && G !obs", goals.join(" && ")),
        ));
    }
    v.push((
        "seed mission".to_string(),
        "[]<> s && <> g1 && <> g2 && <> g3 && [] !obs".to_string(),
    ));
    v
}

fn main() {
    println!("| family | formula | states | transitions |");
    println!("|---|---|---|---|");
    for (name, f) in families() {
        let b = translate(&parse(&f).unwrap().formula).unwrap();
        println!(
            "| {name} | `{f}` | {} | {} |",
            b.num_states(),
            b.num_edges()
        );
    }
    divan::main();
}

#[divan::bench]
fn seed_scenario(bencher: divan::Bencher) {
    let s = Scenario::from_spec(&ScenarioSpec::from_json(SEED).unwrap(), None, None).unwrap();
    let mut planner = Planner::new();
    let opts = RunParams::default();
    bencher.bench_local(|| run_scenario(&s, &opts, &mut planner).unwrap());
}

#[divan::bench(sample_count = 10, sample_size = 1)]
fn seed_scenario_1000x1000(bencher: divan::Bencher) {
    let spec = ScenarioSpec::from_json(SEED).unwrap().scaled(10);
    let s = Scenario::from_spec(&spec, None, None).unwrap();
    let mut planner = Planner::new();
    let opts = RunParams::default();
    bencher.bench_local(|| run_scenario(&s, &opts, &mut planner).unwrap());
}

#[divan::bench(sample_count = 10, sample_size = 1)]
fn build_world_1000x1000(bencher: divan::Bencher) {
    let spec = ScenarioSpec::from_json(SEED).unwrap().scaled(10);
    bencher.bench_local(|| Scenario::from_spec(&spec, None, None).unwrap());
}

#[divan::bench(args = ["response", "persistence", "sequencing-3", "sequencing-4", "avoidance-2", "avoidance-4", "avoidance-6", "seed mission"])]
fn translate_family(bencher: divan::Bencher, family: &str) {
    let f = families().into_iter().find(|(n, _)| n == family).unwrap().1;
    let formula = parse(&f).unwrap().formula;
    bencher.bench_local(|| translate(&formula).unwrap());
}

/// A 100 x 80 world of 5 cm cells, 2 % of its cells obstacles, with the stream session's layers
/// (radius 2 cells and half a cell for the tracker, a margin of one cell more for the planner);
/// with `exact`, its point checks measure to the obstacle squares.
fn session_world(exact: bool) -> World {
    let (w, h) = (100, 80);
    let mut noise = SeededNoise::new(11);
    let obstacles: Vec<bool> = (0..w * h).map(|_| noise.uniform() < 0.02).collect();
    let hard = inflate(&obstacles, w, h, 2.5);
    let soft = inflate(&obstacles, w, h, 3.5);
    let world = World::with_layers(w, h, 0.05, [0.0; 2], hard, soft, vec![]).unwrap();
    if exact {
        world
            .with_clearance(Clearance::new(w, h, obstacles, 2.0).unwrap())
            .unwrap()
    } else {
        world
    }
}

#[divan::bench(args = ["layer", "clearance"])]
fn tracker_decision(bencher: divan::Bencher, check: &str) {
    let world = session_world(check == "clearance");
    let kin = Kinematics {
        speed_m_s: 0.25,
        period_s: 0.25,
        vehicle: Vehicle::Bicycle {
            wheelbase_m: 0.14,
            max_steer_rad: 0.5,
            step_rad: 0.5 / 15.0, // the stream session's: 31 candidates
        },
    };
    let stepper = Stepper::new(0.05, &kin, &TrackerParams::default()).unwrap();
    let plan = TrackPlan {
        points: (5..95).map(|i| [i as f64, 40.0]).collect(),
        gates: vec![],
    };
    let poses: Vec<Pose> = (0..100)
        .map(|k| Pose {
            x_m: 0.25 + 0.04 * k as f64,
            y_m: 2.0 + 0.1 * ((k % 7) as f64 - 3.0),
            heading_rad: 0.1 * ((k % 5) as f64 - 2.0),
        })
        .collect();
    bencher.bench_local(|| {
        poses
            .iter()
            .map(|&p| {
                let mut progress = TrackProgress::default();
                stepper.decide(&world, &plan, &mut progress, p).input_rad
            })
            .sum::<f64>()
    });
}

//! `groundnav plan`: run an LTL mission on a map (translate, search, track), print a summary or
//! its JSON, and draw the map, regions, path and trajectory.

use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use groundnav_plan::control::Vehicle;
use groundnav_plan::render::{auto_scale, render};
use groundnav_plan::report::{RunParams, run_scenario};
use groundnav_plan::search::Planner;
use groundnav_plan::world::{Scenario, ScenarioSpec, StartSpec};
use std::path::PathBuf;
use std::process::ExitCode;

/// Vehicle models selectable on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum VehicleArg {
    /// The report's model: turn -45..45 degrees in 2-degree steps, then drive.
    Turn,
    /// The real car: a bicycle, 0.16 m wheelbase, 30 degrees of steering.
    Bicycle,
}

/// Arguments of `groundnav plan`.
#[derive(Debug, Args)]
pub struct PlanArgs {
    /// A scenario file (the format of shared/scenarios/seed-map.json).
    #[arg(long, conflicts_with_all = ["map", "regions"])]
    scenario: Option<PathBuf>,
    /// A map: occupancy grid JSON, or a PNG (255 free, 0 occupied, 128 unknown).
    #[arg(long, requires = "regions")]
    map: Option<PathBuf>,
    /// Regions (and optionally start, kinematics, safe_range, formula) in the scenario format,
    /// coordinates in cells of the map with rows counted from the south.
    #[arg(long, requires = "map")]
    regions: Option<PathBuf>,
    /// The mission (overrides the file's formula), e.g. "[]<> s && <> g1 && [] !obs".
    #[arg(long)]
    ltl: Option<String>,
    /// Cell size of a PNG map, metres.
    #[arg(long, default_value_t = 0.02)]
    png_resolution_m: f64,
    /// Start as "x,y,heading_rad" (cells from the south-west, radians), overriding the file's.
    #[arg(long)]
    start: Option<String>,
    /// Vehicle model (default: the file's).
    #[arg(long, value_enum)]
    vehicle: Option<VehicleArg>,
    /// How many times to track the cycle after the prefix.
    #[arg(long, default_value_t = 1)]
    cycles: usize,
    /// Position noise per period, metres (with --seed).
    #[arg(long, default_value_t = 0.0)]
    noise_m: f64,
    /// Seed of the noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
    /// Write a PNG of the map, regions, path and trajectory.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write the Büchi automaton as Graphviz DOT.
    #[arg(long)]
    dot: Option<PathBuf>,
}

fn parse_start(s: &str) -> anyhow::Result<StartSpec> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--start {s:?}: expected x,y[,heading_rad]"))?;
    match v[..] {
        [x, y] => Ok(StartSpec {
            x,
            y,
            heading_rad: 0.0,
        }),
        [x, y, heading_rad] => Ok(StartSpec { x, y, heading_rad }),
        _ => bail!("--start {s:?}: expected x,y[,heading_rad]"),
    }
}

/// Runs `groundnav plan`.
pub fn run(args: PlanArgs) -> anyhow::Result<ExitCode> {
    let (mut spec, map, base) = match (&args.scenario, &args.map, &args.regions) {
        (Some(path), _, _) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading scenario {}", path.display()))?;
            let spec = ScenarioSpec::from_json(&text)
                .with_context(|| format!("scenario {}", path.display()))?;
            (spec, None, path.parent().map(PathBuf::from))
        }
        (None, Some(map), Some(regions)) => {
            let grid = Scenario::load_map(map, args.png_resolution_m)
                .with_context(|| format!("map {}", map.display()))?;
            let text = std::fs::read_to_string(regions)
                .with_context(|| format!("reading regions {}", regions.display()))?;
            let spec = ScenarioSpec::from_json(&text)
                .with_context(|| format!("regions {}", regions.display()))?;
            (spec, Some(grid), regions.parent().map(PathBuf::from))
        }
        _ => bail!("give --scenario FILE, or --map FILE with --regions FILE"),
    };
    if let Some(f) = &args.ltl {
        spec.formula = Some(f.clone());
    }
    if let Some(s) = &args.start {
        spec.start = Some(parse_start(s)?);
    }
    let scenario = Scenario::from_spec(&spec, map.as_ref(), base.as_deref())?;
    let mut options = RunParams {
        cycles: args.cycles.max(1),
        ..RunParams::default()
    };
    options.vehicle = args.vehicle.map(|v| match v {
        VehicleArg::Turn => Vehicle::report_turn_model(),
        VehicleArg::Bicycle => Vehicle::real_car(),
    });
    options.tracker.position_noise_m = args.noise_m;
    options.tracker.seed = args.seed;
    let run = run_scenario(&scenario, &options, &mut Planner::new())?;
    if let Some(path) = &args.dot {
        std::fs::write(path, run.mission.automaton.to_dot())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(path) = &args.out {
        let img = render(
            &scenario.world,
            Some(&run.track_plan),
            Some(&run.trajectory),
            auto_scale(&scenario.world),
        );
        img.save(path)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    let r = &run.report;
    if args.json {
        println!("{}", serde_json::to_string_pretty(r)?);
    } else {
        println!("mission     {}", r.formula);
        println!(
            "automaton   {} states, {} transitions",
            r.automaton_states, r.automaton_edges
        );
        println!(
            "plan        prefix {:.2} m ({} cells), cycle {:.2} m ({} cells), {} nodes expanded",
            r.prefix_length_m, r.prefix_cells, r.cycle_length_m, r.cycle_cells, r.expansions
        );
        println!(
            "trajectory  {} periods, {:.2} m, {}",
            r.periods,
            r.trajectory_length_m,
            if r.completed {
                "completed"
            } else {
                "NOT completed"
            }
        );
        println!("visited     {}", r.regions_visited.join(" -> "));
        println!(
            "collisions  {} samples ({} between samples)",
            r.collisions, r.collisions_between_samples
        );
        println!(
            "time        translate {:.2} ms, search {:.2} ms, track {:.2} ms, total {:.2} ms",
            r.timings.translate_ms, r.timings.search_ms, r.timings.track_ms, r.timings.total_ms
        );
    }
    Ok(if r.completed && r.collisions == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

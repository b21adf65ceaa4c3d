//! Plans the mission `[]<>s && <>g1 && <>g2 && <>g3 && []!obs` on a small grid and prints
//! the path.
//!
//! Run with: cargo run -p groundnav-plan --example plan_mission
//!
//! The grid is 12 x 8 cells of 0.1 m with a wall in the middle; `s` is the south-west corner,
//! the goals are in the other corners and `obs` is a patch the car must never enter.

use groundnav_plan::mission::Mission;
use groundnav_plan::search::Planner;
use groundnav_plan::world::{Region, RegionShape, World};

/// The report's rectangle region: `x`, `y` its south-west cell, columns `x..=x + width` and
/// rows `y..=y + height` counted from the south (so a width of 1 covers 2 columns).
fn rect(name: &str, x: f64, y: f64, width: f64, height: f64) -> Region {
    Region {
        name: name.into(),
        shape: RegionShape::Rect {
            x,
            y,
            width,
            height,
        },
        impassable: false,
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (width, height) = (12, 8);
    // A wall in column 5, rows 1 to 6 (row 0 is north).
    let wall: Vec<bool> = (0..width * height)
        .map(|i| i % width == 5 && (1..7).contains(&(i / width)))
        .collect();
    let regions = vec![
        rect("s", 0.0, 0.0, 1.0, 1.0),
        rect("g1", 0.0, 6.0, 1.0, 1.0),
        rect("g2", 10.0, 6.0, 1.0, 1.0),
        rect("g3", 10.0, 0.0, 1.0, 1.0),
        rect("obs", 7.0, 2.0, 1.0, 3.0),
    ];
    let world = World::new(width, height, 0.1, [0.0, 0.0], wall.clone(), regions, 0.0)?;

    let mission = Mission::parse("[]<>s && <>g1 && <>g2 && <>g3 && []!obs")?;
    let start = (0, height - 1); // (column, row): the south-west corner, inside `s`
    let plan = mission.plan(&mut Planner::new(), &world, start)?;

    let cells = |steps: &[groundnav_plan::search::PlanStep]| {
        let cells: Vec<String> = steps
            .iter()
            .map(|s| format!("({},{})", s.col, s.row))
            .collect();
        cells.join(" ")
    };
    println!(
        "prefix ({:.2} cells): {}",
        plan.prefix_cost_cells,
        cells(&plan.prefix)
    );
    println!(
        "cycle  ({:.2} cells): {}",
        plan.cycle_cost_cells,
        cells(&plan.cycle)
    );

    // The grid, row 0 at the top: '#' wall, 'o' in `obs`, '*' on the path.
    let obs = 1u64 << world.region_index("obs").ok_or("no obs region")?;
    let on_path = |c: usize, r: usize| plan.unrolled(1).iter().any(|s| (s.col, s.row) == (c, r));
    for row in 0..height {
        let line: String = (0..width)
            .map(|col| match world.index(col, row) {
                i if wall[i] => '#',
                _ if on_path(col, row) => '*',
                i if world.region_masks()[i] & obs != 0 => 'o',
                _ => '.',
            })
            .collect();
        println!("{line}");
    }
    Ok(())
}

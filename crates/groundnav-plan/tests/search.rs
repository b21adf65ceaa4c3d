//! Product search: known optimal costs from brute-force Dijkstra on small grids, plans whose
//! words satisfy the formula, and the errors that name the region or the part of the formula.

use groundnav_plan::ltl::eval::holds_on_lasso;
use groundnav_plan::mission::{Mission, MissionError};
use groundnav_plan::search::{Plan, Planner, SearchError, obligations_left};
use groundnav_plan::world::{Region, RegionShape, World};
use proptest::prelude::*;
use std::collections::BinaryHeap;

/// Dijkstra over free cells (8-connected, no corner cutting) from `sources` with initial costs.
fn dijkstra(w: usize, h: usize, blocked: &[bool], sources: &[(usize, f64)]) -> Vec<f64> {
    #[derive(PartialEq)]
    struct It(f64, usize);
    impl Eq for It {}
    impl PartialOrd for It {
        fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
            Some(self.cmp(o))
        }
    }
    impl Ord for It {
        fn cmp(&self, o: &Self) -> std::cmp::Ordering {
            o.0.total_cmp(&self.0)
        }
    }
    let mut d = vec![f64::INFINITY; w * h];
    let mut heap = BinaryHeap::new();
    for &(s, c) in sources {
        if c < d[s] {
            d[s] = c;
            heap.push(It(c, s));
        }
    }
    while let Some(It(g, v)) = heap.pop() {
        if g > d[v] {
            continue;
        }
        let (c, r) = ((v % w) as isize, (v / w) as isize);
        for dr in -1..=1isize {
            for dc in -1..=1isize {
                let (nc, nr) = (c + dc, r + dr);
                if (dc, dr) == (0, 0) || nc < 0 || nr < 0 || nc >= w as isize || nr >= h as isize {
                    continue;
                }
                let u = nr as usize * w + nc as usize;
                if blocked[u] {
                    continue;
                }
                if dc != 0
                    && dr != 0
                    && (blocked[r as usize * w + nc as usize]
                        || blocked[nr as usize * w + c as usize])
                {
                    continue;
                }
                let ng = g + if dc != 0 && dr != 0 {
                    std::f64::consts::SQRT_2
                } else {
                    1.0
                };
                if ng < d[u] {
                    d[u] = ng;
                    heap.push(It(ng, u));
                }
            }
        }
    }
    d
}

/// Whether some move leaves cell `c`.
fn movable(world: &World, c: usize) -> bool {
    let (w, h) = (world.width(), world.height());
    if world.blocked()[c] {
        return false;
    }
    let d = dijkstra(w, h, world.blocked(), &[(c, 0.0)]);
    d.iter().enumerate().any(|(i, v)| i != c && v.is_finite())
}

fn cell_region(name: &str, cells: Vec<[usize; 2]>) -> Region {
    Region {
        name: name.into(),
        shape: RegionShape::Cells(cells),
        impassable: false,
    }
}

/// A random world: obstacles, regions a and b (a few cells each), start cell free.
fn world_strategy() -> impl Strategy<Value = (World, (usize, usize))> {
    (6usize..14, 6usize..14).prop_flat_map(|(w, h)| {
        (
            Just((w, h)),
            prop::collection::vec(prop::bool::weighted(0.25), w * h),
            prop::collection::vec((0..w, 0..h), 1..4),
            prop::collection::vec((0..w, 0..h), 1..4),
            (0..w, 0..h),
        )
            .prop_map(|((w, h), mut blocked, a, b, (sc, sr))| {
                blocked[sr * w + sc] = false;
                let to_ij =
                    |v: &Vec<(usize, usize)>| v.iter().map(|&(c, r)| [c, h - 1 - r]).collect();
                let regions = vec![cell_region("a", to_ij(&a)), cell_region("b", to_ij(&b))];
                (
                    World::new(w, h, 0.1, [0.0, 0.0], blocked, regions, 0.0).unwrap(),
                    (sc, sr),
                )
            })
    })
}

fn letters(world: &World, steps: &[groundnav_plan::search::PlanStep]) -> Vec<u64> {
    steps
        .iter()
        .map(|s| world.region_masks()[world.index(s.col, s.row)])
        .collect()
}

fn region_cells(world: &World, k: usize) -> Vec<usize> {
    (0..world.width() * world.height())
        .filter(|&i| world.region_masks()[i] >> k & 1 == 1)
        .collect()
}

fn check_moves(world: &World, plan: &Plan) {
    let all = plan.unrolled(1);
    for s in &all {
        assert!(!world.blocked()[world.index(s.col, s.row)]);
    }
    for p in all.windows(2) {
        let (dc, dr) = (
            p[1].col as isize - p[0].col as isize,
            p[1].row as isize - p[0].row as isize,
        );
        assert!(
            dc.abs() <= 1 && dr.abs() <= 1 && (dc, dr) != (0, 0),
            "not a grid move: {p:?}"
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn reach_a_costs_the_dijkstra_distance((world, start) in world_strategy()) {
        let mission = Mission::parse("F a").unwrap();
        let (w, h) = (world.width(), world.height());
        let d = dijkstra(w, h, world.blocked(), &[(world.index(start.0, start.1), 0.0)]);
        let reachable_a = region_cells(&world, 0).iter().any(|&c| d[c].is_finite());
        // The lasso's cycle needs one move out of the accepting cell (and back).
        let best = region_cells(&world, 0).iter().filter(|&&c| movable(&world, c)).map(|&c| d[c]).fold(f64::INFINITY, f64::min);
        match mission.plan(&mut Planner::new(), &world, start) {
            Ok(plan) => {
                prop_assert!((plan.prefix_cost_cells - best).abs() < 1e-3,
                    "prefix {} vs Dijkstra {}", plan.prefix_cost_cells, best);
                check_moves(&world, &plan);
            }
            Err(e) => {
                prop_assert!(!best.is_finite(), "{e} but Dijkstra found {best}");
                if reachable_a {
                    prop_assert_eq!(e, MissionError::Infeasible { part: "`F a`".into() });
                } else {
                    prop_assert_eq!(e, MissionError::UnreachableRegion { name: "a".into() });
                }
            }
        }
    }

    #[test]
    fn a_then_b_costs_the_two_leg_optimum((world, start) in world_strategy()) {
        let mission = Mission::parse("F (a && F b)").unwrap();
        let (w, h) = (world.width(), world.height());
        let d0 = dijkstra(w, h, world.blocked(), &[(world.index(start.0, start.1), 0.0)]);
        // Second leg seeded with the first leg's cost at every a cell.
        let seeds: Vec<(usize, f64)> = region_cells(&world, 0).iter().filter(|&&c| d0[c].is_finite()).map(|&c| (c, d0[c])).collect();
        let d1 = dijkstra(w, h, world.blocked(), &seeds);
        let best = region_cells(&world, 1).iter().filter(|&&c| movable(&world, c)).map(|&c| d1[c]).fold(f64::INFINITY, f64::min);
        match mission.plan(&mut Planner::new(), &world, start) {
            Ok(plan) => {
                prop_assert!((plan.prefix_cost_cells - best).abs() < 1e-3,
                    "prefix {} vs brute force {}", plan.prefix_cost_cells, best);
                check_moves(&world, &plan);
            }
            Err(e) => prop_assert!(!best.is_finite(), "{e} but brute force found {best}"),
        }
    }

    #[test]
    fn a_partial_plan_goes_to_the_nearest_goal_when_the_mission_is_infeasible(
        (world, start) in world_strategy()) {
        let mission = Mission::parse("F a && F b").unwrap();
        let (w, h) = (world.width(), world.height());
        let start_cell = world.index(start.0, start.1);
        let in_region = |k: usize, c: usize| world.region_masks()[c] >> k & 1 == 1;
        prop_assume!(!(in_region(0, start_cell) && in_region(1, start_cell)));
        let mut planner = Planner::new();
        prop_assume!(planner.plan(&world, &mission.automaton, start) == Err(SearchError::NoLasso));
        // Brute force: the nearest cell of a goal the start does not already see.
        let d = dijkstra(w, h, world.blocked(), &[(start_cell, 0.0)]);
        let goals: Vec<usize> = (0..2).filter(|&k| !in_region(k, start_cell)).collect();
        let best = (0..w * h)
            .filter(|&c| goals.iter().any(|&k| in_region(k, c)))
            .map(|c| d[c])
            .fold(f64::INFINITY, f64::min);
        match planner.plan_progress(&world, &mission.automaton, start, None) {
            Ok(plan) => {
                prop_assert!((plan.prefix_cost_cells - best).abs() < 1e-3,
                    "partial plan {} vs Dijkstra {}", plan.prefix_cost_cells, best);
                prop_assert!(plan.cycle.is_empty());
                check_moves(&world, &plan);
                let end = plan.prefix.last().unwrap();
                let end_cell = world.index(end.col, end.row);
                prop_assert!(goals.iter().any(|&k| in_region(k, end_cell)));
                prop_assert_eq!(plan.prefix[0].col, start.0);
                prop_assert_eq!(plan.prefix[0].row, start.1);
            }
            Err(e) => {
                let blocked: Vec<usize> = (0..w * h).filter(|&c| world.blocked()[c]).collect();
                let a: Vec<usize> = (0..w * h).filter(|&c| in_region(0, c)).collect();
                let b: Vec<usize> = (0..w * h).filter(|&c| in_region(1, c)).collect();
                prop_assert!(!best.is_finite(), "{e} but Dijkstra found {best}: w {w} start {start_cell} blocked {blocked:?} a {a:?} b {b:?}");
                prop_assert_eq!(e, SearchError::NoLasso);
            }
        }
    }

    #[test]
    fn an_approach_plan_ends_at_the_reachable_cell_nearest_the_target(
        (world, start) in world_strategy(), gain in prop::sample::select(vec![0.0f64, 1.5, 3.0])) {
        // Target: region b's cells. "F a" never forbids a move, so every free cell reachable
        // on the grid is reachable in the product.
        let mission = Mission::parse("F a").unwrap();
        let (w, h) = (world.width(), world.height());
        let start_cell = world.index(start.0, start.1);
        let target: Vec<bool> = (0..w * h).map(|c| world.region_masks()[c] >> 1 & 1 == 1).collect();
        // Brute force: octile distances (obstacles ignored) to the nearest target cell,
        // rounded; the least over reachable cells, then the cheapest path among those.
        let octile = |c: usize| {
            (0..w * h).filter(|&t| target[t]).map(|t| {
                let dc = (c % w).abs_diff(t % w) as f64;
                let dr = (c / w).abs_diff(t / w) as f64;
                dc.max(dr) + (2f64.sqrt() - 1.0) * dc.min(dr)
            }).fold(f64::INFINITY, f64::min).round()
        };
        let d = dijkstra(w, h, world.blocked(), &[(start_cell, 0.0)]);
        let least = (0..w * h).filter(|&c| d[c].is_finite()).map(octile).fold(f64::INFINITY, f64::min);
        let cheapest = (0..w * h)
            .filter(|&c| d[c].is_finite() && octile(c) == least)
            .map(|c| d[c])
            .fold(f64::INFINITY, f64::min);
        // A reachable target cell is worth any gain; the start's own cell never is.
        let gained = octile(start_cell) - least >= gain.max(1.0)
            || (least == 0.0 && octile(start_cell) >= 1.0);
        let mut planner = Planner::new();
        match planner.plan_approach(&world, &mission.automaton, start, None, &target, gain) {
            Ok(plan) => {
                prop_assert!(gained, "planned though the gain is {} < {gain}", octile(start_cell) - least);
                let end = plan.prefix.last().unwrap();
                let end_cell = world.index(end.col, end.row);
                prop_assert_eq!(octile(end_cell), least);
                prop_assert!((plan.prefix_cost_cells - cheapest).abs() < 1e-3,
                    "approach {} vs Dijkstra {}", plan.prefix_cost_cells, cheapest);
                prop_assert!(plan.cycle.is_empty());
                prop_assert_eq!((plan.prefix[0].col, plan.prefix[0].row), start);
                check_moves(&world, &plan);
            }
            Err(e) => {
                prop_assert!(!gained, "{e} but brute force gains {}", octile(start_cell) - least);
                prop_assert_eq!(e, SearchError::NoLasso);
            }
        }
    }

    #[test]
    fn planned_words_satisfy_the_formula((world, start) in world_strategy(),
        f in prop::sample::select(vec!["G F a && G F b", "F a && G !b", "!a U b", "G (a -> F b) && F a", "F G !a && F b"])) {
        let mission = Mission::parse(f).unwrap();
        if let Ok(plan) = mission.plan(&mut Planner::new(), &world, start) {
            check_moves(&world, &plan);
            let names = vec!["a".to_string(), "b".to_string()];
            let (p, c) = (letters(&world, &plan.prefix), letters(&world, &plan.cycle));
            prop_assert!(holds_on_lasso(&mission.formula, &names, &p, &c).unwrap(), "{f}: {plan:?}");
            let last = plan.prefix.last().unwrap();
            prop_assert_eq!(plan.cycle.last().unwrap(), last);
        }
    }
}

fn open_world() -> World {
    // 10 x 5, a wall at column 5 with no gap; region a west of it, b east of it.
    let mut blocked = vec![false; 50];
    for r in 0..5 {
        blocked[r * 10 + 5] = true;
    }
    let regions = vec![
        cell_region("a", vec![[1, 1]]),
        cell_region("b", vec![[8, 2]]),
        Region {
            name: "hole".into(),
            shape: RegionShape::Cells(vec![[2, 4]]),
            impassable: true,
        },
    ];
    World::new(10, 5, 0.1, [0.0, 0.0], blocked, regions, 0.0).unwrap()
}

#[test]
fn straight_line_costs_are_exact() {
    let regions = vec![cell_region("goal", vec![[7, 0]])];
    let world = World::new(10, 4, 0.1, [0.0, 0.0], vec![false; 40], regions, 0.0).unwrap();
    // From (col 0, row 0) = (i 0, j 3) to (i 7, j 0): 3 diagonal + 4 straight steps.
    let plan = Mission::parse("F goal")
        .unwrap()
        .plan(&mut Planner::new(), &world, (0, 0))
        .unwrap();
    assert!((plan.prefix_cost_cells - (4.0 + 3.0 * 2f64.sqrt())).abs() < 1e-4);
    assert_eq!(plan.prefix.len(), 8);
    // Cheapest cycle through the goal cell: one step out and back.
    assert!((plan.cycle_cost_cells - 2.0).abs() < 1e-6);
}

#[test]
fn an_unreachable_region_is_named() {
    let world = open_world();
    let e = Mission::parse("F a && F b")
        .unwrap()
        .plan(&mut Planner::new(), &world, (0, 0))
        .unwrap_err();
    assert_eq!(e, MissionError::UnreachableRegion { name: "b".into() });
    assert!(e.to_string().contains("`b`"));
    // An impassable region needed by the mission is unreachable too.
    let e = Mission::parse("F hole")
        .unwrap()
        .plan(&mut Planner::new(), &world, (0, 0))
        .unwrap_err();
    assert_eq!(
        e,
        MissionError::UnreachableRegion {
            name: "hole".into()
        }
    );
    // Avoiding it is fine.
    assert!(
        Mission::parse("F a && G !hole")
            .unwrap()
            .plan(&mut Planner::new(), &world, (0, 0))
            .is_ok()
    );
}

#[test]
fn an_unknown_region_is_named_with_its_column() {
    let world = open_world();
    let e = Mission::parse("F a && F kitchen")
        .unwrap()
        .plan(&mut Planner::new(), &world, (0, 0))
        .unwrap_err();
    assert_eq!(
        e,
        MissionError::UnknownRegion {
            name: "kitchen".into(),
            column: 10
        }
    );
}

#[test]
fn unsatisfiable_missions_name_the_conflicting_conjuncts() {
    let e = Mission::parse("G F s && F a && G !a").unwrap_err();
    assert_eq!(
        e,
        MissionError::Unsatisfiable {
            part: "`F a` and `G !a` together".into()
        }
    );
    let e = Mission::parse("F b && X false").unwrap_err();
    assert_eq!(
        e,
        MissionError::Unsatisfiable {
            part: "`X false`".into()
        }
    );
}

#[test]
fn infeasible_on_the_map_names_the_part() {
    // a is reachable, but "always in a" cannot hold since the start is outside a.
    let world = open_world();
    let e =
        Mission::parse("F a && G F a && G a")
            .unwrap()
            .plan(&mut Planner::new(), &world, (0, 0));
    match e {
        Err(MissionError::Search(s)) => {
            assert!(s.to_string().contains("violated at the start"), "{s}")
        }
        other => panic!("{other:?}"),
    }
    // Visiting a and staying out of it forever after, and a is one cell: feasible (leave it).
    assert!(
        Mission::parse("F a && F G !a")
            .unwrap()
            .plan(&mut Planner::new(), &world, (0, 0))
            .is_ok()
    );
    // Infinitely often in a and never next to it... "G (a -> X a)" forces staying in the single
    // cell a forever, which no move can do (there are no self-loops on the grid).
    let e = Mission::parse("F a && G (a -> X a)")
        .unwrap()
        .plan(&mut Planner::new(), &world, (0, 0))
        .unwrap_err();
    assert_eq!(
        e,
        MissionError::Infeasible {
            part: "`F a` and `G (a -> X a)` together".into()
        }
    );
}

#[test]
fn a_partial_plan_visits_the_side_of_the_wall_it_can_reach() {
    // a is west of the wall, b east of it: "F a && F b" has no lasso from (0, 0), but a is
    // four cells away: (0, 0) to (1, 3) is one diagonal step and two straight ones.
    let world = open_world();
    let mission = Mission::parse("F a && F b").unwrap();
    let mut planner = Planner::new();
    assert_eq!(
        planner.plan(&world, &mission.automaton, (0, 0)),
        Err(SearchError::NoLasso)
    );
    let plan = planner
        .plan_progress(&world, &mission.automaton, (0, 0), None)
        .unwrap();
    let end = plan.prefix.last().unwrap();
    assert_eq!((end.col, end.row), (1, 3));
    assert!((plan.prefix_cost_cells - (2.0 + 2f64.sqrt())).abs() < 1e-5);
    assert!(plan.cycle.is_empty());
    assert_ne!(end.state, plan.prefix[0].state);
    // From a, with a seen, nothing more can be reached: no partial plan either.
    let states = [end.state];
    assert_eq!(
        planner.plan_progress(&world, &mission.automaton, (1, 3), Some(&states)),
        Err(SearchError::NoLasso)
    );
    // Only b is asked for and it is walled off: nothing to make progress on.
    let only_b = Mission::parse("F b").unwrap();
    assert_eq!(
        planner.plan_progress(&world, &only_b.automaton, (0, 0), None),
        Err(SearchError::NoLasso)
    );
    // A start in the wall is refused as `plan` refuses it.
    assert!(matches!(
        planner.plan_progress(&world, &mission.automaton, (5, 0), None),
        Err(SearchError::StartBlocked { .. })
    ));
}

#[test]
fn an_approach_plan_goes_to_the_wall_before_a_closed_off_goal() {
    // b (column 8, row 2) is behind the wall at column 5: the nearest reachable cells are in
    // column 4, where (4, 2) is 4 cells from b and (4, 1), (4, 3) 4.41, also 4 when rounded;
    // from (0, 2) the cheapest of them is (4, 2), four straight steps.
    let world = open_world();
    let mission = Mission::parse("F a && F b").unwrap();
    let b = world.index(8, 2);
    let target: Vec<bool> = (0..50).map(|c| c == b).collect();
    let mut planner = Planner::new();
    let plan = planner
        .plan_approach(&world, &mission.automaton, (0, 2), None, &target, 3.0)
        .unwrap();
    let end = plan.prefix.last().unwrap();
    assert_eq!((end.col, end.row), (4, 2));
    assert!((plan.prefix_cost_cells - 4.0).abs() < 1e-5);
    assert!(plan.cycle.is_empty());
    // From column 4 there is nothing nearer: no plan, whatever the gain asked.
    assert_eq!(
        planner.plan_approach(&world, &mission.automaton, (4, 2), None, &target, 0.0),
        Err(SearchError::NoLasso)
    );
    // From (0, 2), b is 8 cells away: a gain of 4 is reached exactly, 4.5 is not.
    assert!(
        planner
            .plan_approach(&world, &mission.automaton, (0, 2), None, &target, 4.0)
            .is_ok()
    );
    assert_eq!(
        planner.plan_approach(&world, &mission.automaton, (0, 2), None, &target, 4.5),
        Err(SearchError::NoLasso)
    );
    // A target cell one step away is entered whatever the gain asked (room 4 of 2026-12-24
    // stopped `no_path` one cell from g1, which it could enter, for want of a 0.1 m gain).
    let near = world.index(3, 2);
    let next_to: Vec<bool> = (0..50).map(|c| c == near).collect();
    let plan = planner
        .plan_approach(&world, &mission.automaton, (2, 2), None, &next_to, 3.0)
        .unwrap();
    let end = plan.prefix.last().unwrap();
    assert_eq!((end.col, end.row), (3, 2));
    assert!((plan.prefix_cost_cells - 1.0).abs() < 1e-5);
    // Standing in it, there is nothing to approach.
    assert_eq!(
        planner.plan_approach(&world, &mission.automaton, (3, 2), None, &next_to, 0.0),
        Err(SearchError::NoLasso)
    );
    // Two cells short of a target cell it cannot enter (behind the wall), a gain of 3 is not
    // met: the exception is for target cells the car can reach.
    let walled = world.index(5, 2);
    let behind: Vec<bool> = (0..50).map(|c| c == walled).collect();
    assert_eq!(
        planner.plan_approach(&world, &mission.automaton, (3, 2), None, &behind, 3.0),
        Err(SearchError::NoLasso)
    );
    // No target cell at all, or a target list of the wrong length, gives no plan.
    assert_eq!(
        planner.plan_approach(&world, &mission.automaton, (0, 2), None, &[false; 50], 0.0),
        Err(SearchError::NoLasso)
    );
    assert_eq!(
        planner.plan_approach(&world, &mission.automaton, (0, 2), None, &[], 0.0),
        Err(SearchError::NoLasso)
    );
}

#[test]
fn obligations_left_count_the_goals_still_to_visit() {
    // Follow the automaton's runs on a word and take the fewest obligations over its states.
    let after = |mission: &Mission, word: &[u64]| {
        let a = &mission.automaton;
        let mut states = vec![a.initial];
        for &letter in word {
            let mut next: Vec<usize> = states
                .iter()
                .flat_map(|&q| a.states[q].edges.iter())
                .filter(|e| e.guard.satisfied_by(letter))
                .map(|e| e.to)
                .collect();
            next.sort_unstable();
            next.dedup();
            states = next;
        }
        let left = obligations_left(a);
        states.iter().map(|&q| left[q]).min().unwrap_or(u32::MAX)
    };
    let two = Mission::parse("F a && F b").unwrap();
    let (a, b) = (1u64, 2u64);
    assert_eq!(after(&two, &[]), 2);
    assert_eq!(after(&two, &[0]), 2);
    assert_eq!(after(&two, &[0, a, 0]), 1);
    assert_eq!(after(&two, &[b, 0, a]), 0);
    // The report's mission, in s at the start: three goals, then back in s.
    let report = Mission::parse("[]<>s && <>g1 && <>g2 && <>g3 && []!obs").unwrap();
    let bit = |name: &str| {
        let i = report
            .automaton
            .propositions
            .iter()
            .position(|p| p == name)
            .unwrap();
        1u64 << i
    };
    let (s, g1, g2, g3) = (bit("s"), bit("g1"), bit("g2"), bit("g3"));
    let at_start = after(&report, &[s]);
    let one_goal = after(&report, &[s, 0, g2]);
    let all_goals = after(&report, &[s, 0, g2, 0, g1, 0, g3]);
    let back = after(&report, &[s, 0, g2, 0, g1, 0, g3, 0, s]);
    assert!(at_start > one_goal, "{at_start} {one_goal}");
    assert!(one_goal > all_goals, "{one_goal} {all_goals}");
    assert!(all_goals > back, "{all_goals} {back}");
    assert_eq!(back, 0);
}

/// A 200 x 200 open grid with goals in three corners (the start in the fourth), the last one
/// walled in: the search
/// for `F g1 && F g2 && F g3` expands every reachable node (far more than the deadline's poll
/// interval of 1024) before it finds that no plan exists.
fn corners_world() -> World {
    let n = 200;
    let mut blocked = vec![false; n * n];
    for (c, r) in [(0, n - 3), (1, n - 3), (2, n - 3), (2, n - 2), (2, n - 1)] {
        blocked[r * n + c] = true;
    }
    // Cells as (i, j), j counted from the south: g3 is (col 1, row n - 2), inside the walls.
    let regions = vec![
        cell_region("g1", vec![[n - 2, n - 2]]),
        cell_region("g2", vec![[n - 2, 1]]),
        cell_region("g3", vec![[1, 1]]),
    ];
    World::new(n, n, 0.05, [0.0, 0.0], blocked, regions, 0.0).unwrap()
}

/// A deadline that has passed stops the search with `DeadlinePassed` after at most one poll
/// interval of expansions, where the same search without one finds its plan; the planner
/// searches again normally once the deadline is lifted.
#[test]
fn a_passed_deadline_stops_the_search_within_one_poll_interval() {
    let world = corners_world();
    let mission = Mission::parse("F g1 && F g2 && F g3").unwrap();
    let mut planner = Planner::new();
    assert_eq!(
        planner.plan(&world, &mission.automaton, (1, 1)),
        Err(SearchError::NoLasso)
    );
    let full = planner
        .plan_progress(&world, &mission.automaton, (1, 1), None)
        .unwrap();
    assert!(
        full.expansions > 10 * 1024,
        "{} expansions",
        full.expansions
    );

    planner.set_deadline(groundnav_core::Deadline::at(std::time::Instant::now()));
    match planner.plan(&world, &mission.automaton, (1, 1)) {
        Err(SearchError::DeadlinePassed { expansions }) => {
            assert!(expansions < 1024, "{expansions} expansions")
        }
        other => panic!("expected DeadlinePassed, got {other:?}"),
    }
    // Dijkstra to the nearest progress stops too.
    let partial = planner.plan_progress(&world, &mission.automaton, (1, 1), None);
    assert!(
        matches!(partial, Err(SearchError::DeadlinePassed { .. })),
        "{partial:?}"
    );

    planner.set_deadline(groundnav_core::Deadline::NEVER);
    let again = planner
        .plan_progress(&world, &mission.automaton, (1, 1), None)
        .unwrap();
    assert_eq!(again.expansions, full.expansions);
    assert_eq!(again.prefix, full.prefix);
}

/// After a large search, a search of fewer than half the nodes shrinks the buffers to its
/// own size, and the plans are the same as a fresh planner's.
#[test]
fn buffers_shrink_after_a_search_of_a_much_smaller_product() {
    let mission = Mission::parse("F g1 && F g2 && F g3").unwrap();
    let mut planner = Planner::new();
    planner
        .plan_progress(&corners_world(), &mission.automaton, (1, 1), None)
        .unwrap();
    let large = planner.buffer_bytes();
    let small_world = {
        let regions = vec![
            cell_region("g1", vec![[8, 8]]),
            cell_region("g2", vec![[8, 1]]),
            cell_region("g3", vec![[1, 8]]),
        ];
        World::new(10, 10, 0.05, [0.0, 0.0], vec![false; 100], regions, 0.0).unwrap()
    };
    let plan = planner
        .plan(&small_world, &mission.automaton, (1, 1))
        .unwrap();
    let small = planner.buffer_bytes();
    assert!(small * 50 < large, "{large} bytes, then {small}");
    let fresh = Planner::new()
        .plan(&small_world, &mission.automaton, (1, 1))
        .unwrap();
    assert_eq!(plan.prefix, fresh.prefix);
    assert_eq!(plan.cycle, fresh.cycle);
}

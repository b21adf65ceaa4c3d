use super::*;
use crate::reference::{CutProblem, dinic};
use crate::topology::GridTopology;

/// Known answer: Dinic. Forcing the switch from BK to push-relabel after the first few
/// augmentations (as `Algorithm::Auto` does on long paths) gives the same flow and
/// partition, on grids with strong smoothing.
#[test]
fn switching_to_push_relabel_midway_equals_dinic() {
    let mut seed = 12345u64;
    let mut next = |m: u64| {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 33) % m
    };
    for &(w, h, e) in &[(30u32, 20u32, 200u64), (41, 29, 50), (25, 25, 1000)] {
        let n = (w * h) as usize;
        let mut p = CutProblem::new(n);
        let mut g: Engine<GridTopology, i32> = Engine::new(GridTopology::new(w, h));
        for i in 0..n {
            let (s, t) = (next(12) as i64, next(10) as i64);
            p.terminals[i] = (s, t);
            g.set_terminal_caps(i as u32, s as i32, t as i32).unwrap();
        }
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                if x + 1 < w {
                    let c = next(e) as i64;
                    p.edges.push((i as usize, i as usize + 1, c, c));
                    g.set_arc_caps(4 * i, c as i32, c as i32).unwrap();
                }
                if y + 1 < h {
                    let c = next(e) as i64;
                    p.edges.push((i as usize, (i + w) as usize, c, c));
                    g.set_arc_caps(4 * i + 1, c as i32, c as i32).unwrap();
                }
            }
        }
        let (flow, segments) = dinic(&p).unwrap();
        for min_path_arcs in [0, 10, 100] {
            let mut solver = g.clone();
            assert_eq!(solver.maxflow_switching(min_path_arcs, 0), flow);
            let got: Vec<Segment> = (0..n as u32).map(|i| solver.segment(i)).collect();
            assert_eq!(
                got, segments,
                "{w}x{h} switch after {min_path_arcs} path arcs"
            );
        }
    }
}

//! The A* heuristic of the product search: for each automaton state `q` and cell `c`, a lower
//! bound `h_q(c)` on the cost (cells) of reaching an accepting product state from `(c, q)`.
//!
//! `h_q = 0` for accepting `q`. Otherwise the run must leave `q` by some transition
//! `q -> q' != q`, entering a free cell `c'` whose letter enables it, and then go on from
//! `(c', q')`, so `h_q(c) = min over such (c', q') of octile(c, c') + h_q'(c')`, where the octile
//! distance (1 per straight step, √2 per diagonal step) is the exact cost on the 8-connected grid
//! without obstacles and so never more than the true cost. The equations are solved by repeated
//! seeded distance transforms until nothing changes (a Bellman–Ford iteration over the
//! automaton; all costs are non-negative). The resulting heuristic is consistent: along any
//! product move of cost `d` it decreases by at most `d`, so A* with a closed set is optimal.

use std::f32::consts::SQRT_2;

/// Two-pass octile distance transform in place: `d[c] = min over c' of d_in[c'] + octile(c, c')`
/// (exact: an octile-shortest path uses two adjacent directions, one of each pass's half-plane,
/// and can be ordered so that the forward pass handles the first leg and the backward pass the
/// second).
pub fn octile_transform(d: &mut [f32], width: usize, height: usize) {
    let w = width;
    if w == 0 || height == 0 {
        return;
    }
    // Forward: from the row above (vectorisable), then from the left (a serial chain).
    for r in 0..height {
        let (before, rest) = d.split_at_mut(r * w);
        let cur = &mut rest[..w];
        if r > 0 {
            let prev = &before[(r - 1) * w..];
            from_row(cur, prev);
        }
        for c in 1..w {
            cur[c] = cur[c].min(cur[c - 1] + 1.0);
        }
    }
    // Backward: from the row below, then from the right.
    for r in (0..height).rev() {
        let (upto, after) = d.split_at_mut((r + 1) * w);
        let cur = &mut upto[r * w..];
        if r + 1 < height {
            let next = &after[..w];
            from_row(cur, next);
        }
        for c in (0..w - 1).rev() {
            cur[c] = cur[c].min(cur[c + 1] + 1.0);
        }
    }
}

/// `cur[c] = min(cur[c], other[c] + 1, other[c - 1] + √2, other[c + 1] + √2)`.
#[inline]
fn from_row(cur: &mut [f32], other: &[f32]) {
    let w = cur.len();
    cur[0] = cur[0].min(other[0] + 1.0);
    if w > 1 {
        cur[0] = cur[0].min(other[1] + SQRT_2);
        cur[w - 1] = cur[w - 1]
            .min(other[w - 1] + 1.0)
            .min(other[w - 2] + SQRT_2);
    }
    if w > 2 {
        let inner = &mut cur[1..w - 1];
        let (left, mid, right) = (&other[..w - 2], &other[1..w - 1], &other[2..]);
        for (((x, &l), &m), &r) in inner.iter_mut().zip(left).zip(mid).zip(right) {
            *x = x.min(m + 1.0).min(l.min(r) + SQRT_2);
        }
    }
}

/// The heuristic fields, `h[q * cells + c]`.
///
/// `exits[q][class]` lists the automaton states `q' != q` reachable from `q` on the letter of
/// `class`; `free[c]` tells whether a cell may be entered; `classes[c]` is each cell's class.
/// A state is recomputed only when the field of a state it exits to has changed, starting with
/// the states nearest (in automaton steps) to the accepting ones.
pub fn heuristic_fields(
    accepting: &[bool],
    exits: &[Vec<Vec<u32>>],
    classes: &[u32],
    free: &[bool],
    width: usize,
    height: usize,
    work: &mut Vec<f32>,
) -> Vec<f32> {
    let num_states = accepting.len();
    let cells = width * height;
    let mut h = vec![f32::INFINITY; num_states * cells];
    for q in 0..num_states {
        if accepting[q] {
            h[q * cells..(q + 1) * cells].fill(0.0);
        }
    }
    work.resize(cells, f32::INFINITY);
    if work.capacity() > 2 * cells {
        // Kept between searches: not at the size of a much larger earlier map.
        work.shrink_to_fit();
    }
    // Which states exit to which, and an order by automaton distance to acceptance.
    let mut preds: Vec<Vec<usize>> = vec![Vec::new(); num_states];
    for (q, per_class) in exits.iter().enumerate() {
        let mut targets: Vec<u32> = per_class.iter().flatten().copied().collect();
        targets.sort_unstable();
        targets.dedup();
        for t in targets {
            preds[t as usize].push(q);
        }
    }
    let mut rank = vec![usize::MAX; num_states];
    let mut queue: std::collections::VecDeque<usize> =
        (0..num_states).filter(|&q| accepting[q]).collect();
    for &q in &queue {
        rank[q] = 0;
    }
    while let Some(q) = queue.pop_front() {
        for &p in &preds[q] {
            if rank[p] == usize::MAX {
                rank[p] = rank[q] + 1;
                queue.push_back(p);
            }
        }
    }
    // States that cannot reach acceptance in the automaton keep an infinite field.
    let mut dirty: std::collections::BTreeSet<(usize, usize)> = (0..num_states)
        .filter(|&q| !accepting[q] && rank[q] != usize::MAX)
        .map(|q| (rank[q], q))
        .collect();
    while let Some((_, q)) = dirty.pop_first() {
        let mut any = false;
        for c in 0..cells {
            let mut v = f32::INFINITY;
            if free[c] {
                for &q2 in &exits[q][classes[c] as usize] {
                    v = v.min(h[q2 as usize * cells + c]);
                }
            }
            any |= v.is_finite();
            work[c] = v;
        }
        if !any {
            continue;
        }
        octile_transform(work, width, height);
        let field = &mut h[q * cells..(q + 1) * cells];
        let mut changed = false;
        for (dst, &src) in field.iter_mut().zip(work.iter()) {
            if src < *dst - 1e-4 {
                *dst = src;
                changed = true;
            }
        }
        if changed {
            for &p in &preds[q] {
                if p != q && !accepting[p] && rank[p] != usize::MAX {
                    dirty.insert((rank[p], p));
                }
            }
        }
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transform_is_the_exact_octile_distance() {
        let (w, h) = (13, 9);
        let seeds = [(2usize, 3usize, 0.0f32), (10, 7, 1.5), (6, 0, 4.0)];
        let mut d = vec![f32::INFINITY; w * h];
        for &(c, r, v) in &seeds {
            d[r * w + c] = v;
        }
        octile_transform(&mut d, w, h);
        for r in 0..h {
            for c in 0..w {
                let brute = seeds
                    .iter()
                    .map(|&(sc, sr, v)| {
                        let dx = (c as f32 - sc as f32).abs();
                        let dy = (r as f32 - sr as f32).abs();
                        v + dx.max(dy) - dx.min(dy) + SQRT_2 * dx.min(dy)
                    })
                    .fold(f32::INFINITY, f32::min);
                assert!(
                    (d[r * w + c] - brute).abs() < 1e-4,
                    "({c},{r}): {} vs {brute}",
                    d[r * w + c]
                );
            }
        }
    }
}

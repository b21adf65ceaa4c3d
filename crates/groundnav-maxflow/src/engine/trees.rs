//! The three steps of the Boykov–Kolmogorov loop on the two search trees: growth into free
//! nodes, augmentation along the path where the trees touch, and adoption of the orphans an
//! augmentation leaves.

use super::{Engine, INFINITE_DIST, NONE, ORPHAN, TERMINAL};
use crate::capacity::Capacity;
use crate::topology::Topology;

impl<T: Topology, C: Capacity> Engine<T, C> {
    /// Grows the tree of `i` into free neighbours. Returns the arc from the source tree to the
    /// sink tree when the trees touch, `NONE` otherwise.
    #[inline]
    pub(super) fn grow(&mut self, i: u32) -> u32 {
        let ni = self.nodes[i as usize];
        if !ni.is_sink() {
            for a in self.topo.arcs(i) {
                if self.r_cap[a as usize] > self.threshold {
                    let j = self.topo.head(a);
                    let nj = &mut self.nodes[j as usize];
                    if nj.parent == NONE {
                        nj.set_sink(false);
                        nj.parent = self.topo.sister(a);
                        nj.ts = ni.ts;
                        nj.set_dist(ni.dist() + 1);
                        self.set_active(j);
                    } else if nj.is_sink() {
                        return a;
                    } else if nj.ts <= ni.ts && nj.dist() > ni.dist() {
                        nj.parent = self.topo.sister(a);
                        nj.ts = ni.ts;
                        nj.set_dist(ni.dist() + 1);
                    }
                }
            }
        } else {
            for a in self.topo.arcs(i) {
                let s = self.topo.sister(a);
                if self.r_cap[s as usize] > self.threshold {
                    let j = self.topo.head(a);
                    let nj = &mut self.nodes[j as usize];
                    if nj.parent == NONE {
                        nj.set_sink(true);
                        nj.parent = s;
                        nj.ts = ni.ts;
                        nj.set_dist(ni.dist() + 1);
                        self.set_active(j);
                    } else if !nj.is_sink() {
                        return s;
                    } else if nj.ts <= ni.ts && nj.dist() > ni.dist() {
                        nj.parent = s;
                        nj.ts = ni.ts;
                        nj.set_dist(ni.dist() + 1);
                    }
                }
            }
        }
        NONE
    }

    /// Pushes the bottleneck capacity along source → … → tail(middle) → head(middle) → … →
    /// sink; nodes whose parent arc saturates become orphans.
    ///
    /// The fields are borrowed once as slices, so that the four walks along the path keep
    /// the arrays' addresses and lengths in registers instead of reloading them from `self`
    /// after every store.
    pub(super) fn augment(&mut self, middle: u32) {
        let topo = &self.topo;
        let r_cap = &mut self.r_cap[..];
        let nodes = &mut self.nodes[..];
        let orphans = &mut self.orphans;
        let threshold = self.threshold;
        let mut path_arcs = 0u64;
        let mut bottleneck = r_cap[middle as usize];
        // Source tree: flow runs parent → child, along the sister of the parent arc.
        let mut i = topo.head(topo.sister(middle));
        loop {
            let a = nodes[i as usize].parent;
            if a == TERMINAL {
                break;
            }
            let r = r_cap[topo.sister(a) as usize];
            if r < bottleneck {
                bottleneck = r;
            }
            path_arcs += 1;
            i = topo.head(a);
        }
        let tr = nodes[i as usize].tr_cap;
        if tr < bottleneck {
            bottleneck = tr;
        }
        // Sink tree: flow runs child → parent, along the parent arc.
        let mut i = topo.head(middle);
        loop {
            let a = nodes[i as usize].parent;
            if a == TERMINAL {
                break;
            }
            let r = r_cap[a as usize];
            if r < bottleneck {
                bottleneck = r;
            }
            path_arcs += 1;
            i = topo.head(a);
        }
        let tr = -nodes[i as usize].tr_cap;
        if tr < bottleneck {
            bottleneck = tr;
        }

        let sister = topo.sister(middle);
        r_cap[sister as usize] += bottleneck;
        r_cap[middle as usize] -= bottleneck;
        let mut i = topo.head(sister);
        loop {
            let a = nodes[i as usize].parent;
            if a == TERMINAL {
                break;
            }
            let s = topo.sister(a);
            r_cap[a as usize] += bottleneck;
            r_cap[s as usize] -= bottleneck;
            let next = topo.head(a);
            if r_cap[s as usize] <= threshold {
                nodes[i as usize].parent = ORPHAN;
                orphans.push_front(i);
            }
            i = next;
        }
        nodes[i as usize].tr_cap -= bottleneck;
        if nodes[i as usize].tr_cap <= threshold {
            nodes[i as usize].parent = ORPHAN;
            orphans.push_front(i);
        }
        let mut i = topo.head(middle);
        loop {
            let a = nodes[i as usize].parent;
            if a == TERMINAL {
                break;
            }
            let s = topo.sister(a);
            r_cap[s as usize] += bottleneck;
            r_cap[a as usize] -= bottleneck;
            let next = topo.head(a);
            if r_cap[a as usize] <= threshold {
                nodes[i as usize].parent = ORPHAN;
                orphans.push_front(i);
            }
            i = next;
        }
        nodes[i as usize].tr_cap += bottleneck;
        if -nodes[i as usize].tr_cap <= threshold {
            nodes[i as usize].parent = ORPHAN;
            orphans.push_front(i);
        }
        self.flow += bottleneck.to_flow();
        self.stats.augmentations += 1;
        self.stats.path_arcs += path_arcs;
    }

    pub(super) fn adopt_orphans(&mut self) {
        while let Some(i) = self.orphans.pop_front() {
            self.stats.orphans += 1;
            if self.nodes[i as usize].is_sink() {
                self.process_orphan::<true>(i);
            } else {
                self.process_orphan::<false>(i);
            }
        }
    }

    /// Finds a new parent for orphan `i` among its neighbours of the same tree whose origin is
    /// a terminal, preferring the shortest distance; or frees it, orphaning its children and
    /// activating the neighbours that could adopt it later.
    pub(super) fn process_orphan<const SINK: bool>(&mut self, i: u32) {
        let time = self.time;
        let mut best = NONE;
        let mut best_dist = INFINITE_DIST;
        for a0 in self.topo.arcs(i) {
            // A parent must be able to send flow to `i` (source tree) or receive it (sink).
            let residual = if SINK {
                self.r_cap[a0 as usize]
            } else {
                self.r_cap[self.topo.sister(a0) as usize]
            };
            if residual <= self.threshold {
                continue;
            }
            let first = self.topo.head(a0);
            let nj = self.nodes[first as usize];
            if nj.is_sink() != SINK || nj.parent == NONE {
                continue;
            }
            // Walk to the root (or to a node whose distance is current).
            let mut j = first;
            let mut d: u32 = 0;
            loop {
                let nj = &mut self.nodes[j as usize];
                if nj.ts == time {
                    d = d.saturating_add(nj.dist());
                    break;
                }
                let a = nj.parent;
                d += 1;
                if a == TERMINAL {
                    nj.ts = time;
                    nj.set_dist(1);
                    break;
                }
                if a == ORPHAN {
                    d = INFINITE_DIST;
                    break;
                }
                j = self.topo.head(a);
            }
            if d < INFINITE_DIST {
                if d < best_dist {
                    best = a0;
                    best_dist = d;
                }
                // Record the distances along the path.
                let mut j = first;
                while self.nodes[j as usize].ts != time {
                    let nj = &mut self.nodes[j as usize];
                    nj.ts = time;
                    nj.set_dist(d);
                    d -= 1;
                    j = self.topo.head(nj.parent);
                }
            }
        }
        if best != NONE {
            let ni = &mut self.nodes[i as usize];
            ni.parent = best;
            ni.ts = time;
            ni.set_dist(best_dist + 1);
            return;
        }
        self.nodes[i as usize].parent = NONE;
        for a0 in self.topo.arcs(i) {
            let j = self.topo.head(a0);
            let nj = self.nodes[j as usize];
            if nj.is_sink() != SINK || nj.parent == NONE {
                continue;
            }
            let residual = if SINK {
                self.r_cap[a0 as usize]
            } else {
                self.r_cap[self.topo.sister(a0) as usize]
            };
            if residual > self.threshold {
                self.set_active(j);
            }
            let a = nj.parent;
            if a != TERMINAL && a != ORPHAN && self.topo.head(a) == i {
                self.set_orphan_rear(j);
            }
        }
    }
}

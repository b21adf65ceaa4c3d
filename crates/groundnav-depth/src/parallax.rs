//! How high a floor-boundary point is, from how its flat-floor estimate moves between two
//! frames (motion parallax of the estimates).
//!
//! Flat-floor inverse perspective assumes that the point where a column's floor ends lies on
//! the floor. A point at height `g` above the floor, seen by a camera at height `h`, is put
//! `k = h / (h − g)` times as far from the camera as it is: an overhang's lower edge (a
//! cabinet on short legs, under which the floor is seen) has `k > 1` and is mapped too far
//! away; a point mirrored in a glossy floor (a virtual point below it) has `k < 1`.
//!
//! In the room frame (metres), with the camera's foot at `C` and the point's horizontal
//! position `P`, the estimate is `E = C + k (P − C) = k P − (k − 1) C`. So when the camera
//! moves from `C1` to `C2`, the estimates of one point satisfy
//!
//! ```text
//! E1 = E2 + (k − 1) (C2 − C1)
//! ```
//!
//! A floor contact (`k = 1`) stays put, an overhang's estimate moves against the camera's
//! motion by `k − 1` times its displacement, a reflection's moves with it. [`height_factors`]
//! looks, for each boundary estimate `E2` of the current frame, for where the line
//! `E2 + s (C2 − C1)` crosses the previous frame's boundary (its estimates joined in column
//! order) and gives `k = 1 + s`; the point is then at `C2 + (E2 − C2) / k`
//! ([`true_position`]). The camera's heading does not enter: only the two camera positions
//! and the estimates in the room frame do.

use serde::{Deserialize, Serialize};

/// One frame's floor boundary in the room frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct BoundaryTrace {
    /// The camera's foot point, room metres.
    pub camera_m: [f64; 2],
    /// Per image column (left to right), the flat-floor estimate of where its floor ends,
    /// room metres; `None` where the column has no boundary.
    pub points_m: Vec<Option<[f64; 2]>>,
}

/// Options of [`height_factors`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ParallaxParams {
    /// Two neighbouring estimates of the previous frame farther apart than this are not
    /// joined (the boundary jumps from one object to another there), metres.
    pub max_link_m: f64,
    /// The camera must have moved at least this far between the frames, metres.
    pub min_baseline_m: f64,
    /// Smallest factor `k` looked for.
    pub min_factor: f64,
    /// Largest factor `k` looked for.
    pub max_factor: f64,
}

impl Default for ParallaxParams {
    fn default() -> Self {
        Self {
            max_link_m: 0.08,
            min_baseline_m: 0.08,
            min_factor: 0.5,
            max_factor: 3.0,
        }
    }
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// For each column of `current`, the factor `k` (module doc) of its boundary point found
/// against `previous`: the crossing of the line through the point along the camera's
/// displacement with the previous boundary whose `k` lies in `[min_factor, max_factor]` and
/// is nearest to 1 (a floor contact when the evidence allows it). `None` where the column has
/// no point, no crossing qualifies, or the camera moved less than `min_baseline_m`.
pub fn height_factors(
    current: &BoundaryTrace,
    previous: &BoundaryTrace,
    opts: &ParallaxParams,
) -> Vec<Option<f64>> {
    let d = sub(current.camera_m, previous.camera_m);
    if d[0].hypot(d[1]) < opts.min_baseline_m {
        return vec![None; current.points_m.len()];
    }
    let segments: Vec<([f64; 2], [f64; 2])> = previous
        .points_m
        .windows(2)
        .filter_map(|w| match (w[0], w[1]) {
            (Some(a), Some(b)) if sub(b, a)[0].hypot(sub(b, a)[1]) <= opts.max_link_m => {
                Some((a, b))
            }
            _ => None,
        })
        .collect();
    let (s_min, s_max) = (opts.min_factor - 1.0, opts.max_factor - 1.0);
    current
        .points_m
        .iter()
        .map(|p| {
            let e = (*p)?;
            let mut best: Option<f64> = None;
            for &(a, b) in &segments {
                // e + s d = a + t (b − a), t in [0, 1].
                let ab = sub(b, a);
                let denom = cross(d, ab);
                if denom.abs() < 1e-12 {
                    continue;
                }
                let ae = sub(a, e);
                let s = cross(ae, ab) / denom;
                let t = cross(ae, d) / denom;
                if (0.0..=1.0).contains(&t)
                    && (s_min..=s_max).contains(&s)
                    && best.is_none_or(|b| s.abs() < b.abs())
                {
                    best = Some(s);
                }
            }
            best.map(|s| 1.0 + s)
        })
        .collect()
}

/// The horizontal position (room metres) of a point whose flat-floor estimate from a camera
/// at `camera_m` is `estimate_m` and whose factor is `k` (> 0).
pub fn true_position(camera_m: [f64; 2], estimate_m: [f64; 2], k: f64) -> [f64; 2] {
    let v = sub(estimate_m, camera_m);
    [camera_m[0] + v[0] / k, camera_m[1] + v[1] / k]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The flat-floor estimate of a point at `p` (room metres) and height `g` from a camera
    /// at `c` and height `h`.
    fn estimate(c: [f64; 2], p: [f64; 2], g: f64, h: f64) -> [f64; 2] {
        let k = h / (h - g);
        [c[0] + k * (p[0] - c[0]), c[1] + k * (p[1] - c[1])]
    }

    /// A boundary seen from `c`: the points of the line `x = wall_x` for y in [-0.5, 0.5]
    /// at height `g`, one per 1 cm, in the order a camera looking along +x sees them (left to
    /// right: y decreasing).
    fn trace(c: [f64; 2], wall_x: f64, g: f64) -> BoundaryTrace {
        BoundaryTrace {
            camera_m: c,
            points_m: (0..=100)
                .map(|i| Some(estimate(c, [wall_x, 0.5 - 0.01 * i as f64], g, 0.10)))
                .collect(),
        }
    }

    #[test]
    fn floor_contacts_overhangs_and_reflections_get_their_factor() {
        let opts = ParallaxParams::default();
        // Camera at 0.10 m; the car drives 0.15 m along +x, and obliquely.
        for (c1, c2) in [([0.0, 0.0], [0.15, 0.0]), ([0.0, 0.05], [0.12, -0.04])] {
            for (g, want) in [(0.0, 1.0), (0.045, 0.10 / 0.055), (-0.05, 0.10 / 0.15)] {
                let (prev, cur) = (trace(c1, 1.0, g), trace(c2, 1.0, g));
                let ks = height_factors(&cur, &prev, &opts);
                // Columns whose point the previous frame saw (the ends may fall outside it).
                let found: Vec<f64> = ks.iter().flatten().copied().collect();
                assert!(found.len() > 60, "g {g}: {} columns", found.len());
                for k in found {
                    assert!((k - want).abs() < 1e-6, "g {g}: k {k}, want {want}");
                }
                // The corrected point is the true one.
                let (i, k) = ks
                    .iter()
                    .enumerate()
                    .find_map(|(i, k)| Some((i, (*k)?)))
                    .unwrap();
                let p = true_position(cur.camera_m, cur.points_m[i].unwrap(), k);
                assert!((p[0] - 1.0).abs() < 1e-6, "{p:?}");
            }
        }
    }

    #[test]
    fn too_short_a_baseline_and_unlinked_points_give_nothing() {
        let opts = ParallaxParams::default();
        let prev = trace([0.0, 0.0], 1.0, 0.04);
        let cur = trace([0.05, 0.0], 1.0, 0.04);
        assert!(
            height_factors(&cur, &prev, &opts)
                .iter()
                .all(Option::is_none)
        );
        // The previous boundary's points 10 cm apart: never joined, so nothing crosses.
        let mut sparse = trace([0.0, 0.0], 1.0, 0.04);
        for (i, p) in sparse.points_m.iter_mut().enumerate() {
            if i % 10 != 0 {
                *p = None;
            }
        }
        let cur = trace([0.15, 0.0], 1.0, 0.04);
        assert!(
            height_factors(&cur, &sparse, &opts)
                .iter()
                .all(Option::is_none)
        );
    }

    #[test]
    fn the_crossing_nearest_a_floor_contact_wins() {
        // The previous boundary holds the estimate of a floor contact and, behind it along
        // the motion, an unrelated object's: the floor hypothesis (k = 1) is taken.
        let opts = ParallaxParams::default();
        let c1 = [0.0, 0.0];
        let c2 = [0.15, 0.0];
        let e = [0.8, 0.0];
        let prev = BoundaryTrace {
            camera_m: c1,
            points_m: vec![
                Some([0.8, 0.03]),
                Some([0.8, -0.03]),
                None,
                Some([0.8 - 0.15 * 1.2, 0.03]),
                Some([0.8 - 0.15 * 1.2, -0.03]),
            ],
        };
        let cur = BoundaryTrace {
            camera_m: c2,
            points_m: vec![Some(e)],
        };
        let k = height_factors(&cur, &prev, &opts)[0].unwrap();
        assert!((k - 1.0).abs() < 1e-9, "{k}");
        // Without the floor contact, the other crossing: E1 = E2 − 1.2 d, so k = 1 − 1.2
        // is below min_factor, and nothing is found.
        let prev = BoundaryTrace {
            camera_m: c1,
            points_m: prev.points_m[3..].to_vec(),
        };
        assert_eq!(height_factors(&cur, &prev, &opts), vec![None]);
    }
}

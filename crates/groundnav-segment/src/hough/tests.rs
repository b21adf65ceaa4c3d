use super::*;

fn blank(w: usize, h: usize) -> EdgeMap {
    EdgeMap {
        width: w,
        height: h,
        edges: vec![false; w * h],
    }
}

fn angle_deg(a: [f64; 2], b: [f64; 2]) -> f64 {
    // Undirected angle in [0, 180).
    (b[1] - a[1])
        .atan2(b[0] - a[0])
        .to_degrees()
        .rem_euclid(180.0)
}

fn end_distance(s: &Segment, a: [i32; 2], b: [i32; 2]) -> f64 {
    let d = |p: [i32; 2], q: [i32; 2]| ((p[0] - q[0]) as f64).hypot((p[1] - q[1]) as f64);
    d(s.a, a).max(d(s.b, b)).min(d(s.a, b).max(d(s.b, a)))
}

#[test]
fn finds_drawn_segments_within_one_pixel_and_one_degree() {
    let drawn: [([i32; 2], [i32; 2]); 6] = [
        ([40, 30], [400, 30]),    // horizontal
        ([500, 40], [500, 400]),  // vertical
        ([60, 100], [260, 300]),  // 45 degrees
        ([300, 450], [600, 277]), // 30 degrees
        ([100, 460], [180, 321]), // 60 degrees
        ([620, 100], [470, 250]), // 135 degrees
    ];
    let mut e = blank(640, 480);
    for (a, b) in drawn {
        draw_line(&mut e, a, b);
    }
    let params = HoughParams {
        threshold: 40,
        min_length: 70,
        max_gap: 5,
        max_segments: 100,
        seed: 1,
    };
    let (segs, _) = hough_segments(&e, &params, &mut HoughWorkspace::default());
    // Every found segment lies on a drawn one (within 1.5 px); the 1-degree accumulator
    // may split a line whose angle is not a whole degree into two overlapping pieces.
    let dist_to_line = |p: [i32; 2], a: [i32; 2], b: [i32; 2]| {
        let (dx, dy) = ((b[0] - a[0]) as f64, (b[1] - a[1]) as f64);
        ((p[0] - a[0]) as f64 * dy - (p[1] - a[1]) as f64 * dx).abs() / dx.hypot(dy)
    };
    assert!(
        segs.len() >= drawn.len() && segs.len() <= drawn.len() + 2,
        "{segs:?}"
    );
    for s in &segs {
        assert!(
            drawn
                .iter()
                .any(|&(a, b)| dist_to_line(s.a, a, b) <= 1.5 && dist_to_line(s.b, a, b) <= 1.5),
            "spurious {s:?}"
        );
    }
    for (a, b) in drawn {
        let best = segs
            .iter()
            .min_by(|s, t| end_distance(s, a, b).total_cmp(&end_distance(t, a, b)))
            .unwrap();
        let d = end_distance(best, a, b);
        assert!(
            d <= 1.0,
            "segment {a:?}-{b:?}: found {best:?}, ends off by {d}"
        );
        let ta = angle_deg([a[0] as f64, a[1] as f64], [b[0] as f64, b[1] as f64]);
        let fa = angle_deg(
            [best.a[0] as f64, best.a[1] as f64],
            [best.b[0] as f64, best.b[1] as f64],
        );
        let diff = (ta - fa).abs().min(180.0 - (ta - fa).abs());
        assert!(diff <= 1.0, "angle {ta} vs {fa}");
    }
}

#[test]
fn gaps_up_to_max_gap_are_bridged_and_short_segments_dropped() {
    let mut e = blank(300, 100);
    draw_line(&mut e, [10, 50], [100, 50]);
    draw_line(&mut e, [120, 50], [250, 50]); // 19-pixel gap
    draw_line(&mut e, [20, 80], [60, 80]); // too short (41 px)
    let mut p = HoughParams {
        threshold: 20,
        min_length: 70,
        max_gap: 20,
        max_segments: 10,
        seed: 3,
    };
    let mut ws = HoughWorkspace::default();
    let (segs, _) = hough_segments(&e, &p, &mut ws);
    assert_eq!(segs.len(), 1, "{segs:?}");
    assert_eq!(end_distance(&segs[0], [10, 50], [250, 50]), 0.0);
    // With a smaller allowed gap no segment crosses the gap (x in 101..=119), and the
    // short line is never reported.
    p.max_gap = 10;
    let (segs, _) = hough_segments(&e, &p, &mut ws);
    assert!(!segs.is_empty());
    for s in &segs {
        let (x0, x1) = (s.a[0].min(s.b[0]), s.a[0].max(s.b[0]));
        assert!(x1 <= 100 || x0 >= 120, "{s:?} crosses the gap");
        assert!(s.a[1] == 50 && s.b[1] == 50, "{s:?}");
    }
}

#[test]
fn vote_cells_are_the_nearest_rho_bins_in_both_variants() {
    let mut ws = HoughWorkspace::default();
    let num_rho = (640 + 480) * 2 + 1;
    let offset = ((num_rho - 1) / 2) as i32;
    cell_bases(num_rho, offset, &mut ws.table.base);
    let (mut a, mut b) = ([0u32; NUM_ANGLES], [0u32; NUM_ANGLES]);
    for (x, y) in [(0, 0), (639, 0), (0, 479), (639, 479), (311, 97)] {
        vote_cells(x, y, &ws.table, &mut a);
        vote_cells_body(x, y, &ws.table, &mut b);
        assert_eq!(a, b);
        for (n, &c) in a.iter().enumerate() {
            let t = n as f64 * std::f64::consts::PI / NUM_ANGLES as f64;
            let rho = x as f64 * t.cos() + y as f64 * t.sin();
            let r = c as i64 - (n * num_rho) as i64 - offset as i64;
            // Nearest bin, up to the 16.16 rounding of the table (under 0.02 px here).
            assert!(
                (r as f64 - rho).abs() <= 0.52,
                "({x}, {y}) bin {n}: {r} vs {rho}"
            );
        }
    }
}

/// OpenCV's `HoughLinesP` transcribed plainly: 32-bit votes in OpenCV's `2 (w + h) + 1`
/// rho bins, the best bin found while voting. The reference for the narrow 16-bit
/// accumulator and the separate maximum pass of [`hough_segments`].
fn reference_hough(edges: &EdgeMap, p: &HoughParams) -> Vec<Segment> {
    let (w, h) = (edges.width, edges.height);
    let num_rho = (w + h) * 2 + 1;
    let offset = ((num_rho - 1) / 2) as i64;
    let ws = HoughWorkspace::default();
    let (cos, sin) = (&ws.table.cos, &ws.table.sin);
    let rho = |x: i32, y: i32, n: usize| {
        ((x as i64 * cos[n] as i64 + y as i64 * sin[n] as i64 + (1 << 15)) >> 16) + offset
    };
    let mut accum = vec![0i32; NUM_ANGLES * num_rho];
    let mut mask = edges.edges.clone();
    let mut points: Vec<[i32; 2]> = (0..w * h)
        .filter(|&i| edges.edges[i])
        .map(|i| [(i % w) as i32, (i / w) as i32])
        .collect();
    let mut rng = SplitMix(p.seed);
    let mut lines = Vec::new();
    let mut count = points.len();
    while count > 0 {
        let idx = rng.below(count);
        let [j, i] = points[idx];
        points[idx] = points[count - 1];
        count -= 1;
        if !mask[i as usize * w + j as usize] {
            continue;
        }
        let (mut max_val, mut max_n) = (p.threshold as i32 - 1, 0);
        for n in 0..NUM_ANGLES {
            let c = &mut accum[n * num_rho + rho(j, i, n) as usize];
            *c += 1;
            if max_val < *c {
                max_val = *c;
                max_n = n;
            }
        }
        if max_val < p.threshold as i32 {
            continue;
        }
        let (a, b) = (-ws.trig[max_n][1], ws.trig[max_n][0]);
        let xflag = a.abs() > b.abs();
        let (x0, y0, dx0, dy0) = if xflag {
            let dy = (b * (1 << SHIFT) as f32 / a.abs()).round() as i32;
            (
                j,
                (i << SHIFT) + (1 << (SHIFT - 1)),
                if a > 0.0 { 1 } else { -1 },
                dy,
            )
        } else {
            let dx = (a * (1 << SHIFT) as f32 / b.abs()).round() as i32;
            (
                (j << SHIFT) + (1 << (SHIFT - 1)),
                i,
                dx,
                if b > 0.0 { 1 } else { -1 },
            )
        };
        let pixel = |x: i32, y: i32| {
            if xflag {
                (x, y >> SHIFT)
            } else {
                (x >> SHIFT, y)
            }
        };
        let mut ends = [[j, i]; 2];
        for (k, end) in ends.iter_mut().enumerate() {
            let s = if k == 0 { 1 } else { -1 };
            let (mut x, mut y, mut gap) = (x0, y0, 0);
            loop {
                let (j1, i1) = pixel(x, y);
                if j1 < 0 || j1 >= w as i32 || i1 < 0 || i1 >= h as i32 {
                    break;
                }
                if mask[i1 as usize * w + j1 as usize] {
                    gap = 0;
                    *end = [j1, i1];
                } else {
                    gap += 1;
                    if gap > p.max_gap as i32 {
                        break;
                    }
                }
                x += s * dx0;
                y += s * dy0;
            }
        }
        let good = (ends[1][0] - ends[0][0]).abs() >= p.min_length as i32
            || (ends[1][1] - ends[0][1]).abs() >= p.min_length as i32;
        for (k, end) in ends.iter().enumerate() {
            let s = if k == 0 { 1 } else { -1 };
            let (mut x, mut y) = (x0, y0);
            loop {
                let (j1, i1) = pixel(x, y);
                let q = i1 as usize * w + j1 as usize;
                if mask[q] {
                    if good {
                        for n in 0..NUM_ANGLES {
                            accum[n * num_rho + rho(j1, i1, n) as usize] -= 1;
                        }
                    }
                    mask[q] = false;
                }
                if [j1, i1] == *end {
                    break;
                }
                x += s * dx0;
                y += s * dy0;
            }
        }
        if good {
            lines.push(Segment {
                a: ends[0],
                b: ends[1],
            });
            if lines.len() >= p.max_segments {
                break;
            }
        }
    }
    lines
}

/// A random edge map: `lines` random digital lines plus `noise` random pixels.
fn random_edges(w: usize, h: usize, lines: usize, noise: usize, seed: u64) -> EdgeMap {
    let mut rng = SplitMix(seed);
    let mut e = blank(w, h);
    let point = |rng: &mut SplitMix| [rng.below(w) as i32, rng.below(h) as i32];
    for _ in 0..lines {
        let (a, b) = (point(&mut rng), point(&mut rng));
        draw_line(&mut e, a, b);
    }
    for _ in 0..noise {
        let [x, y] = point(&mut rng);
        e.edges[y as usize * w + x as usize] = true;
    }
    e
}

#[test]
fn narrow_accumulator_equals_opencv_layout_reference() {
    let mut ws = HoughWorkspace::default();
    for (k, &(w, h)) in [(64, 48), (200, 150), (97, 211), (320, 240)]
        .iter()
        .enumerate()
    {
        for threshold in [5, 10, 30, 60] {
            let e = random_edges(w, h, 6 + 3 * k, w * h / 40, 17 * k as u64 + 1);
            let p = HoughParams {
                threshold,
                min_length: (w.min(h) / 4) as u32,
                max_gap: 6,
                max_segments: 60,
                seed: threshold as u64,
            };
            let (segs, _) = hough_segments(&e, &p, &mut ws);
            assert_eq!(
                segs,
                reference_hough(&e, &p),
                "{w}x{h} threshold {threshold}"
            );
        }
    }
}

#[test]
fn rho_range_covers_exactly_the_votes_of_every_pixel() {
    let ws = HoughWorkspace::default();
    for (w, h) in [(1, 1), (1, 9), (7, 3), (40, 25), (33, 64)] {
        let (lo, n) = rho_range(w, h, &ws.table);
        let (mut seen_lo, mut seen_hi) = (i64::MAX, i64::MIN);
        for y in 0..h as i64 {
            for x in 0..w as i64 {
                for (&c, &s) in ws.table.cos.iter().zip(&ws.table.sin) {
                    let r = (x * c as i64 + y * s as i64 + (1 << 15)) >> 16;
                    seen_lo = seen_lo.min(r);
                    seen_hi = seen_hi.max(r);
                }
            }
        }
        assert_eq!(
            (lo as i64, n as i64),
            (seen_lo, seen_hi - seen_lo + 1),
            "{w}x{h}"
        );
    }
}

#[test]
fn speculative_second_run_changes_nothing() {
    // Frames whose first run gives too few segments (the speculative run is used), too
    // many (it is not) and enough (it is not): the same result on two threads as on one.
    let rows = |every: usize, noise_seed: u64| {
        let mut e = random_edges(640, 480, 0, 3000, noise_seed);
        for y in (0..480).step_by(every) {
            draw_line(&mut e, [10, y], [629, y]);
        }
        e
    };
    let cases = [random_edges(320, 240, 12, 300, 5), rows(1, 6), rows(3, 7)];
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let p = AdaptiveHoughParams::default();
    let mut firsts = Vec::new();
    for e in &cases {
        let run = |pool: &rayon::ThreadPool| {
            pool.install(|| adaptive_hough(e, &p, &mut HoughWorkspace::default()).unwrap())
        };
        let (a, b) = (run(&two), run(&one));
        assert_eq!(a, b);
        // The first run's outcome at the start threshold.
        let hp = HoughParams {
            threshold: p.start_threshold,
            min_length: p.min_length,
            max_gap: p.max_gap,
            max_segments: p.max_segments + 1,
            seed: p.seed,
        };
        let (segs, overflow) = hough_segments(e, &hp, &mut HoughWorkspace::default());
        firsts.push(if overflow {
            "many"
        } else if segs.len() < p.min_segments {
            "few"
        } else {
            "enough"
        });
    }
    assert_eq!(firsts, ["few", "many", "enough"]);
}

#[test]
fn edge_maps_wider_than_the_accumulator_allows_are_refused() {
    let e = EdgeMap {
        width: MAX_SIDE + 1,
        height: 1,
        edges: vec![false; MAX_SIDE + 1],
    };
    let p = AdaptiveHoughParams::default();
    assert!(adaptive_hough(&e, &p, &mut HoughWorkspace::default()).is_err());
}

#[test]
fn same_seed_same_result() {
    let mut e = blank(200, 200);
    for k in 0..10 {
        draw_line(&mut e, [5 + 17 * k, 5], [190 - 9 * k, 195]);
    }
    let p = HoughParams {
        threshold: 30,
        min_length: 70,
        max_gap: 3,
        max_segments: 100,
        seed: 9,
    };
    let mut ws = HoughWorkspace::default();
    assert_eq!(
        hough_segments(&e, &p, &mut ws),
        hough_segments(&e, &p, &mut ws)
    );
}

#[test]
fn adaptive_threshold_lands_in_range() {
    // 150 horizontal lines of 200 px (rows 2, 5, ...): at a low threshold they all come
    // out, plus diagonal-ish spurious ones; the search must end within [100, 400].
    let mut e = blank(260, 480);
    for k in 0..150 {
        let y = 3 * k + 2;
        draw_line(&mut e, [20, y], [219, y]);
    }
    let p = AdaptiveHoughParams {
        start_threshold: 300,
        ..AdaptiveHoughParams::default()
    };
    let r = adaptive_hough(&e, &p, &mut HoughWorkspace::default()).unwrap();
    assert!(
        (100..=400).contains(&r.segments.len()),
        "{} segments",
        r.segments.len()
    );
    // Few edges: fewer than 100 segments at every threshold, the lowest one wins.
    let mut e = blank(200, 200);
    draw_line(&mut e, [10, 10], [190, 10]);
    let r = adaptive_hough(
        &e,
        &AdaptiveHoughParams::default(),
        &mut HoughWorkspace::default(),
    )
    .unwrap();
    assert_eq!(r.segments.len(), 1);
    assert_eq!(r.threshold, 10);
    // Start threshold 50 gives too few, the minimum 10 too: two runs.
    assert_eq!(r.runs, 2);
}

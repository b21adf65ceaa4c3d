use super::cross_validation::{Buckets, log_density};
use super::*;
use crate::rng::Rng;

fn gaussian_points(n: usize, centre: [f64; 2], sigma: f64, seed: u64) -> Vec<[f64; 2]> {
    let mut rng = Rng::new(seed);
    (0..n)
        .map(|_| {
            [
                centre[0] + sigma * rng.normal(),
                centre[1] + sigma * rng.normal(),
            ]
        })
        .collect()
}

fn fixed(h: f64) -> KdeParams {
    KdeParams {
        bandwidth: Bandwidth::Fixed(h),
        ..KdeParams::default()
    }
}

#[test]
fn single_point_density_is_the_gaussian() {
    let kde = Kde2d::fit(&[[0.3, 0.6]], &fixed(0.05)).unwrap();
    let (dx, dy): (f64, f64) = (0.34 - 0.3, 0.52 - 0.6);
    let expected =
        (-(dx * dx + dy * dy) / (2.0 * 0.0025)).exp() / (2.0 * std::f64::consts::PI * 0.0025);
    assert!((kde.density(0.34, 0.52) - expected).abs() < 1e-12 * expected);
}

#[test]
fn table_equals_direct_sum_at_every_node() {
    // Points inside and outside [0, 1]^2; small and large bandwidths.
    let mut pts = gaussian_points(3000, [0.5, 0.7], 0.2, 1);
    pts.push([1.3, -0.2]);
    for h in [0.004, 0.01, 0.05, 0.3] {
        let kde = Kde2d::fit(&pts, &fixed(h)).unwrap();
        let table = kde.table(65).unwrap();
        let mut worst = 0.0f64;
        for k in 0..65 {
            for i in 0..65 {
                let direct = kde.density(i as f64 / 64.0, k as f64 / 64.0);
                let tab = table.node(i, k).unwrap();
                worst = worst.max((direct - tab).abs());
                // Interpolation is exact at nodes.
                assert_eq!(table.density(i as f64 / 64.0, k as f64 / 64.0), tab);
            }
        }
        assert!(worst < 1e-6, "h {h}: worst node error {worst}");
    }
}

#[test]
fn large_table_matches_direct_sum_at_sampled_nodes() {
    let pts = gaussian_points(20_000, [0.5, 0.75], 0.15, 2);
    let kde = Kde2d::fit(&pts, &fixed(0.01)).unwrap();
    let table = kde.table(256).unwrap();
    let mut rng = Rng::new(3);
    for _ in 0..300 {
        let (i, k) = (rng.below(256), rng.below(256));
        let direct = kde.density(i as f64 / 255.0, k as f64 / 255.0);
        let tab = table.node(i, k).unwrap();
        assert!(
            (direct - tab).abs() < 1e-6,
            "node {i},{k}: {direct} vs {tab}"
        );
    }
}

#[test]
fn interpolation_is_bilinear_between_nodes() {
    let kde = Kde2d::fit(&gaussian_points(200, [0.4, 0.4], 0.1, 4), &fixed(0.08)).unwrap();
    let t = kde.table(11).unwrap();
    // Midway between nodes (3, 5), (4, 5), (3, 6), (4, 6).
    let expected = 0.25
        * (t.node(3, 5).unwrap()
            + t.node(4, 5).unwrap()
            + t.node(3, 6).unwrap()
            + t.node(4, 6).unwrap());
    assert!((t.density(0.35, 0.55) - expected).abs() < 1e-12);
    // Clamped outside the square, zero for NaN.
    assert_eq!(t.density(-1.0, 2.0), t.node(0, 10).unwrap());
    assert_eq!(t.density(f64::NAN, 0.5), 0.0);
}

#[test]
fn density_integrates_to_one_over_the_square() {
    // Mass well inside [0, 1]^2 (sigma 0.1 around the centre, h = 0.03): the trapezoid
    // rule on the table must give 1 (mass outside the square is ~1e-6).
    let kde = Kde2d::fit(&gaussian_points(5000, [0.5, 0.5], 0.1, 5), &fixed(0.03)).unwrap();
    let t = kde.table(257).unwrap();
    let n = t.nodes();
    let w = |i: usize| if i == 0 || i == n - 1 { 0.5 } else { 1.0 };
    let mut integral = 0.0;
    for k in 0..n {
        for i in 0..n {
            integral += w(i) * w(k) * t.node(i, k).unwrap();
        }
    }
    integral /= ((n - 1) * (n - 1)) as f64;
    assert!((integral - 1.0).abs() < 1e-3, "integral {integral}");
}

#[test]
fn cross_validation_picks_the_known_optimal_bandwidth() {
    // Sample of a known Gaussian (sigma 0.1, n = 2000). Oracle: the candidate maximising
    // the expected log-likelihood, measured on 5000 fresh samples of the true density.
    // Theory (Gaussian target and kernel, d = 2): h* ~ sigma n^(-1/6) = 0.028.
    let sigma = 0.1;
    let pts = gaussian_points(2000, [0.5, 0.5], sigma, 6);
    let fresh = gaussian_points(5000, [0.5, 0.5], sigma, 7);
    let grid = default_bandwidth_grid();
    assert_eq!(grid.len(), 13);
    assert!((grid[0] - 0.0025).abs() < 1e-15 && (grid[12] - 0.16).abs() < 1e-15);
    let oracle = grid
        .iter()
        .map(|&h| {
            let kde = Kde2d::fit(&pts, &fixed(h)).unwrap();
            let ll: f64 = fresh
                .par_iter()
                .map(|q| kde.density(q[0], q[1]).ln())
                .sum::<f64>()
                / fresh.len() as f64;
            (h, ll)
        })
        .fold(
            (0.0, f64::NEG_INFINITY),
            |a, b| if b.1 > a.1 { b } else { a },
        )
        .0;
    let params = KdeParams {
        shuffle_folds: true,
        ..KdeParams::default()
    };
    let kde = Kde2d::fit(&pts, &params).unwrap();
    let chosen = kde.bandwidth();
    let ratio = chosen / oracle;
    assert!(
        (0.70..=1.42).contains(&ratio),
        "chosen {chosen}, oracle {oracle}"
    );
    let theory = sigma * 2000f64.powf(-1.0 / 6.0);
    assert!(
        (chosen / theory - 1.0).abs() < 0.5,
        "chosen {chosen}, theory {theory}"
    );
    assert_eq!(kde.selection().len(), grid.len());
    assert!(!kde.bandwidth_at_grid_edge());
}

#[test]
fn held_out_log_density_is_exact_far_from_points() {
    // A query far from all points takes the log-sum-exp path; compare with the formula.
    let train = vec![[0.0, 0.0], [0.01, 0.0]];
    let b = Buckets::new(&train, cutoff_radius(0.01));
    let h: f64 = 0.01;
    let q = [1.0, 1.0];
    let got = log_density(q, &train, &b, h);
    let d0 = 2.0;
    let d1 = 0.99f64 * 0.99 + 1.0;
    let m = -d1 / (2.0 * h * h);
    let expected = m + (1.0 + (-d0 / (2.0 * h * h) - m).exp()).ln()
        - (2.0 * 2.0 * std::f64::consts::PI * h * h).ln();
    assert!(
        (got - expected).abs() < 1e-9 * expected.abs(),
        "{got} vs {expected}"
    );
    // Near the points it equals the log of the direct density.
    let kde = Kde2d::fit(&train, &fixed(h)).unwrap();
    let near = log_density([0.005, 0.003], &train, &b, h);
    assert!((near - kde.density(0.005, 0.003).ln()).abs() < 1e-12);
}

#[test]
fn rejects_bad_input_and_round_trips() {
    assert!(Kde2d::fit(&[], &fixed(0.1)).is_err());
    assert!(Kde2d::fit(&[[f64::NAN, 0.0]], &fixed(0.1)).is_err());
    assert!(Kde2d::fit(&[[0.0, 0.0]], &fixed(-0.1)).is_err());
    assert!(Kde2d::fit(&[[0.0, 0.0]], &KdeParams::default()).is_err());
    let kde = Kde2d::fit(&gaussian_points(100, [0.5, 0.5], 0.1, 8), &fixed(0.02)).unwrap();
    assert!(kde.table(1).is_err());
    let t = kde.table(33).unwrap();
    let back: DensityTable = serde_json::from_str(&serde_json::to_string(&t).unwrap()).unwrap();
    assert_eq!(t, back);
    let bad = r#"{"nodes":3,"bandwidth":0.1,"points":1,"values":[1.0,2.0]}"#;
    assert!(serde_json::from_str::<DensityTable>(bad).is_err());
    let bad = r#"{"points":[[0.5,0.5]],"bandwidth":0.0,"selection":[]}"#;
    assert!(serde_json::from_str::<Kde2d>(bad).is_err());
    let back: Kde2d = serde_json::from_str(&serde_json::to_string(&kde).unwrap()).unwrap();
    assert_eq!(kde, back);
}

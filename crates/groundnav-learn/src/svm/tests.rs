use super::*;

fn exact_params(c: f64) -> SvmParams {
    SvmParams {
        c,
        max_epochs: 100_000,
        tolerance: 1e-9,
        gap_tolerance: 0.0,
        standardize: false,
        ..SvmParams::default()
    }
}

/// Two Gaussian blobs in `dim` dimensions, centres at +-shift on every axis.
pub(crate) fn blobs(n: usize, dim: usize, shift: f64, seed: u64) -> (Vec<f32>, Vec<bool>) {
    let mut rng = Rng::new(seed);
    let mut rows = Vec::with_capacity(n * dim);
    let mut labels = Vec::with_capacity(n);
    for i in 0..n {
        let pos = i % 2 == 0;
        let c = if pos { shift } else { -shift };
        for _ in 0..dim {
            rows.push((c + rng.normal()) as f32);
        }
        labels.push(pos);
    }
    (rows, labels)
}

#[test]
fn two_points_without_bias_hand_solved() {
    // x = -1 (false), x = +1 (true): dual optimum alpha = 1/2 each, w = 1.
    let svm = LinearSvm::train(
        &[-1.0, 1.0],
        1,
        &[false, true],
        &SvmParams {
            bias_feature: 0.0,
            ..exact_params(10.0)
        },
    )
    .unwrap();
    assert!((svm.weights()[0] - 1.0).abs() < 1e-9);
    assert_eq!(svm.bias(), 0.0);
    // With C = 0.1 the alphas stop at the bound: w = 2 * 0.1 = 0.2.
    let svm = LinearSvm::train(
        &[-1.0, 1.0],
        1,
        &[false, true],
        &SvmParams {
            bias_feature: 0.0,
            ..exact_params(0.1)
        },
    )
    .unwrap();
    assert!((svm.weights()[0] - 0.2).abs() < 1e-12);
    assert_eq!(svm.report().bounded_support_vectors, 2);
}

#[test]
fn symmetric_separable_data_gives_the_known_max_margin_plane() {
    // Positives have x0 >= 1 (one at exactly (1, 0)); negatives are their mirror images.
    // The hard-margin solution is w = (1, 0), bias 0: half-margin 1.
    let pos = [
        [1.0f32, 0.0],
        [1.5, 2.0],
        [2.0, -1.0],
        [3.0, 0.5],
        [1.2, -2.5],
    ];
    let mut rows = Vec::new();
    let mut labels = Vec::new();
    for p in pos {
        rows.extend_from_slice(&p);
        labels.push(true);
        rows.extend_from_slice(&[-p[0], -p[1]]);
        labels.push(false);
    }
    let svm = LinearSvm::train(&rows, 2, &labels, &exact_params(1000.0)).unwrap();
    assert!((svm.weights()[0] - 1.0).abs() < 1e-6, "{:?}", svm.weights());
    assert!(svm.weights()[1].abs() < 1e-6);
    assert!(svm.bias().abs() < 1e-6);
    assert_eq!(svm.report().train_accuracy, 1.0);
}

#[test]
fn separates_separable_blobs_with_margin() {
    // Blobs at +-4 per axis in 5-D, clipped to be separable by the plane sum(x) = 0 with
    // margin: drop points with |sum x| < 2.
    let (raw, raw_labels) = blobs(2000, 5, 2.0, 1);
    let mut rows = Vec::new();
    let mut labels = Vec::new();
    for (r, &l) in raw.chunks_exact(5).zip(&raw_labels) {
        let s: f32 = r.iter().sum();
        if (s > 2.0 && l) || (s < -2.0 && !l) {
            rows.extend_from_slice(r);
            labels.push(l);
        }
    }
    let params = SvmParams {
        c: 1000.0,
        tolerance: 1e-6,
        gap_tolerance: 0.0,
        max_epochs: 20_000,
        ..SvmParams::default()
    };
    let svm = LinearSvm::train(&rows, 5, &labels, &params).unwrap();
    assert_eq!(svm.report().train_accuracy, 1.0);
    // Hard margin reached: every functional margin y f(x) >= 1 (up to the tolerance).
    let min_margin = rows
        .chunks_exact(5)
        .zip(&labels)
        .map(|(r, &l)| {
            let f = svm.decision(r).unwrap();
            if l { f } else { -f }
        })
        .fold(f64::INFINITY, f64::min);
    assert!(min_margin > 1.0 - 1e-4, "min margin {min_margin}");
    // No sample violates the margin, so the solution has no bounded support vectors.
    assert_eq!(svm.report().bounded_support_vectors, 0);
}

#[test]
fn duality_gap_closes_on_overlapping_data() {
    let (rows, labels) = blobs(3000, 8, 0.4, 2);
    for shrinking in [true, false] {
        let params = SvmParams {
            c: 0.5,
            tolerance: 1e-5,
            gap_tolerance: 0.0,
            max_epochs: 10_000,
            shrinking,
            ..SvmParams::default()
        };
        let svm = LinearSvm::train(&rows, 8, &labels, &params).unwrap();
        let r = svm.report();
        assert!(r.converged);
        let gap = r.primal_objective - r.dual_objective;
        assert!(gap >= -1e-9, "negative gap {gap}");
        assert!(
            gap / r.primal_objective < 1e-5,
            "relative gap {}",
            gap / r.primal_objective
        );
    }
}

#[test]
fn duality_gap_rule_stops_at_the_requested_gap() {
    // Large C on overlapping data: the projected-gradient rule is slow, the gap rule stops
    // as soon as the certified suboptimality is below 1e-3.
    let (rows, labels) = blobs(4000, 6, 0.3, 12);
    let params = SvmParams {
        c: 10.0,
        tolerance: 1e-6,
        gap_tolerance: 1e-3,
        max_epochs: 5000,
        ..SvmParams::default()
    };
    let svm = LinearSvm::train(&rows, 6, &labels, &params).unwrap();
    let r = svm.report();
    assert!(r.converged);
    assert_eq!(r.epochs % 5, 0, "stopped by the gap check");
    let gap = (r.primal_objective - r.dual_objective) / r.primal_objective;
    assert!((0.0..=1e-3).contains(&gap), "gap {gap}");
    // The exact optimum lies between dual and primal: compare with a tight solve.
    let tight = LinearSvm::train(
        &rows,
        6,
        &labels,
        &SvmParams {
            gap_tolerance: 1e-7,
            max_epochs: 100_000,
            ..params.clone()
        },
    )
    .unwrap();
    let opt = tight.report().primal_objective;
    assert!(r.primal_objective >= opt * (1.0 - 1e-6));
    assert!(r.primal_objective <= opt * (1.0 + 1e-3));
}

#[test]
fn matches_brute_force_primal_minimum_on_small_data() {
    // 12 overlapping 2-D samples; reference optimum by a long subgradient descent with
    // averaged iterates on the primal objective over (w0, w1, w_bias).
    let (rows, labels) = blobs(12, 2, 0.5, 3);
    let c = 0.7;
    let svm = LinearSvm::train(&rows, 2, &labels, &exact_params(c)).unwrap();
    let primal = |w: &[f64; 3]| {
        let mut v = 0.5 * (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
        for (r, &l) in rows.chunks_exact(2).zip(&labels) {
            let y = if l { 1.0 } else { -1.0 };
            let f = w[0] * r[0] as f64 + w[1] * r[1] as f64 + w[2];
            v += c * (1.0 - y * f).max(0.0);
        }
        v
    };
    let mut w = [0.0f64; 3];
    let mut best = f64::INFINITY;
    for t in 1..=400_000usize {
        let mut g = w;
        for (r, &l) in rows.chunks_exact(2).zip(&labels) {
            let y = if l { 1.0 } else { -1.0 };
            let f = w[0] * r[0] as f64 + w[1] * r[1] as f64 + w[2];
            if y * f < 1.0 {
                g[0] -= c * y * r[0] as f64;
                g[1] -= c * y * r[1] as f64;
                g[2] -= c * y;
            }
        }
        let step = 0.5 / (t as f64).sqrt();
        for k in 0..3 {
            w[k] -= step * g[k];
        }
        best = best.min(primal(&w));
    }
    let ours = svm.report().primal_objective;
    let ours_direct = primal(&[svm.weights()[0], svm.weights()[1], svm.bias()]);
    assert!((ours - ours_direct).abs() < 1e-9);
    assert!(ours <= best + 1e-9, "ours {ours} brute {best}");
    assert!(best - ours < 1e-3, "ours {ours} brute {best}");
}

#[test]
fn deterministic_for_a_seed() {
    let (rows, labels) = blobs(1000, 4, 0.5, 4);
    let p = SvmParams {
        seed: 42,
        ..SvmParams::default()
    };
    let a = LinearSvm::train(&rows, 4, &labels, &p).unwrap();
    let b = LinearSvm::train(&rows, 4, &labels, &p).unwrap();
    assert_eq!(a, b);
    let c = LinearSvm::train(
        &rows,
        4,
        &labels,
        &SvmParams {
            seed: 43,
            ..p.clone()
        },
    )
    .unwrap();
    assert_ne!(a.weights(), c.weights());
}

#[test]
fn folded_decision_equals_standardised_decision() {
    let (mut rows, labels) = blobs(500, 3, 0.7, 5);
    // Put the features on very different scales.
    for r in rows.chunks_exact_mut(3) {
        r[0] = r[0] * 100.0 + 50.0;
        r[2] *= 0.01;
    }
    let svm = LinearSvm::train(&rows, 3, &labels, &SvmParams::default()).unwrap();
    let mut z = [0.0f64; 3];
    for r in rows.chunks_exact(3).take(50) {
        svm.standardizer().transform_into(r, &mut z);
        let reference: f64 = svm
            .standardized_weights()
            .iter()
            .zip(&z)
            .map(|(w, v)| w * v)
            .sum::<f64>()
            + svm.standardized_bias();
        assert!((svm.decision(r).unwrap() - reference).abs() < 1e-9);
    }
}

#[test]
fn balanced_weights_raise_minority_recall() {
    // 10% positives, overlapping: balanced weighting must classify more positives right.
    let mut rng = Rng::new(9);
    let mut rows = Vec::new();
    let mut labels = Vec::new();
    for i in 0..2000 {
        let pos = i % 10 == 0;
        rows.push((if pos { 1.0 } else { -1.0 } + 1.5 * rng.normal()) as f32);
        labels.push(pos);
    }
    let recall = |cw| {
        let svm = LinearSvm::train(
            &rows,
            1,
            &labels,
            &SvmParams {
                class_weight: cw,
                ..SvmParams::default()
            },
        )
        .unwrap();
        let hits = rows
            .iter()
            .zip(&labels)
            .filter(|&(&x, &l)| l && svm.decision(&[x]).unwrap() > 0.0)
            .count();
        hits as f64 / 200.0
    };
    let uniform = recall(ClassWeight::Uniform);
    let balanced = recall(ClassWeight::Balanced);
    assert!(uniform < 0.2, "uniform recall {uniform}");
    assert!(balanced > 0.6, "balanced recall {balanced}");
}

#[test]
fn rejects_bad_input() {
    let p = SvmParams::default();
    assert!(matches!(
        LinearSvm::train(&[1.0, 2.0], 1, &[true, true], &p),
        Err(LearnError::SingleClass { .. })
    ));
    assert!(matches!(
        LinearSvm::train(&[1.0, 2.0], 1, &[true], &p),
        Err(LearnError::LabelCountMismatch { .. })
    ));
    assert!(matches!(
        LinearSvm::train(&[1.0, f32::INFINITY], 1, &[true, false], &p),
        Err(LearnError::NonFinite { row: 1, column: 0 })
    ));
    assert!(matches!(
        LinearSvm::train(
            &[1.0, 2.0],
            1,
            &[true, false],
            &SvmParams {
                c: 0.0,
                ..p.clone()
            }
        ),
        Err(LearnError::InvalidParameter { name: "c", .. })
    ));
    let svm = LinearSvm::train(&[1.0, 2.0], 1, &[true, false], &p).unwrap();
    assert!(matches!(
        svm.decision(&[1.0, 2.0]),
        Err(LearnError::DimensionMismatch {
            expected: 1,
            got: 2
        })
    ));
}

#[test]
fn json_round_trip_is_exact() {
    let (rows, labels) = blobs(300, 4, 0.5, 6);
    let svm = LinearSvm::train(&rows, 4, &labels, &SvmParams::default()).unwrap();
    let text = serde_json::to_string(&svm).unwrap();
    let back: LinearSvm = serde_json::from_str(&text).unwrap();
    assert_eq!(svm, back);
}

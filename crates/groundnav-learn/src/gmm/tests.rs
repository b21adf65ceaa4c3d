use super::factors::{cholesky, invert_lower};
use super::*;

/// Draws `n` points from a mixture given by its parameters (covariances via Cholesky).
fn sample(model: &Gmm, n: usize, seed: u64) -> Vec<f32> {
    let d = model.dim();
    let mut rng = Rng::new(seed);
    let mut out = Vec::with_capacity(n * d);
    let mut z = vec![0.0f64; d];
    for _ in 0..n {
        let u = rng.next_f64();
        let mut acc = 0.0;
        let mut c = model.components() - 1;
        for (i, &w) in model.weights().iter().enumerate() {
            acc += w;
            if u < acc {
                c = i;
                break;
            }
        }
        for v in z.iter_mut() {
            *v = rng.normal();
        }
        let l = &model.factors.chol[c * d * d..(c + 1) * d * d];
        let mu = model.mean(c).unwrap();
        for i in 0..d {
            let s: f64 = (0..=i).map(|j| l[i * d + j] * z[j]).sum();
            out.push((mu[i] + s) as f32);
        }
    }
    out
}

/// A random symmetric positive definite matrix A A^T + floor I.
fn random_spd(d: usize, scale: f64, floor: f64, rng: &mut Rng) -> Vec<f64> {
    let a: Vec<f64> = (0..d * d).map(|_| scale * rng.normal()).collect();
    let mut c = vec![0.0; d * d];
    for i in 0..d {
        for j in 0..d {
            c[i * d + j] = (0..d).map(|k| a[i * d + k] * a[j * d + k]).sum::<f64>();
        }
        c[i * d + i] += floor;
    }
    c
}

fn known_mixture(d: usize, k: usize, spread: f64, seed: u64) -> Gmm {
    let mut rng = Rng::new(seed);
    let raw: Vec<f64> = (0..k).map(|i| 1.0 + i as f64).collect();
    let total: f64 = raw.iter().sum();
    let weights = raw.iter().map(|w| w / total).collect();
    let means = (0..k * d).map(|_| spread * rng.normal()).collect();
    let covs = (0..k)
        .flat_map(|_| random_spd(d, 0.5, 0.3, &mut rng))
        .collect();
    Gmm::new(d, weights, means, covs).unwrap()
}

/// Reference log-density by Gauss–Jordan inverse and determinant, no Cholesky.
fn naive_log_density(model: &Gmm, x: &[f32]) -> f64 {
    let d = model.dim();
    let mut total = 0.0f64;
    let mut terms = Vec::new();
    for c in 0..model.components() {
        let mut a = model.covariance(c).unwrap().to_vec();
        let mut inv = vec![0.0; d * d];
        for i in 0..d {
            inv[i * d + i] = 1.0;
        }
        let mut det = 1.0;
        for col in 0..d {
            let piv = (col..d)
                .max_by(|&p, &q| a[p * d + col].abs().total_cmp(&a[q * d + col].abs()))
                .unwrap();
            if piv != col {
                for j in 0..d {
                    a.swap(piv * d + j, col * d + j);
                    inv.swap(piv * d + j, col * d + j);
                }
                det = -det;
            }
            let p = a[col * d + col];
            det *= p;
            for j in 0..d {
                a[col * d + j] /= p;
                inv[col * d + j] /= p;
            }
            for r in 0..d {
                if r != col {
                    let f = a[r * d + col];
                    for j in 0..d {
                        a[r * d + j] -= f * a[col * d + j];
                        inv[r * d + j] -= f * inv[col * d + j];
                    }
                }
            }
        }
        let mu = model.mean(c).unwrap();
        let diff: Vec<f64> = x.iter().zip(mu).map(|(&v, m)| v as f64 - m).collect();
        let mut q = 0.0;
        for i in 0..d {
            for j in 0..d {
                q += diff[i] * inv[i * d + j] * diff[j];
            }
        }
        let log_term = model.weights()[c].ln()
            - 0.5 * (d as f64) * (2.0 * std::f64::consts::PI).ln()
            - 0.5 * det.ln()
            - 0.5 * q;
        terms.push(log_term);
        total += log_term.exp();
    }
    if total > 1e-300 {
        total.ln()
    } else {
        let m = terms.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        m + terms.iter().map(|t| (t - m).exp()).sum::<f64>().ln()
    }
}

#[test]
fn cholesky_and_inverse_are_exact_on_a_known_matrix() {
    // A = L L^T with L = [[2, 0], [1, 3]]: A = [[4, 2], [2, 10]].
    let l = cholesky(&[4.0, 2.0, 2.0, 10.0], 2).unwrap();
    assert_eq!(l, vec![2.0, 0.0, 1.0, 3.0]);
    let inv = invert_lower(&l, 2);
    // L^-1 = [[1/2, 0], [-1/6, 1/3]].
    let want = [0.5, 0.0, -1.0 / 6.0, 1.0 / 3.0];
    for (a, b) in inv.iter().zip(want) {
        assert!((a - b).abs() < 1e-15);
    }
    assert!(cholesky(&[1.0, 2.0, 2.0, 1.0], 2).is_none());
}

#[test]
fn scoring_equals_the_naive_density() {
    let model = known_mixture(5, 4, 3.0, 1);
    let data = sample(&model, 5000, 2);
    let fast = model.score_all(&data).unwrap();
    for (p, &f) in data.chunks_exact(5).zip(&fast) {
        let naive = naive_log_density(&model, p);
        let exact = model.log_likelihood(p).unwrap();
        assert!((exact - naive).abs() < 1e-9, "{exact} vs {naive}");
        assert!((f as f64 - naive).abs() < 2e-4, "{f} vs {naive}");
    }
    // Far from every component (log-density around -1e4): relative error stays small.
    let far = [60.0f32, -55.0, 70.0, 40.0, -80.0];
    let naive = naive_log_density(&model, &far);
    let f = model.score_all(&far).unwrap()[0] as f64;
    assert!(naive < -1000.0);
    assert!(((f - naive) / naive).abs() < 1e-5, "{f} vs {naive}");
    let exact = model.log_likelihood(&far).unwrap();
    assert!(((exact - naive) / naive).abs() < 1e-12);
}

#[test]
fn score_handles_partial_blocks_and_chunks() {
    let model = known_mixture(3, 2, 2.0, 3);
    for n in [1usize, 7, 8, 9, 4095, 4097, 9000] {
        let data = sample(&model, n, n as u64);
        let fast = model.score_all(&data).unwrap();
        assert_eq!(fast.len(), n);
        for (p, &f) in data.chunks_exact(3).zip(&fast) {
            let exact = model.log_likelihood(p).unwrap();
            assert!((f as f64 - exact).abs() < 1e-4);
        }
    }
    let mut out = vec![0.0f32; 2];
    assert!(model.score_into(&[0.0; 9], &mut out).is_err());
    assert!(model.score_all(&[0.0; 4]).is_err());
}

#[test]
fn recovers_known_mixture_parameters() {
    // 3 well-separated components in 5-D (RGBXY-like), weights 1/6, 2/6, 3/6.
    let truth = known_mixture(5, 3, 4.0, 4);
    let data = sample(&truth, 60_000, 5);
    let params = GmmParams {
        components: 3,
        iterations: 100,
        max_fit_points: 60_000,
        kmeans_iterations: 5,
        seed: 6,
        ..GmmParams::default()
    };
    let fit = Gmm::fit(&data, 5, &params, None).unwrap();
    let m = &fit.model;
    assert_eq!(fit.fit_points, 60_000);
    for c in 0..3 {
        let mu = truth.mean(c).unwrap();
        // Match by nearest fitted mean.
        let f = (0..3)
            .min_by(|&a, &b| {
                let da = squared_distance_f64(m.mean(a).unwrap(), mu);
                let db = squared_distance_f64(m.mean(b).unwrap(), mu);
                da.total_cmp(&db)
            })
            .unwrap();
        for (a, b) in m.mean(f).unwrap().iter().zip(mu) {
            assert!((a - b).abs() < 0.05, "component {c} mean {a} vs {b}");
        }
        assert!((m.weights()[f] - truth.weights()[c]).abs() < 0.01);
        for (a, b) in m
            .covariance(f)
            .unwrap()
            .iter()
            .zip(truth.covariance(c).unwrap())
        {
            assert!((a - b).abs() < 0.1, "component {c} covariance {a} vs {b}");
        }
    }
}

fn squared_distance_f64(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

#[test]
fn log_likelihood_never_decreases() {
    // Overlapping components, so EM needs many iterations.
    let truth = known_mixture(5, 4, 1.0, 7);
    let data = sample(&truth, 8000, 8);
    let params = GmmParams {
        components: 4,
        iterations: 60,
        kmeans_iterations: 0,
        ..GmmParams::default()
    };
    let fit = Gmm::fit(&data, 5, &params, None).unwrap();
    let t = &fit.log_likelihood;
    assert_eq!(t.len(), 61);
    for w in t.windows(2) {
        assert!(w[1] >= w[0] - 1e-6, "decrease {} -> {}", w[0], w[1]);
    }
    assert!(t[60] > t[0] + 0.01);
    // The last entry is the returned model's mean log-likelihood on the fit points.
    let exact: f64 = data
        .chunks_exact(5)
        .map(|p| fit.model.log_likelihood(p).unwrap())
        .sum::<f64>()
        / 8000.0;
    assert!((t[60] - exact).abs() < 1e-5, "{} vs {exact}", t[60]);
}

#[test]
fn large_offsets_do_not_hurt_precision() {
    // Pixel-like coordinates: a component at (400, 300) with sd 2. The fit centres data.
    let truth = Gmm::new(2, vec![1.0], vec![400.0, 300.0], vec![4.0, 1.0, 1.0, 2.0]).unwrap();
    let data = sample(&truth, 20_000, 9);
    let params = GmmParams {
        components: 1,
        iterations: 3,
        ..GmmParams::default()
    };
    let m = Gmm::fit(&data, 2, &params, None).unwrap().model;
    let cov = m.covariance(0).unwrap();
    assert!((cov[0] - 4.0).abs() < 0.15 && (cov[1] - 1.0).abs() < 0.1);
    assert!((cov[3] - 2.0).abs() < 0.08);
    let p = [401.0f32, 299.5];
    let f = m.score_all(&p).unwrap()[0] as f64;
    assert!((f - m.log_likelihood(&p).unwrap()).abs() < 1e-4);
}

#[test]
fn warm_start_continues_from_the_given_model() {
    let truth = known_mixture(5, 3, 4.0, 10);
    let data = sample(&truth, 20_000, 11);
    let params = GmmParams {
        components: 3,
        iterations: 0,
        ..GmmParams::default()
    };
    // Zero iterations from a warm start return the warm model itself (up to rounding of
    // the centring).
    let fit = Gmm::fit(&data, 5, &params, Some(&truth)).unwrap();
    for (a, b) in fit.model.parts.means.iter().zip(&truth.parts.means) {
        assert!((a - b).abs() < 1e-9);
    }
    // From the truth, a couple of iterations already reach the maximum-likelihood fit.
    let warm = Gmm::fit(
        &data,
        5,
        &GmmParams {
            iterations: 3,
            ..params.clone()
        },
        Some(&truth),
    )
    .unwrap();
    let cold = Gmm::fit(
        &data,
        5,
        &GmmParams {
            iterations: 100,
            kmeans_iterations: 5,
            ..params.clone()
        },
        None,
    )
    .unwrap();
    let (w, c) = (warm.log_likelihood[3], cold.log_likelihood[100]);
    assert!((w - c).abs() < 1e-3, "warm {w} cold {c}");
    assert!(matches!(
        Gmm::fit(&data[..20_000 * 4], 4, &params, Some(&truth)),
        Err(LearnError::WarmStartMismatch { .. })
    ));
}

#[test]
fn subsampling_and_determinism() {
    let truth = known_mixture(5, 5, 3.0, 12);
    let data = sample(&truth, 50_000, 13);
    let params = GmmParams::default();
    let a = Gmm::fit(&data, 5, &params, None).unwrap();
    let b = Gmm::fit(&data, 5, &params, None).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.fit_points, 20_000);
    assert_eq!(a.log_likelihood.len(), 11);
}

#[test]
fn stratified_sample_takes_one_point_per_stratum() {
    let mut rng = Rng::new(5);
    let s = stratified_sample(1000, 300, &mut rng);
    assert_eq!(s.len(), 300);
    for (k, &i) in s.iter().enumerate() {
        assert!((k * 1000 / 300..(k + 1) * 1000 / 300).contains(&i));
    }
    // Each position of a stratum is equally likely: stratum [0, 3) over many draws.
    let mut counts = [0usize; 3];
    for _ in 0..30_000 {
        counts[stratified_sample(9, 3, &mut rng)[0]] += 1;
    }
    for c in counts {
        assert!((c as i64 - 10_000).abs() < 400, "{counts:?}");
    }
}

#[test]
fn degenerate_data_stays_finite() {
    // All points identical: covariances are just the regularisation.
    let data = vec![1.5f32; 3 * 100];
    let params = GmmParams {
        components: 2,
        iterations: 5,
        ..GmmParams::default()
    };
    let fit = Gmm::fit(&data, 3, &params, None).unwrap();
    let s = fit.model.score_all(&data).unwrap();
    assert!(s.iter().all(|v| v.is_finite()));
    assert!(fit.log_likelihood.iter().all(|v| v.is_finite()));
    // Even without regularisation, jitter keeps the covariances positive definite.
    let fit = Gmm::fit(
        &data,
        3,
        &GmmParams {
            reg_covar: 0.0,
            ..params
        },
        None,
    )
    .unwrap();
    assert!(
        fit.model
            .log_likelihood(&[1.5, 1.5, 1.5])
            .unwrap()
            .is_finite()
    );
}

#[test]
fn json_round_trip_is_exact_and_validated() {
    let truth = known_mixture(5, 5, 3.0, 14);
    let data = sample(&truth, 5000, 15);
    let model = Gmm::fit(&data, 5, &GmmParams::default(), None)
        .unwrap()
        .model;
    let text = serde_json::to_string(&model).unwrap();
    let back: Gmm = serde_json::from_str(&text).unwrap();
    assert_eq!(model, back);
    let bad = r#"{"dim":1,"weights":[1.0],"means":[0.0],"covariances":[-1.0]}"#;
    assert!(serde_json::from_str::<Gmm>(bad).is_err());
    let bad = r#"{"dim":2,"weights":[1.0],"means":[0.0],"covariances":[1.0]}"#;
    assert!(serde_json::from_str::<Gmm>(bad).is_err());
}

#[test]
fn rejects_bad_input() {
    let p = GmmParams::default();
    assert!(matches!(
        Gmm::fit(&[0.0; 8], 2, &p, None),
        Err(LearnError::TooFewSamples { .. })
    ));
    assert!(Gmm::fit(&[0.0; 7], 2, &p, None).is_err());
    assert!(Gmm::fit(&[f32::NAN; 20], 2, &p, None).is_err());
    assert!(
        Gmm::fit(
            &[0.0; 20],
            2,
            &GmmParams {
                components: 0,
                ..p.clone()
            },
            None
        )
        .is_err()
    );
    assert!(Gmm::new(1, vec![0.5], vec![0.0], vec![1.0]).is_err());
    assert!(Gmm::new(1, vec![1.0], vec![0.0], vec![0.0]).is_err());
    let m = Gmm::new(1, vec![1.0], vec![0.0], vec![1.0]).unwrap();
    assert!(m.log_likelihood(&[0.0, 1.0]).is_err());
    // N(0, 1) at 0: -ln(2 pi)/2.
    let v = m.log_likelihood(&[0.0]).unwrap();
    assert!((v + 0.5 * (2.0 * std::f64::consts::PI).ln()).abs() < 1e-15);
}

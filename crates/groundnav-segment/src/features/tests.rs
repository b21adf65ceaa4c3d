use super::*;
use image::Rgb;

fn close(a: f32, b: f64, tol: f64) -> bool {
    (a as f64 - b).abs() <= tol
}

#[test]
fn colour_rows_equal_grey_and_hsv_in_both_variants() {
    // Every red and green level, blue in steps of 3: 256 rows of 256 x 86 pixels.
    for r in 0..=255u8 {
        let rgb: Vec<u8> = (0..=255u8)
            .flat_map(|g| (0..=255u8).step_by(3).flat_map(move |b| [r, g, b]))
            .collect();
        let n = rgb.len() / 3;
        let (mut ga, mut ha) = (vec![0f32; n], vec![[0f32; 3]; n]);
        let (mut gb, mut hb) = (vec![0f32; n], vec![[0f32; 3]; n]);
        colour_row(&rgb, &mut ga, &mut ha);
        colour_row_body(&rgb, &mut gb, &mut hb);
        for (k, p) in rgb.chunks_exact(3).enumerate() {
            let want = hsv(
                p[0] as f32 / 255.0,
                p[1] as f32 / 255.0,
                p[2] as f32 / 255.0,
            );
            assert_eq!(ga[k].to_bits(), grey(p[0], p[1], p[2]).to_bits());
            assert_eq!(ha[k].map(f32::to_bits), want.map(f32::to_bits), "{p:?}");
        }
        assert_eq!((ga, ha), (gb, hb));
    }
}

#[test]
fn known_colours_give_exact_means() {
    // Left half label 0: columns alternate (255,0,0) and (0,0,255); right half label 1:
    // flat (10, 200, 30).
    let (w, h) = (40u32, 20u32);
    let img = RgbImage::from_fn(w, h, |x, _| {
        if x < 20 {
            if x % 2 == 0 {
                Rgb([255, 0, 0])
            } else {
                Rgb([0, 0, 255])
            }
        } else {
            Rgb([10, 200, 30])
        }
    });
    let labels = (0..w * h).map(|i| u32::from(i % w >= 20)).collect();
    let sp = Superpixels::from_labels(w, h, labels).unwrap();
    let f = compute_features(&img, &sp).unwrap();
    let a = f.row(0);
    assert!(close(a[0], 0.5, 1e-6) && close(a[1], 0.0, 1e-6) && close(a[2], 0.5, 1e-6));
    // HSV: red (0, 1, 1) and blue (2/3, 1, 1): mean hue 1/3.
    assert!(close(a[3], 1.0 / 3.0, 1e-6) && close(a[4], 1.0, 1e-6) && close(a[5], 1.0, 1e-6));
    let b = f.row(1);
    assert!(close(b[0], 10.0 / 255.0, 1e-6));
    assert!(close(b[1], 200.0 / 255.0, 1e-6));
    assert!(close(b[2], 30.0 / 255.0, 1e-6));
    // HSV of (10, 200, 30): max G, delta 190: hue = ((30-10)/190 + 2)/6.
    let hue = ((30.0 - 10.0) / 190.0 + 2.0) / 6.0;
    assert!(close(b[3], hue, 1e-6), "{} vs {hue}", b[3]);
    assert!(close(b[4], 190.0 / 200.0, 1e-6) && close(b[5], 200.0 / 255.0, 1e-6));
}

#[test]
fn histograms_and_entropies_of_known_distributions() {
    // One superpixel of 5 grey levels, one in the middle of each fifth, equally often:
    // 5-bin histogram uniform (entropy ln 5). 3-bin: levels 0.1, 0.3 -> bin 0; 0.5 -> 1;
    // 0.7, 0.9 -> 2, so (0.4, 0.2, 0.4).
    let levels = [25u8, 76, 128, 179, 230];
    let img = RgbImage::from_fn(50, 10, |x, _| {
        let v = levels[x as usize % 5];
        Rgb([v, v, v])
    });
    let sp = Superpixels::from_labels(50, 10, vec![0; 500]).unwrap();
    let f = compute_features(&img, &sp).unwrap();
    let r = f.row(0);
    for i in 0..5 {
        assert!(close(r[index::HIST5 + i], 0.2, 1e-6));
    }
    assert!(close(r[index::ENTROPY5], 5f64.ln(), 1e-5));
    assert!(close(r[index::HIST3], 0.4, 1e-6));
    assert!(close(r[index::HIST3 + 1], 0.2, 1e-6));
    assert!(close(r[index::HIST3 + 2], 0.4, 1e-6));
    let e3 = -(2.0 * 0.4 * 0.4f64.ln() + 0.2 * 0.2f64.ln());
    assert!(close(r[index::ENTROPY3], e3, 1e-5));
    // A flat superpixel: one bin, entropy 0.
    let flat = RgbImage::from_pixel(8, 8, Rgb([255, 255, 255]));
    let sp = Superpixels::from_labels(8, 8, vec![0; 64]).unwrap();
    let r = *compute_features(&flat, &sp).unwrap().row(0);
    assert!(close(r[index::HIST5 + 4], 1.0, 0.0) && r[index::ENTROPY5] == 0.0);
    assert!(close(r[index::HIST3 + 2], 1.0, 0.0) && r[index::ENTROPY3] == 0.0);
}

#[test]
fn positions_percentiles_count_and_shape() {
    // Label 1 is the rectangle x in 10..30, y in 5..45 of a 100x50 frame.
    let (w, h) = (100u32, 50u32);
    let labels = (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            u32::from((10..30).contains(&x) && (5..45).contains(&y))
        })
        .collect();
    let sp = Superpixels::from_labels(w, h, labels).unwrap();
    let img = RgbImage::new(w, h);
    let f = compute_features(&img, &sp).unwrap();
    let r = f.row(1);
    let nx = |x: f64| (x + 0.5) / 100.0;
    let ny = |y: f64| (y + 0.5) / 50.0;
    // x values 10..=29 each 40 times: n = 800; numpy percentile at q: pos = q * 799.
    let pct = |lo: f64, reps: f64, n: f64, q: f64| {
        let pos = q * (n - 1.0);
        let a = lo + (pos / reps).floor();
        let b = lo + ((pos.floor() + 1.0) / reps).floor();
        a + (pos - pos.floor()) * (b - a)
    };
    assert!(close(r[index::MEAN_POS], nx(19.5), 1e-6));
    assert!(close(r[index::MEAN_POS + 1], ny(24.5), 1e-6));
    for (base, q) in [
        (index::P10_POS, 0.1),
        (index::P50_POS, 0.5),
        (index::P90_POS, 0.9),
    ] {
        let px = pct(10.0, 40.0, 800.0, q);
        let py = pct(5.0, 20.0, 800.0, q);
        assert!(
            close(r[base], nx(px), 1e-6),
            "x q{q}: {} vs {}",
            r[base],
            nx(px)
        );
        assert!(close(r[base + 1], ny(py), 1e-6), "y q{q}");
    }
    assert!(close(r[index::PIXEL_COUNT], 800.0 / 5000.0, 1e-7));
    assert!(close(
        r[index::HEIGHT_MINUS_WIDTH],
        (40.0 - 20.0) / 50.0,
        1e-7
    ));
    // Sanity of numpy's rule on a tiny case: values [3, 4, 5, 6], q = 0.5 -> 4.5.
    assert_eq!(hist_quantile(&[1, 1, 1, 1], 3, 0.5), 4.5);
    assert!((hist_quantile(&[1, 1, 1, 1], 3, 0.1) - 3.3).abs() < 1e-12);
}

#[test]
fn grating_answers_most_in_its_orientation() {
    // For each orientation theta_k and both sizes, a grating along theta_k with the
    // filter's wavelength gives the largest mean response in filter (size, k).
    let (w, h) = (160u32, 160u32);
    let sp = Superpixels::from_labels(w, h, vec![0; (w * h) as usize]).unwrap();
    for (size, wavelength) in [(0usize, 8.0f32), (1, 16.0)] {
        for k in 0..GABOR_ORIENTATIONS {
            let theta = crate::gabor::orientation(k, GABOR_ORIENTATIONS);
            let img = RgbImage::from_fn(w, h, |x, y| {
                let phase = 2.0 * std::f32::consts::PI / wavelength
                    * (x as f32 * theta.cos() + y as f32 * theta.sin());
                let v = (127.5 + 100.0 * phase.cos()).round() as u8;
                Rgb([v, v, v])
            });
            let f = compute_features(&img, &sp).unwrap();
            let g = &f.row(0)[index::GABOR..index::GABOR + 12];
            let best = (0..12).max_by(|&a, &b| g[a].total_cmp(&g[b])).unwrap();
            assert_eq!(best, size * 6 + k, "size {size}, orientation {k}: {g:?}");
            let r = f.row(0);
            assert!(close(r[index::GABOR_MAX], g[best] as f64, 1e-7));
        }
    }
}

/// The features are the same bits whatever the number of threads: the per-band sums are
/// merged in a fixed order. A noisy 320 x 240 frame with 4 x 3 square superpixels, on one
/// thread and on three.
#[test]
fn features_do_not_depend_on_the_number_of_threads() {
    let (w, h) = (320u32, 240u32);
    let mut state = 12345u32;
    let img = RgbImage::from_fn(w, h, |x, y| {
        state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        let noise = (state >> 24) as u8 / 4;
        Rgb([
            (x / 2) as u8 / 2 + noise,
            (y / 2) as u8 + noise,
            ((x + y) / 4) as u8 + noise,
        ])
    });
    let labels = (0..w * h)
        .map(|i| (i % w) / 80 + 4 * ((i / w) / 80))
        .collect();
    let sp = Superpixels::from_labels(w, h, labels).unwrap();
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| compute_features(&img, &sp).unwrap())
    };
    let bits =
        |f: &Features| -> Vec<u32> { f.rows().iter().flatten().map(|v| v.to_bits()).collect() };
    let one = on(1);
    assert_eq!(one.len(), 12);
    assert_eq!(bits(&one), bits(&on(3)));
}

#[test]
fn size_mismatch_is_an_error() {
    let img = RgbImage::new(10, 10);
    let sp = Superpixels::from_labels(10, 5, vec![0; 50]).unwrap();
    assert!(matches!(
        compute_features(&img, &sp),
        Err(SegmentError::SizeMismatch { .. })
    ));
}

use super::*;
use crate::error::SegmentError;
use crate::features::compute_features;
use image::Rgb;

fn ln1(c: u8) -> f64 {
    (c as f64 + 1.0).ln()
}

/// Log-chromaticity `(u, v)` and log-brightness `L` of one colour.
fn uvl(p: [u8; 3]) -> [f64; 3] {
    let (r, g, b) = (ln1(p[0]), ln1(p[1]), ln1(p[2]));
    [r - g, b - g, (r + g + b) / 3.0]
}

/// A square grid of `cell x cell` superpixels over a `w x h` image.
fn grid(w: u32, h: u32, cell: u32) -> Superpixels {
    let across = w.div_ceil(cell);
    let labels = (0..w * h)
        .map(|i| (i / w / cell) * across + (i % w) / cell)
        .collect();
    Superpixels::from_labels(w, h, labels).unwrap()
}

/// 8x8 blocks alternating dark (about 60) and bright (about 180), each tinted by its own
/// colour offset of up to ±20 per channel: strong edges, colour texture inside a superpixel.
fn tinted_blocks(w: u32, h: u32) -> RgbImage {
    RgbImage::from_fn(w, h, |x, y| {
        let (bx, by) = (x / 8, y / 8);
        let base = if (bx + by) % 2 == 0 { 60i32 } else { 180 };
        let hash = (bx * 73 + by * 151 + 17) % 41;
        let tint = [
            hash as i32 - 20,
            (hash * 7 % 41) as i32 - 20,
            (hash * 13 % 41) as i32 - 20,
        ];
        Rgb(tint.map(|t| (base + t) as u8))
    })
}

/// The image with its channels multiplied by `gain` (rounded, below 255 for the test images).
fn with_gain(img: &RgbImage, gain: [f64; 3]) -> RgbImage {
    RgbImage::from_fn(img.width(), img.height(), |x, y| {
        let p = img.get_pixel(x, y).0;
        Rgb(std::array::from_fn(|c| {
            let v = (p[c] as f64 * gain[c]).round();
            assert!(v < 255.0, "the gain clips");
            v as u8
        }))
    })
}

#[test]
fn a_cast_and_an_exposure_change_leave_the_features_unchanged() {
    let img = tinted_blocks(96, 64);
    let sp = grid(96, 64, 16);
    // A pink no-infrared-filter cast (red up, green down) with an exposure error on top.
    let cast = with_gain(&img, [1.25 * 0.9, 0.8 * 0.9, 1.1 * 0.9]);
    let a = invariant_features(&img, &sp).unwrap();
    let b = invariant_features(&cast, &sp).unwrap();
    for (ra, rb) in a.iter().zip(&b) {
        // Colour, brightness and spread: within the rounding to 8 bits and the +1 of ln(c + 1).
        for (k, (x, y)) in ra.iter().zip(rb).take(8).enumerate() {
            assert!((x - y).abs() < 0.02, "feature {k}: {ra:?} vs {rb:?}");
        }
        // Edges: the steps (about ln 3) are far from the threshold, so the same pixels.
        for k in [8, 10, 11, 12, 13] {
            assert_eq!(ra[k], rb[k], "feature {k}");
        }
        assert!((ra[9] - rb[9]).abs() < 0.02);
    }
    // The absolute colour of the report's features does move: the test has teeth.
    let fa = compute_features(&img, &sp).unwrap();
    let fb = compute_features(&cast, &sp).unwrap();
    assert!((fa.row(0)[0] - fb.row(0)[0]).abs() > 0.02);
    assert!((fa.row(0)[1] - fb.row(0)[1]).abs() > 0.02);
}

#[test]
fn a_vertical_step_of_known_contrast_gives_its_edge_density() {
    // Left half grey 100, right half grey 200, one superpixel: the gradient is
    // (ln 201 - ln 101) / 2 at columns 19 and 20 of every row and zero elsewhere.
    let (w, h) = (40u32, 20u32);
    let img = RgbImage::from_fn(
        w,
        h,
        |x, _| if x < 20 { Rgb([100; 3]) } else { Rgb([200; 3]) },
    );
    let sp = Superpixels::from_labels(w, h, vec![0; (w * h) as usize]).unwrap();
    let f = invariant_features(&img, &sp).unwrap()[0];
    let step = (ln1(200) - ln1(100)) / 2.0;
    assert!((f[8] as f64 - 2.0 * 20.0 / 800.0).abs() < 1e-7, "{}", f[8]);
    assert!((f[9] as f64 - 40.0 * step / 800.0).abs() < 1e-6, "{}", f[9]);
    assert_eq!(&f[10..14], &[1.0, 0.0, 0.0, 0.0]);
    // Brightness spread: half at ln 101, half at ln 201: standard deviation half the step.
    assert!((f[7] as f64 - (ln1(200) - ln1(100)) / 2.0).abs() < 1e-5);
    // Grey has no chromaticity: zero colour features and spread.
    for k in [0, 1, 3, 4, 6] {
        assert!(f[k].abs() < 1e-6, "feature {k} = {}", f[k]);
    }
}

#[test]
fn a_step_below_the_threshold_is_no_edge_and_orientations_are_binned() {
    let (w, h) = (40u32, 40u32);
    let one = Superpixels::from_labels(w, h, vec![0; (w * h) as usize]).unwrap();
    // 100 -> 108: (ln 109 - ln 101) / 2 = 0.038 < 0.05.
    let faint = RgbImage::from_fn(
        w,
        h,
        |x, _| if x < 20 { Rgb([100; 3]) } else { Rgb([108; 3]) },
    );
    let f = invariant_features(&faint, &one).unwrap()[0];
    assert_eq!(&f[8..9], &[0.0]);
    assert_eq!(&f[10..14], &[0.0; 4]);
    // A horizontal step (brightness changes along y): all edge pixels in the 90° bin.
    let horizontal = RgbImage::from_fn(
        w,
        h,
        |_, y| if y < 20 { Rgb([50; 3]) } else { Rgb([150; 3]) },
    );
    let f = invariant_features(&horizontal, &one).unwrap()[0];
    assert_eq!(&f[10..14], &[0.0, 0.0, 1.0, 0.0]);
    assert!((f[8] - 80.0 / 1600.0).abs() < 1e-7);
    // Diagonal steps, scored on the interior (label 0: x, y in 2..38, 36 x 36 pixels) so
    // that no one-sided border difference enters. Bright where x + y > 40: the gradient
    // points along (1, 1), the 45° bin; the edge pixels are the diagonals x + y = 40 (x in
    // 3..=37) and x + y = 41 (x in 4..=37): 35 + 34.
    let inside = |i: u32| !(2..38).contains(&(i % w)) || !(2..38).contains(&(i / w));
    let ring =
        Superpixels::from_labels(w, h, (0..w * h).map(|i| u32::from(inside(i))).collect()).unwrap();
    let diagonal = RgbImage::from_fn(w, h, |x, y| {
        if x + y > 40 {
            Rgb([150; 3])
        } else {
            Rgb([50; 3])
        }
    });
    let f = invariant_features(&diagonal, &ring).unwrap()[0];
    assert_eq!(&f[10..14], &[0.0, 1.0, 0.0, 0.0]);
    assert!((f[8] - 69.0 / 1296.0).abs() < 1e-7, "{}", f[8]);
    // The other diagonal (bright where x > y): brightness grows with x, falls with y: 135°.
    let anti = RgbImage::from_fn(
        w,
        h,
        |x, y| if x > y { Rgb([150; 3]) } else { Rgb([50; 3]) },
    );
    let f = invariant_features(&anti, &ring).unwrap()[0];
    assert_eq!(&f[10..14], &[0.0, 0.0, 0.0, 1.0]);
}

#[test]
fn colour_is_measured_against_the_image_and_the_near_floor() {
    // Top half colour A, bottom half colour B; superpixels = the two halves. The image mean
    // is the average of A and B; the reference region (bottom fifth) is all B.
    let (w, h) = (40u32, 40u32);
    let (ca, cb) = ([180u8, 90, 60], [70u8, 110, 150]);
    let img = RgbImage::from_fn(w, h, |_, y| if y < 20 { Rgb(ca) } else { Rgb(cb) });
    let labels = (0..w * h).map(|i| u32::from(i / w >= 20)).collect();
    let sp = Superpixels::from_labels(w, h, labels).unwrap();
    let f = invariant_features(&img, &sp).unwrap();
    let (a, b) = (uvl(ca), uvl(cb));
    for (k, (a, b)) in a.into_iter().zip(b).enumerate() {
        let mean = (a + b) / 2.0;
        assert!((f[0][k] as f64 - (a - mean)).abs() < 1e-5, "gw {k}");
        assert!((f[1][k] as f64 - (b - mean)).abs() < 1e-5, "gw {k}");
        assert!((f[0][3 + k] as f64 - (a - b)).abs() < 1e-5, "ref {k}");
        assert!(f[1][3 + k].abs() < 1e-5, "ref {k}");
    }
    assert_eq!(reference_region(40, 40), (10..30, 32..40));
    // At least one row: a 4x4 image's region is its last row's middle columns.
    assert_eq!(reference_region(4, 4), (1..3, 3..4));
}

#[test]
fn a_label_map_of_another_size_is_an_error() {
    let img = RgbImage::new(16, 16);
    let sp = Superpixels::from_labels(8, 8, vec![0; 64]).unwrap();
    assert!(matches!(
        invariant_features(&img, &sp),
        Err(SegmentError::SizeMismatch { .. })
    ));
}

use super::*;
use image::Rgb;

fn rectangles(w: u32, h: u32, xs: &[u32], ys: &[u32]) -> (RgbImage, Vec<u32>) {
    // Flat coloured rectangles between the cut positions xs (columns) and ys (rows).
    let palette = [
        [200u8, 30, 30],
        [30, 180, 40],
        [40, 60, 210],
        [230, 220, 40],
        [20, 20, 20],
        [240, 240, 240],
        [160, 40, 200],
        [40, 200, 200],
        [120, 90, 40],
    ];
    let mut img = RgbImage::new(w, h);
    let mut region = vec![0u32; (w * h) as usize];
    for y in 0..h {
        for x in 0..w {
            let i = xs.iter().filter(|&&c| x >= c).count();
            let j = ys.iter().filter(|&&c| y >= c).count();
            let r = (j * (xs.len() + 1) + i) as u32;
            img.put_pixel(x, y, Rgb(palette[r as usize % palette.len()]));
            region[(y * w + x) as usize] = r;
        }
    }
    (img, region)
}

fn noisy_scene(w: u32, h: u32) -> RgbImage {
    // Smooth gradients plus deterministic texture: no structure SLIC could exploit.
    let mut img = RgbImage::new(w, h);
    let mut state = 0x2545_f491u32;
    for y in 0..h {
        for x in 0..w {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            let n = (state % 40) as i32 - 20;
            let r = (x * 255 / w) as i32 + n;
            let g = (y * 255 / h) as i32 - n;
            let b = (((x + y) * 3) % 256) as i32;
            img.put_pixel(
                x,
                y,
                Rgb([
                    r.clamp(0, 255) as u8,
                    g.clamp(0, 255) as u8,
                    b.clamp(0, 255) as u8,
                ]),
            );
        }
    }
    img
}

fn assert_connected_and_dense(sp: &Superpixels) {
    let per = sp.components_per_label();
    assert!(
        per.iter().all(|&c| c == 1),
        "a label has {:?} components",
        per.iter().max()
    );
    assert!(sp.sizes().iter().all(|&s| s > 0));
}

#[test]
fn every_label_is_one_region_and_count_is_near_target() {
    for downsample in [1, 2] {
        let img = noisy_scene(320, 240);
        let p = SlicParams {
            downsample,
            ..SlicParams::default()
        };
        let sp = slic(&img, &p).unwrap();
        assert_connected_and_dense(&sp);
        let n = sp.count();
        assert!(
            (240..=360).contains(&n),
            "downsample {downsample}: {n} superpixels"
        );
    }
}

#[test]
fn superpixels_never_straddle_flat_rectangle_borders() {
    // Full-resolution clustering without blur: every superpixel lies inside one rectangle.
    let (img, region) = rectangles(200, 150, &[57, 131], &[41, 99]);
    let p = SlicParams {
        segments: 60,
        sigma_px: 0.0,
        downsample: 1,
        ..SlicParams::default()
    };
    let sp = slic(&img, &p).unwrap();
    assert_connected_and_dense(&sp);
    let mut owner = vec![u32::MAX; sp.count()];
    for (i, &l) in sp.labels().iter().enumerate() {
        if owner[l as usize] == u32::MAX {
            owner[l as usize] = region[i];
        }
        assert_eq!(
            owner[l as usize], region[i],
            "superpixel {l} straddles a border"
        );
    }
    // And with the default half-resolution clustering, when the borders fall on even
    // coordinates (on the working grid), the same holds.
    let (img, region) = rectangles(200, 150, &[56, 130], &[40, 98]);
    let p = SlicParams {
        segments: 60,
        sigma_px: 0.0,
        ..SlicParams::default()
    };
    let sp = slic(&img, &p).unwrap();
    let mut owner = vec![u32::MAX; sp.count()];
    for (i, &l) in sp.labels().iter().enumerate() {
        if owner[l as usize] == u32::MAX {
            owner[l as usize] = region[i];
        }
        assert_eq!(
            owner[l as usize], region[i],
            "superpixel {l} straddles a border"
        );
    }
}

#[test]
fn blurred_rectangles_keep_boundary_recall() {
    // With the faithful sigma-8 blur, borders are ramps 16 px wide; superpixels still
    // follow them: at most 3 % of pixels lie in a superpixel whose majority is another
    // rectangle.
    let (img, region) = rectangles(320, 240, &[97, 211], &[71, 163]);
    let sp = slic(&img, &SlicParams::default()).unwrap();
    assert_connected_and_dense(&sp);
    let mut votes = vec![[0u32; 9]; sp.count()];
    for (i, &l) in sp.labels().iter().enumerate() {
        votes[l as usize][region[i] as usize] += 1;
    }
    let wrong: u32 = votes
        .iter()
        .map(|v| v.iter().sum::<u32>() - v.iter().max().unwrap())
        .sum();
    let share = wrong as f64 / sp.labels().len() as f64;
    assert!(share < 0.03, "{share}");
}

#[test]
fn rendered_frames_give_connected_labels_near_the_target_count() {
    // Photo-like simulator frames (textured floors, furniture, lamps, noise): five scenes of
    // seed 2.
    let k = groundnav_core::camera::Intrinsics::raspberry_pi_640x480();
    for index in 0..5 {
        let scene = groundnav_sim::scene::generate_scene_for(
            2,
            index,
            &k,
            groundnav_sim::scene::View::IntoRoom,
        );
        let sp = slic(&scene.data.frame0, &SlicParams::default()).unwrap();
        assert_connected_and_dense(&sp);
        assert!(
            (240..=360).contains(&sp.count()),
            "scene {index}: {}",
            sp.count()
        );
    }
}

#[test]
fn baseline_and_dispatched_assignment_agree_bit_for_bit() {
    let (w, h) = (45, 30);
    let lab: [Plane; 3] = std::array::from_fn(|c| {
        let mut p = Plane::zeros(w, h);
        for (i, v) in p.data.iter_mut().enumerate() {
            *v = ((i * 2654435761usize + c * 977) % 1000) as f32 / 10.0;
        }
        p
    });
    let xs: Vec<f32> = (0..w).map(|x| x as f32).collect();
    let window = Window {
        lab: &lab,
        xs: &xs,
        s: 9.0,
        inv_m2: 1.0 / 225.0,
        inv_s2: 1.0 / 81.0,
    };
    let centres: Vec<Centre> = (0..12)
        .map(|k| Centre {
            l: 10.0 * k as f32,
            a: 50.0 - 3.0 * k as f32,
            b: 7.0 * k as f32,
            x: (k % 4) as f32 * 12.0 + 4.0,
            y: (k / 4) as f32 * 10.0 + 5.0,
        })
        .collect();
    let (mut la, mut lb) = (vec![0u32; w * 20], vec![0u32; w * 20]);
    let (mut da, mut db) = (vec![0f32; w * 20], vec![0f32; w * 20]);
    assign_band_body(&window, &centres, 5, &mut la, &mut da);
    assign_band(&window, &centres, 5, &mut lb, &mut db);
    assert_eq!(la, lb);
    assert_eq!(da, db);
    // Every pixel of the band is in some window, and the nearest centre wins: pixel
    // (4, 5) is centre 0's own position.
    assert!(da.iter().all(|d| d.is_finite()));
    assert_eq!(la[4], 0);
    // The centre update's sums: the same in both variants, and the known count and x sum.
    let (mut sa, mut sb) = (vec![[0f64; 6]; 12], vec![[0f64; 6]; 12]);
    for y in 0..20 {
        accumulate_row_body(&mut sa, &la[y * w..(y + 1) * w], &lab, y + 5);
        accumulate_row(&mut sb, &la[y * w..(y + 1) * w], &lab, y + 5);
    }
    assert_eq!(sa, sb);
    assert_eq!(sa.iter().map(|s| s[5]).sum::<f64>(), (w * 20) as f64);
    assert_eq!(
        sa.iter().map(|s| s[3]).sum::<f64>(),
        (20 * w * (w - 1) / 2) as f64
    );
}

#[test]
fn connectivity_pass_splits_and_merges() {
    // Label 0 in two pieces, a 1-pixel island of label 2 inside label 1.
    #[rustfmt::skip]
    let labels = vec![
        0, 0, 1, 1, 0,
        0, 0, 1, 2, 0,
        1, 1, 1, 1, 0,
    ];
    let (out, n) = connected_components(5, 3, &labels, 0);
    assert_eq!(n, 4);
    #[rustfmt::skip]
    assert_eq!(out, vec![
        0, 0, 1, 1, 2,
        0, 0, 1, 3, 2,
        1, 1, 1, 1, 2,
    ]);
    // With min_size 2 the island joins the component to its left.
    let (out, n) = connected_components(5, 3, &labels, 2);
    assert_eq!(n, 3);
    assert_eq!(out[8], 1);
}

#[test]
fn from_labels_rejects_gaps_and_wrong_sizes() {
    assert!(Superpixels::from_labels(2, 2, vec![0, 0, 2, 2]).is_err());
    assert!(Superpixels::from_labels(2, 2, vec![0, 0, 1]).is_err());
    assert_eq!(
        Superpixels::from_labels(2, 2, vec![0, 1, 1, 0])
            .unwrap()
            .count(),
        2
    );
}

#[test]
fn tiny_images_and_bad_parameters_are_errors() {
    let img = RgbImage::new(5, 5);
    assert!(matches!(
        slic(&img, &SlicParams::default()),
        Err(SegmentError::ImageTooSmall { .. })
    ));
    let img = RgbImage::new(64, 64);
    let p = SlicParams {
        compactness: -1.0,
        ..SlicParams::default()
    };
    assert!(matches!(
        slic(&img, &p),
        Err(SegmentError::InvalidParameter { .. })
    ));
}

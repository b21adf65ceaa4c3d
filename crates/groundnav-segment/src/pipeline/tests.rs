use super::*;
use crate::threshold::ThresholdRule;

#[test]
fn free_space_boundary_per_column() {
    // 3 columns, 4 rows: column 0 floor in rows 2..4, column 1 none at the bottom,
    // column 2 all floor.
    #[rustfmt::skip]
    let m = [
        false, false, true,
        true,  false, true,
        true,  true,  true,
        true,  false, true,
    ];
    assert_eq!(free_space_rows(&m, 3, 4), vec![1, 4, 0]);
}

#[test]
fn quantiles_and_top_decile() {
    let mut v: Vec<f32> = (0..101).map(|i| i as f32).collect();
    assert_eq!(quantile(&mut v, 0.1), 10.0);
    assert_eq!(quantile(&mut v, 0.5), 50.0);
    let s: Vec<f32> = (0..100).map(|i| i as f32).collect();
    let top = top_decile(&s);
    assert_eq!(top.iter().filter(|&&t| t).count(), 11); // values 89..=99 (nearest rank)
    assert!(top[99] && !top[50]);
}

fn synthetic_frame(k: u32, w: u32, h: u32) -> (RgbImage, Vec<bool>) {
    // Wall (vertical stripes, warm colours) above a row that moves with k; floor (grey
    // with mild texture) below.
    let horizon = h / 2 + (k % 3) * h / 20;
    let img = RgbImage::from_fn(w, h, |x, y| {
        if y < horizon {
            let v: u8 = if (x / 10 + k).is_multiple_of(2) {
                210
            } else {
                150
            };
            image::Rgb([v, v - 40, 70])
        } else {
            let t = ((x * 7 + y * 13 + k) % 9) as u8;
            image::Rgb([100 + t, 104 + t, 112 + t])
        }
    });
    let truth = (0..w * h).map(|i| i / w >= horizon).collect();
    (img, truth)
}

/// Parameters at a 200x150 working size and models trained on synthetic frames 0-5.
fn synthetic_models() -> (PipelineParams, crate::models::Models) {
    let params = PipelineParams {
        working_size: [200, 150],
        ..PipelineParams::default()
    };
    let mut set = crate::training::TrainingSet::default();
    for k in 0..6 {
        let (img, truth) = synthetic_frame(k, 200, 150);
        let floor = image::GrayImage::from_fn(200, 150, |x, y| {
            image::Luma([if truth[(y * 200 + x) as usize] {
                255
            } else {
                0
            }])
        });
        set.extend(
            crate::training::image_samples(&img, &floor, &params, crate::FeatureSet::Report)
                .unwrap(),
        )
        .unwrap();
    }
    let models =
        crate::training::train(&set, &crate::training::TrainParams::default(), vec![]).unwrap();
    (params, models)
}

#[test]
fn whole_pipeline_finds_the_floor_of_synthetic_frames() {
    let (params, models) = synthetic_models();
    for unary in [UnaryModel::GroundOnly, UnaryModel::LikelihoodRatio] {
        let mut p = params.clone();
        p.cut.unary = unary;
        let mut seg = Segmenter::new(models.clone(), p).unwrap();
        // A frame not trained on, at twice the working size (resized in and out).
        let (img, truth) = synthetic_frame(7, 400, 300);
        let out = seg.segment(&img).unwrap();
        assert_eq!(out.mask.len(), 400 * 300);
        let s = crate::metrics::score_masks(&out.mask, &truth, 400, 300, 2);
        assert!(s.iou > 0.95, "{unary:?}: {s:?}, rounds {:?}", out.rounds);
        assert_eq!(out.rounds.len(), 2);
        assert_eq!(out.timings.cut_ms.len(), 2);
        // Free space: every column is floor from the horizon (row 165 at this size) down.
        let median = {
            let mut f = out.free_space_rows.clone();
            f.sort();
            f[200]
        };
        assert!((median as i32 - 165).abs() <= 3, "{median}");
        // The next frame through the same segmenter (its cut graph reused) gives exactly
        // what a fresh segmenter gives.
        let (next, _) = synthetic_frame(8, 400, 300);
        let reused = seg.segment(&next).unwrap();
        let fresh = Segmenter::new(models.clone(), seg.params().clone())
            .unwrap()
            .segment(&next)
            .unwrap();
        assert_eq!(reused.mask, fresh.mask);
        assert_eq!(reused.cut_masks, fresh.cut_masks);
        assert_eq!(reused.rounds, fresh.rounds);
    }
    // The per-frame threshold: Otsu's split of this frame's fused scores, kept within the
    // shift of the fusion's threshold, and the generic mask is the fused score above it.
    let fixed = Segmenter::new(models.clone(), params.clone()).unwrap();
    let fusion_threshold = fixed.fusion().threshold;
    let rule = ThresholdRule::Otsu { max_shift: 0.15 };
    let mut seg = Segmenter::new(
        models,
        PipelineParams {
            threshold_rule: rule,
            ..params
        },
    )
    .unwrap();
    let (img, _) = synthetic_frame(7, 200, 150);
    let out = seg.segment(&img).unwrap();
    assert_eq!(
        out.threshold,
        rule.threshold(fusion_threshold, &out.fused, || out.superpixels.sizes())
    );
    assert!((out.threshold - fusion_threshold).abs() <= 0.15 + 1e-6);
    let expected: Vec<bool> = out
        .superpixels
        .labels()
        .iter()
        .map(|&l| out.fused[l as usize] > out.threshold)
        .collect();
    assert_eq!(out.generic_mask, expected);
}

#[test]
fn colour_distances_of_known_pixels() {
    // 3x2 frame; right neighbours of (0, 0): distance sqrt(3) * 51 / 255, then 0; lower
    // neighbour of (2, 0): 255 / 255 in one channel. Mean over the 7 pairs normalises.
    let px = [
        [0u8, 0, 0],
        [51, 51, 51],
        [51, 51, 51],
        [0, 0, 0],
        [0, 0, 0],
        [51, 51, 51],
    ];
    let img = RgbImage::from_fn(3, 2, |x, y| image::Rgb(px[(y * 3 + x) as usize]));
    let mut img = img;
    img.put_pixel(2, 1, image::Rgb([51, 51, 51 + 204]));
    let (r, d) = colour_distances(&img, 0.0);
    let raw = [
        (3f32 * 0.04).sqrt(),       // (0,0)-(1,0)
        0.0,                        // (1,0)-(2,0)
        0.0,                        // (0,1)-(1,1)
        (2f32 * 0.04 + 1.0).sqrt(), // (1,1)-(2,1)
        0.0,                        // (0,0)-(0,1)
        (3f32 * 0.04).sqrt(),       // (1,0)-(1,1)
        0.8,                        // (2,0)-(2,1)
    ];
    let mean = raw.iter().map(|&v| v as f64).sum::<f64>() / 7.0;
    let z = |v: f32| v * (1.0 / mean) as f32;
    assert_eq!(
        r,
        vec![z(raw[0]), z(raw[1]), -1.0, z(raw[2]), z(raw[3]), -1.0]
    );
    assert_eq!(d, vec![z(raw[4]), z(raw[5]), z(raw[6]), -1.0, -1.0, -1.0]);
}

#[test]
fn average_down_drops_partial_blocks_and_handles_short_sides() {
    // 5x3 frame, factor 2: blocks (0..2, 0..2) and (2..4, 0..2); column 4 and row 2 dropped.
    let img = RgbImage::from_fn(5, 3, |x, y| image::Rgb([(10 * x + y) as u8, 7, 200]));
    let d = average_down(&img, 2);
    assert_eq!(d.dimensions(), (2, 1));
    // (0 + 10 + 1 + 11) / 4 = 5.5 -> 6; (20 + 30 + 21 + 31) / 4 = 25.5 -> 26.
    assert_eq!(d.get_pixel(0, 0).0, [6, 7, 200]);
    assert_eq!(d.get_pixel(1, 0).0, [26, 7, 200]);
    // Factor 3 (9 pixels per block, a division rather than a shift): 0..=8 -> 4, 9..=17 -> 13.
    let img = RgbImage::from_fn(6, 3, |x, y| {
        let v = (y * 3 + x % 3 + 9 * (x / 3)) as u8;
        image::Rgb([v, 0, 1])
    });
    let d = average_down(&img, 3);
    assert_eq!(d.dimensions(), (2, 1));
    assert_eq!(d.get_pixel(0, 0).0, [4, 0, 1]);
    assert_eq!(d.get_pixel(1, 0).0, [13, 0, 1]);
    // A 1-pixel-high frame: the block repeats the row.
    let img = RgbImage::from_fn(4, 1, |x, _| image::Rgb([x as u8 * 4, 0, 0]));
    let d = average_down(&img, 2);
    assert_eq!(d.dimensions(), (2, 1));
    assert_eq!(d.get_pixel(0, 0).0, [2, 0, 0]);
    assert_eq!(d.get_pixel(1, 0).0, [10, 0, 0]);
}

#[test]
fn average_down_of_known_blocks() {
    // 4x2 frame: left block grey levels 0, 10, 20, 31 -> 15.25 -> 15; right block 100.
    let vals = [0u8, 10, 100, 100, 20, 31, 100, 100];
    let img = RgbImage::from_fn(4, 2, |x, y| {
        let v = vals[(y * 4 + x) as usize];
        image::Rgb([v, v, 255 - v])
    });
    let d = average_down(&img, 2);
    assert_eq!(d.dimensions(), (2, 1));
    assert_eq!(d.get_pixel(0, 0).0, [15, 15, 240]);
    assert_eq!(d.get_pixel(1, 0).0, [100, 100, 155]);
}

#[test]
fn resampling_picks_the_sample_under_each_output_centre() {
    for (w, h, ow, oh) in [(7, 5, 16, 11), (16, 11, 7, 5), (320, 240, 640, 480)] {
        let m: Vec<bool> = (0..w * h).map(|i| (i * 7919) % 3 == 0).collect();
        let r = resample_mask(&m, w, h, ow, oh);
        for y in 0..oh {
            let sy = ((y as f64 + 0.5) * h as f64 / oh as f64) as usize;
            for x in 0..ow {
                let sx = ((x as f64 + 0.5) * w as f64 / ow as f64) as usize;
                assert_eq!(r[y * ow + x], m[sy.min(h - 1) * w + sx.min(w - 1)]);
            }
        }
    }
}

#[test]
fn resampling_keeps_blocks() {
    let m = vec![true, false, false, true];
    let r = resample_mask(&m, 2, 2, 4, 4);
    assert!(r[0]);
    assert!(!r[3]);
    assert!(r[15]);
    assert!(!r[12]);
}

/// A passed deadline stops the segmentation before its second stage, and the segmenter
/// still gives the same mask as a fresh one afterwards (its reused buffers are intact).
#[test]
fn a_passed_deadline_stops_the_segmentation_and_leaves_the_segmenter_usable() {
    let models = crate::default_models().unwrap();
    let mut seg = Segmenter::new(models.clone(), PipelineParams::default()).unwrap();
    let (img, _) = synthetic_frame(3, 320, 240);
    let stopped = seg.segment_within(&img, Deadline::at(std::time::Instant::now()));
    assert!(
        matches!(
            stopped,
            Err(SegmentError::DeadlinePassed { stage: "features" })
        ),
        "{:?}",
        stopped.map(|s| s.ground_fraction)
    );
    let after = seg.segment(&img).unwrap();
    let fresh = Segmenter::new(models, PipelineParams::default())
        .unwrap()
        .segment(&img)
        .unwrap();
    assert_eq!(after.mask, fresh.mask);
}

/// Floor evidence that knows nothing (weight 0 everywhere) leaves every output bit-identical
/// to the one-frame segmentation; sure "not floor" evidence over a block of the floor, given
/// full sway (β = 1), cuts it out of the generic mask, and the rest of the floor stays. (The
/// cut alone does not cut a block out of a floor of one colour: its pairwise term outweighs
/// any unary inside a region without edges.)
#[test]
fn evidence_that_knows_nothing_changes_nothing_and_sure_evidence_moves_the_mask() {
    use crate::evidence::FloorEvidence;
    use groundnav_core::{Deadline, Plane};
    let (params, models) = synthetic_models();
    let mut seg = Segmenter::new(models, params).unwrap();
    let (img, truth) = synthetic_frame(7, 200, 150);
    let plain = seg.segment(&img).unwrap();
    let nothing = FloorEvidence::new(Plane::filled(100, 75, 0.5), Plane::zeros(100, 75)).unwrap();
    let same = seg
        .segment_with_evidence(&img, Some(&nothing), Deadline::NEVER)
        .unwrap();
    assert_eq!(same.mask, plain.mask);
    assert_eq!(same.fused, plain.fused);
    assert_eq!(same.generic_mask, plain.generic_mask);
    assert_eq!(same.cut_masks, plain.cut_masks);
    assert_eq!(same.rounds, plain.rounds);
    // Not floor, surely, in the block x 20..80, y 120..150 (floor in the truth).
    let inside = |x: usize, y: usize| (20..80).contains(&x) && y >= 120;
    let floor = Plane::filled(200, 150, 0.0);
    let weight = Plane::from_fn(200, 150, |x, y| if inside(x, y) { 1.0 } else { 0.0 });
    let sure = FloorEvidence::new(floor, weight).unwrap();
    let mut params = seg.params().clone();
    params.evidence = crate::evidence::EvidenceParams {
        fusion_weight: 1.0,
        unary_gain: 3.0,
    };
    let mut seg = Segmenter::new(seg.models().clone(), params).unwrap();
    let moved = seg
        .segment_with_evidence(&img, Some(&sure), Deadline::NEVER)
        .unwrap();
    let count = |m: &[bool], f: &dyn Fn(usize, usize) -> bool| {
        (0..200 * 150)
            .filter(|&i| m[i] && f(i % 200, i / 200))
            .count()
    };
    let block = 60 * 30;
    assert!(
        truth
            .iter()
            .enumerate()
            .all(|(i, &t)| !inside(i % 200, i / 200) || t)
    );
    assert!(count(&plain.generic_mask, &inside) > block * 9 / 10);
    let left = count(&moved.generic_mask, &inside);
    assert!(left < block / 10, "{left}");
    let outside = |x: usize, y: usize| !inside(x, y);
    let kept =
        count(&moved.generic_mask, &outside) as f64 / count(&plain.generic_mask, &outside) as f64;
    assert!(kept > 0.95, "{kept}");
}

/// A frame at the cut's resolution: a red-brown wall above row 20, a grey floor below with a
/// green rug (`x` in `rug_x`, rows 35..52); mild texture everywhere. Returns the image, the
/// true floor and the rug's pixels.
fn rug_frame(rug_x: std::ops::Range<u32>) -> (RgbImage, Vec<bool>, Vec<bool>) {
    let (w, h) = (80u32, 60u32);
    let rug = |x: u32, y: u32| rug_x.contains(&x) && (35..52).contains(&y);
    let img = RgbImage::from_fn(w, h, |x, y| {
        let t = ((x * 7 + y * 13) % 5) as u8;
        image::Rgb(if y < 20 {
            [170 + t, 70 + t, 60 + t]
        } else if rug(x, y) {
            [60 + t, 125 + t, 70 + t]
        } else {
            [100 + t, 104 + t, 112 + t]
        })
    });
    let truth = (0..w * h).map(|i| i / w >= 20).collect();
    let on_rug = (0..w * h).map(|i| rug(i % w, i / w)).collect();
    (img, truth, on_rug)
}

/// Share of the `region` pixels that `mask` calls floor.
fn floor_share(mask: &[bool], region: &[bool]) -> f64 {
    let n = region.iter().filter(|&&r| r).count();
    let f = mask.iter().zip(region).filter(|(m, r)| **m && **r).count();
    f as f64 / n as f64
}

#[test]
fn the_rooms_learnt_colours_fix_a_rug_the_frame_alone_takes_for_wall() {
    use crate::room_colours::{RoomColourParams, RoomColours, SureLabel, ViewHistogram};
    let (img, truth, on_rug) = rug_frame(30..60);
    // The frame's cues took the rug for wall: the seed leaves it out.
    let seed: Vec<bool> = truth.iter().zip(&on_rug).map(|(&t, &r)| t && !r).collect();
    let mut seg =
        Segmenter::new(crate::default_models().unwrap(), PipelineParams::default()).unwrap();
    let mut timings = StageTimings::default();
    let (cold, _) = seg.refine(&img, &seed, None, &mut timings).unwrap();
    let cold = cold.last().unwrap();
    assert!(
        floor_share(cold, &on_rug) < 0.1,
        "cold: {}",
        floor_share(cold, &on_rug)
    );

    // Earlier frames of the session: the car drove over the rug (sure floor) and the wall
    // was sure not floor; the car came nearer the rug, which filled more of each frame.
    let mut room = RoomColours::new(RoomColourParams::default());
    for k in 0..20 {
        let (earlier, _, rug) = rug_frame(0..4 + 4 * k);
        let colours: Vec<[u8; 3]> = earlier.pixels().map(|p| p.0).collect();
        let labels: Vec<SureLabel> = (0..colours.len())
            .map(|i| {
                if rug[i] {
                    SureLabel::Floor
                } else if i < 80 * 20 {
                    SureLabel::NotFloor
                } else {
                    SureLabel::Unsure
                }
            })
            .collect();
        let view = ViewHistogram::of_image(&earlier, 1);
        assert!(!room.observe_view(&view));
        let out = room.learn(&view, &colours, &labels);
        assert!(out.floor && out.other, "frame {k}: {out:?}");
    }
    seg.room = room.prior();
    let (warm, _) = seg.refine(&img, &seed, None, &mut timings).unwrap();
    let warm = warm.last().unwrap();
    assert!(
        floor_share(warm, &on_rug) > 0.95,
        "learnt: {}",
        floor_share(warm, &on_rug)
    );
    let s = crate::metrics::score_masks(warm, &truth, 80, 60, 1);
    assert!(s.iou > 0.95, "{s:?}");
}

#[test]
fn segmenting_in_a_room_without_a_prior_is_segmenting() {
    let (img, _) = synthetic_frame(3, 200, 150);
    let params = PipelineParams {
        working_size: [200, 150],
        ..PipelineParams::default()
    };
    let mut a = Segmenter::new(crate::default_models().unwrap(), params.clone()).unwrap();
    let mut b = Segmenter::new(crate::default_models().unwrap(), params).unwrap();
    let plain = a.segment(&img).unwrap();
    let in_room = b.segment_in_room(&img, Deadline::NEVER, None).unwrap();
    assert_eq!(plain.mask, in_room.mask);
    assert_eq!(plain.generic_mask, in_room.generic_mask);
    assert_eq!(plain.rounds, in_room.rounds);
}

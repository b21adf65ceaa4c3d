use super::*;
use groundnav_segment::room_colours::{RoomColourParams, colour_bin};
use groundnav_segment::{PipelineParams, Segmenter, default_models};

const W: u32 = 160;
const H: u32 = 120;
const GREY: [u8; 3] = [100, 104, 112];
const RED: [u8; 3] = [170, 70, 60];

/// A frame: red wall above row 40, grey floor below; and its segmentation with the cues
/// overwritten: Wa = Wb = `cue` everywhere, the mask `mask_floor` everywhere.
fn frame(cue: f32, mask_floor: bool) -> (RgbImage, Segmentation) {
    let img = RgbImage::from_fn(W, H, |_, y| image::Rgb(if y < 40 { RED } else { GREY }));
    let params = PipelineParams {
        working_size: [W, H],
        ..PipelineParams::default()
    };
    let mut seg = Segmenter::new(default_models().unwrap(), params)
        .unwrap()
        .segment(&img)
        .unwrap();
    seg.wa.iter_mut().for_each(|v| *v = cue);
    seg.wb.iter_mut().for_each(|v| *v = cue);
    seg.mask.iter_mut().for_each(|m| *m = mask_floor);
    (img, seg)
}

/// A forward camera 10 cm up, pitched 0.3 rad down, at the room's origin facing `+x`.
fn place_at(x: f64) -> FramePlace {
    FramePlace {
        camera_pose: Pose2::new(x, 0.0, 0.0),
        car_pose: Pose2::new(x, 0.0, 0.0),
        camera: Intrinsics::from_hfov(W, H, 1.5),
        mount: CameraMount {
            height_m: 0.1,
            pitch_rad: 0.3,
        },
        car_radius_m: 0.1,
    }
}

#[test]
fn the_footprint_of_a_later_pose_lands_where_the_camera_saw_that_floor() {
    let (img, seg) = frame(0.5, true);
    let samples = sample_frame(&img, &seg, 80, 60, &Agreement::default());
    let then = place_at(0.0);
    let mut marks = vec![SureLabel::Unsure; 80 * 60];
    let n = mark_footprint(
        &samples,
        &then,
        Pose2::new(0.5, 0.0, 0.0),
        0.05,
        1.5,
        &mut marks,
    );
    assert!(n > 0);
    // The disc's centre, 0.5 m ahead on the axis, is seen at this pixel.
    let (u, v) = then.mount.floor_to_pixel(&then.camera, 0.5, 0.0).unwrap();
    let centre = samples.cell_of(u, v).unwrap();
    assert_eq!(marks[centre], SureLabel::Floor);
    // Marked cells straddle the image's centre column and lie below the horizon.
    let cols: Vec<usize> = (0..marks.len())
        .filter(|&i| marks[i] == SureLabel::Floor)
        .map(|i| i % 80)
        .collect();
    let mean_col = cols.iter().sum::<usize>() as f64 / cols.len() as f64;
    assert!((mean_col - 39.5).abs() < 1.5, "mean column {mean_col}");
    let horizon = then.mount.horizon_v(&then.camera) * 60.0 / H as f64;
    assert!(
        (0..marks.len())
            .filter(|&i| marks[i] == SureLabel::Floor)
            .all(|i| (i / 80) as f64 > horizon)
    );
    // A pose behind the camera, or beyond the range, marks nothing.
    let mut none = vec![SureLabel::Unsure; 80 * 60];
    assert_eq!(
        mark_footprint(
            &samples,
            &then,
            Pose2::new(-0.5, 0.0, 0.0),
            0.05,
            1.5,
            &mut none
        ),
        0
    );
    assert_eq!(
        mark_footprint(
            &samples,
            &then,
            Pose2::new(3.0, 0.0, 0.0),
            0.05,
            1.5,
            &mut none
        ),
        0
    );
}

#[test]
fn the_floor_the_car_drove_over_is_learnt_after_the_delay() {
    // Cues unsure everywhere: only the footprints teach.
    let (img, seg) = frame(0.5, true);
    let mut learner = RoomLearner::new(RoomLearning {
        delay_frames: 3,
        colours: RoomColourParams {
            still_distance: 0.0,
            min_pixels: 1,
            ..RoomColourParams::default()
        },
        ..RoomLearning::on()
    });
    let mut learnt = Vec::new();
    for k in 0..6 {
        let out = learner.after_frame(&img, &seg, Some(place_at(0.1 * k as f64)), None);
        learnt.push(out.learnt);
    }
    // Frames 0..3 leave the buffer at frames 3..6.
    assert_eq!(learnt, vec![false, false, false, true, true, true]);
    let floor = learner.colours().distribution(true);
    assert!(
        (floor[colour_bin(GREY)] - 1.0).abs() < 1e-5,
        "{}",
        floor[colour_bin(GREY)]
    );
    assert_eq!(learner.colours().distribution(false)[colour_bin(GREY)], 0.0);
    // No non-floor evidence yet: no prior.
    assert!(learner.prior().is_none());
}

#[test]
fn floor_the_car_drove_over_where_the_cues_all_say_wall_is_not_learnt() {
    // The cues agree strongly on "not floor" everywhere (Wa = Wb = 0.1, mask empty), the
    // footprints say floor on the grey: those cells disagree and stay out.
    let (img, seg) = frame(0.1, false);
    let mut learner = RoomLearner::new(RoomLearning {
        delay_frames: 2,
        colours: RoomColourParams {
            still_distance: 0.0,
            min_pixels: 1,
            ..RoomColourParams::default()
        },
        ..RoomLearning::on()
    });
    let mut footprints = 0;
    for k in 0..6 {
        footprints += learner
            .after_frame(&img, &seg, Some(place_at(0.1 * k as f64)), None)
            .footprint_cells;
    }
    assert!(footprints > 0);
    let (floor_mass, other_mass) = learner.colours().masses();
    assert_eq!(floor_mass, 0.0, "no floor learnt");
    assert!(other_mass > 0.0);
    // The grey cells outside the footprints were learnt as not floor, the red ones too.
    let other = learner.colours().distribution(false);
    assert!(other[colour_bin(RED)] > 0.0 && other[colour_bin(GREY)] > 0.0);
}

/// Learning on, each frame learnt at once (no delay), a still view learnt again.
fn learning_at_once() -> RoomLearning {
    RoomLearning {
        delay_frames: 0,
        colours: RoomColourParams {
            still_distance: 0.0,
            ..RoomColourParams::default()
        },
        ..RoomLearning::on()
    }
}

#[test]
fn a_hook_that_is_sure_teaches_and_a_disabled_learner_does_nothing() {
    let (img, seg) = frame(0.5, true);
    let sure: Vec<SureLabel> = (0..(W * H) as usize)
        .map(|i| {
            if i / W as usize >= 40 {
                SureLabel::Floor
            } else {
                SureLabel::NotFloor
            }
        })
        .collect();
    let config = learning_at_once();
    let mut on = RoomLearner::new(config);
    assert!(on.after_frame(&img, &seg, None, Some(&sure)).learnt);
    let prior = on.prior().expect("both classes from the hook");
    assert!(prior.log_ratio(GREY) > 4.0 && prior.log_ratio(RED) < -4.0);
    let mut off = RoomLearner::new(RoomLearning {
        enabled: false,
        ..config
    });
    assert_eq!(
        off.after_frame(&img, &seg, None, Some(&sure)),
        FrameLearning::default()
    );
    assert!(off.prior().is_none());
    assert_eq!(off.colours().masses(), (0.0, 0.0));
}

/// The plane cue's sure pixels teach the room: a cue at half the frame's size, sure floor
/// below row 20 (the frame's row 40, where the grey floor begins) and sure not floor above,
/// with the frame's own cues unsure everywhere, gives a prior that finds the grey floor and
/// the red wall; a cue that is unsure everywhere teaches nothing.
#[test]
fn the_plane_cues_sure_pixels_teach_the_room() {
    use crate::plane::{SureCue, sure_labels};
    use groundnav_core::Plane;
    use groundnav_depth::plane_cue::PlaneCue;
    let (img, seg) = frame(0.5, true);
    let (cw, ch) = (W as usize / 2, H as usize / 2);
    let cue = |weight: f32| PlaneCue {
        floor: Plane::from_fn(cw, ch, |_, y| if y >= 20 { 1.0 } else { 0.0 }),
        weight: Plane::filled(cw, ch, weight),
        ncc: Plane::zeros(cw, ch),
    };
    let config = learning_at_once();
    let mut learner = RoomLearner::new(config);
    let sure = sure_labels(&cue(1.0), W as usize, H as usize, &SureCue::default());
    assert!(learner.after_frame(&img, &seg, None, Some(&sure)).learnt);
    let prior = learner.prior().expect("both classes from the plane cue");
    assert!(prior.log_ratio(GREY) > 4.0 && prior.log_ratio(RED) < -4.0);
    let mut unsure = RoomLearner::new(config);
    let weak = sure_labels(&cue(0.5), W as usize, H as usize, &SureCue::default());
    assert!(weak.iter().all(|&l| l == SureLabel::Unsure));
    assert!(!unsure.after_frame(&img, &seg, None, Some(&weak)).learnt);
    assert!(unsure.prior().is_none());
}

#[test]
fn with_learning_off_a_stream_of_frames_segments_bit_identically() {
    use crate::models::{LoadedModels, ModelSource};
    use groundnav_core::image_io::DecodeLimits;
    let text = groundnav_segment::DEFAULT_MODELS_JSON;
    let models = LoadedModels::parse(text, &ModelSource::Embedded(text)).unwrap();
    let limits = DecodeLimits::default();
    let mut off = RoomLearner::new(RoomLearning::default());
    assert!(!off.enabled());
    for k in 0..4u32 {
        let img = RgbImage::from_fn(W, H, |x, y| {
            let t = ((x * 3 + y * 5 + k) % 7) as u8;
            image::Rgb(if y < 40 + 5 * k {
                [RED[0], RED[1] + t, RED[2]]
            } else {
                [GREY[0] + t, GREY[1], GREY[2]]
            })
        });
        let mut png = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .unwrap();
        let cold = crate::perceive(&models, &limits, &png).unwrap();
        let prior = off.prior();
        assert!(prior.is_none());
        let seen = crate::perceive_with(&models, &limits, &png, None, prior.as_ref()).unwrap();
        assert_eq!(seen.seg.mask, cold.seg.mask, "frame {k}");
        assert_eq!(seen.seg.rounds, cold.seg.rounds);
        assert_eq!(seen.seg.free_space_rows, cold.seg.free_space_rows);
        off.after_frame(&seen.rgb, &seen.seg, Some(place_at(0.1 * k as f64)), None);
    }
    assert_eq!(off.colours().learnt_frames(), 0);
}

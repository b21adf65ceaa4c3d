use super::*;

/// A `w x h` view of two colours: `a` in the first `share` of the pixels, `b` in the rest.
fn two_colour_view(a: [u8; 3], b: [u8; 3], share: f64) -> ViewHistogram {
    let (w, h) = (40u32, 30u32);
    let split = (share * (w * h) as f64) as u32;
    let img = RgbImage::from_fn(w, h, |x, y| {
        image::Rgb(if y * w + x < split { a } else { b })
    });
    ViewHistogram::of_image(&img, 1)
}

const GREY: [u8; 3] = [100, 104, 112];
const RED: [u8; 3] = [200, 40, 40];
const BLUE: [u8; 3] = [30, 40, 200];

#[test]
fn sources_that_disagree_make_a_pixel_unsure() {
    use SureLabel::*;
    assert_eq!(SureLabel::combine([Floor, Unsure]), Floor);
    assert_eq!(SureLabel::combine([Unsure, NotFloor, NotFloor]), NotFloor);
    assert_eq!(SureLabel::combine([Floor, NotFloor]), Unsure);
    assert_eq!(SureLabel::combine([NotFloor, Unsure, Floor]), Unsure);
    assert_eq!(SureLabel::combine([]), Unsure);
}

#[test]
fn pixels_the_cues_disagree_on_never_enter_the_model() {
    let mut room = RoomColours::new(RoomColourParams {
        min_pixels: 1,
        ..RoomColourParams::default()
    });
    // Grey is sure floor, red sure not floor; blue is said to be floor by one source and not
    // floor by another, so it is unsure.
    let colours: Vec<[u8; 3]> = [GREY; 100]
        .into_iter()
        .chain([RED; 100])
        .chain([BLUE; 100])
        .collect();
    let mut labels = vec![SureLabel::Floor; 100];
    labels.extend([SureLabel::NotFloor; 100]);
    labels.extend((0..100).map(|_| SureLabel::combine([SureLabel::Floor, SureLabel::NotFloor])));
    for k in 0..10 {
        let view = two_colour_view(GREY, RED, 0.3 + 0.05 * k as f64);
        room.learn(&view, &colours, &labels);
    }
    let (floor, other) = (room.distribution(true), room.distribution(false));
    assert_eq!(floor[colour_bin(BLUE)], 0.0);
    assert_eq!(other[colour_bin(BLUE)], 0.0);
    assert!((floor[colour_bin(GREY)] - 1.0).abs() < 1e-5);
    assert!((other[colour_bin(RED)] - 1.0).abs() < 1e-5);
    let prior = room.prior().expect("both classes learnt");
    assert_eq!(prior.log_ratio(BLUE), 0.0);
    assert_eq!(prior.log_ratio(GREY), 5.0);
    assert_eq!(prior.log_ratio(RED), -5.0);
}

#[test]
fn one_learnt_frame_moves_the_model_by_the_rate_and_the_mass_follows_the_forgetting() {
    let p = RoomColourParams {
        min_pixels: 1,
        ..RoomColourParams::default()
    };
    let mut room = RoomColours::new(p);
    assert!(room.prior().is_none(), "an empty model changes nothing");
    let grey: Vec<[u8; 3]> = vec![GREY; 50];
    let red: Vec<[u8; 3]> = vec![RED; 50];
    let colours: Vec<[u8; 3]> = grey.iter().chain(&red).copied().collect();
    let labels: Vec<SureLabel> = (0..100)
        .map(|i| {
            if i < 50 {
                SureLabel::Floor
            } else {
                SureLabel::NotFloor
            }
        })
        .collect();
    for n in 1..=5 {
        let view = two_colour_view(GREY, RED, 0.1 * n as f64);
        let out = room.learn(&view, &colours, &labels);
        assert!(out.floor && out.other && !out.still);
        let want = 1.0 - (1.0 - p.rate).powi(n);
        assert!(
            (room.masses().0 - want).abs() < 1e-6,
            "{n}: {:?}",
            room.masses()
        );
    }
    // Now floor turns blue: one frame moves the (unnormalised) floor histogram by
    // rate x (1 + mass) in L1 (the old mass shrinks by rate x mass, the new frame adds rate):
    // at most 2 rate.
    let before: Vec<f32> = room.floor.clone();
    let mass = room.masses().0;
    let blue: Vec<[u8; 3]> = vec![BLUE; 100];
    room.learn(
        &two_colour_view(BLUE, RED, 0.9),
        &blue,
        &[SureLabel::Floor; 100],
    );
    let moved: f32 = room
        .floor
        .iter()
        .zip(&before)
        .map(|(a, b)| (a - b).abs())
        .sum();
    assert!(
        (moved - p.rate * (1.0 + mass)).abs() < 1e-5,
        "moved {moved}"
    );
    assert!(moved <= 2.0 * p.rate);
}

#[test]
fn a_long_run_of_one_frame_moves_the_model_by_one_step_only() {
    let p = RoomColourParams {
        min_pixels: 1,
        ..RoomColourParams::default()
    };
    let mut room = RoomColours::new(p);
    let colours: Vec<[u8; 3]> = vec![GREY; 60].into_iter().chain(vec![RED; 40]).collect();
    let labels: Vec<SureLabel> = (0..100)
        .map(|i| {
            if i < 60 {
                SureLabel::Floor
            } else {
                SureLabel::NotFloor
            }
        })
        .collect();
    let view = two_colour_view(GREY, RED, 0.6);
    let first = room.learn(&view, &colours, &labels);
    assert!(first.floor && first.other);
    let after_one = (room.floor.clone(), room.masses());
    for _ in 0..1000 {
        let out = room.learn(&view, &colours, &labels);
        assert!(out.still && !out.floor && !out.other);
        // The view stays the same: never a reset.
        assert!(!room.observe_view(&view));
    }
    assert_eq!(room.floor, after_one.0);
    assert_eq!(room.masses(), after_one.1);
    assert_eq!(room.masses().0, p.rate, "one step of the rate");
    assert_eq!(room.learnt_frames(), 1);
}

#[test]
fn a_sudden_change_of_view_resets_and_a_gradual_one_does_not() {
    let mut room = RoomColours::new(RoomColourParams {
        min_pixels: 1,
        ..RoomColourParams::default()
    });
    let colours = vec![GREY, GREY, RED, RED];
    let labels = vec![
        SureLabel::Floor,
        SureLabel::Floor,
        SureLabel::NotFloor,
        SureLabel::NotFloor,
    ];
    // Gradual: the share of grey drifts by 5 % a frame (distance 0.05 < 0.5).
    for k in 0..10 {
        let view = two_colour_view(GREY, RED, 0.3 + 0.05 * k as f64);
        assert!(!room.observe_view(&view), "frame {k}");
        room.learn(&view, &colours, &labels);
    }
    assert_eq!(room.resets(), 0);
    assert!(room.prior().is_some());
    // Sudden: a blue and white view (distance 1 from grey and red).
    let jump = two_colour_view(BLUE, [250, 250, 250], 0.5);
    assert!(room.observe_view(&jump));
    assert_eq!(room.resets(), 1);
    assert_eq!(room.masses(), (0.0, 0.0));
    assert!(room.prior().is_none());
}

#[test]
fn the_view_distance_is_total_variation() {
    let a = two_colour_view(GREY, RED, 0.5);
    let b = two_colour_view(GREY, RED, 0.75);
    assert!((a.distance(&b) - 0.25).abs() < 1e-3);
    assert_eq!(a.distance(&a), 0.0);
    let c = two_colour_view(BLUE, [250, 250, 250], 0.5);
    assert!((a.distance(&c) - 1.0).abs() < 1e-6);
}

#[test]
fn the_seed_takes_the_learnt_side_only_where_the_evidence_is_strong() {
    let mut table = vec![0f32; BINS];
    table[colour_bin(GREY)] = 4.0;
    table[colour_bin(RED)] = -4.0;
    table[colour_bin(BLUE)] = 3.0;
    let prior = ColourPrior::new(table.clone(), 0.5).unwrap();
    let rgb: Vec<u8> = [GREY, RED, BLUE, GREY, RED].concat();
    let mut seed = vec![false, true, false, true, false];
    prior.correct_seed(&mut seed, &rgb);
    // grey: evidence 2 -> floor; red: -2 -> not floor; blue: 1.5, too weak -> unchanged.
    assert_eq!(SEED_EVIDENCE, 2.0);
    assert_eq!(seed, vec![true, false, false, true, false]);
    // A young model (weight 0.1: evidence 0.4) overrules nothing.
    let young = ColourPrior::new(table, 0.1).unwrap();
    let mut seed = vec![false, true, false];
    young.correct_seed(&mut seed, &[GREY, RED, BLUE].concat());
    assert_eq!(seed, vec![false, true, false]);
    assert!(ColourPrior::new(vec![0.0; 3], 0.5).is_none());
}

//! Farneback flow on textures moved by known amounts.

mod common;

use common::render;
use groundnav_core::Plane;
use groundnav_depth::flow::{
    FarnebackParams, FlowError, FlowField, OPTFLOW_FARNEBACK_GAUSSIAN, calc_optical_flow_farneback,
    farneback, farneback_from,
};

const W: usize = 160;
const H: usize = 120;
/// Pixels this far from the border are "interior".
const MARGIN: usize = 20;

/// Largest end-point error (pixels) over the interior against `truth(x, y)`.
fn max_interior_error(flow: &FlowField, truth: impl Fn(f64, f64) -> (f64, f64)) -> f64 {
    let mut worst = 0f64;
    for y in MARGIN..flow.height() - MARGIN {
        for x in MARGIN..flow.width() - MARGIN {
            let [u, v] = flow.at(x, y);
            let (tu, tv) = truth(x as f64, y as f64);
            worst = worst.max((u as f64 - tu).hypot(v as f64 - tv));
        }
    }
    worst
}

#[test]
fn sub_pixel_shift_is_recovered_within_a_tenth_of_a_pixel() {
    let (du, dv) = (1.3, -0.6);
    let a = render(W, H, |x, y| (x, y));
    // next(x) = prev(x - d): the content moved by +d.
    let b = render(W, H, |x, y| (x - du, y - dv));
    for params in [
        FarnebackParams::default(),
        FarnebackParams::default().with_flag(OPTFLOW_FARNEBACK_GAUSSIAN, true),
    ] {
        let flow = farneback(&a, &b, &params).unwrap();
        let err = max_interior_error(&flow, |_, _| (du, dv));
        assert!(
            err < 0.1,
            "flags {}: worst interior error {err} px",
            params.flags
        );
    }
}

#[test]
fn a_larger_shift_is_tracked_through_the_pyramid() {
    let (du, dv) = (-7.4, 4.25);
    let a = render(W, H, |x, y| (x, y));
    let b = render(W, H, |x, y| (x - du, y - dv));
    let flow = farneback(&a, &b, &FarnebackParams::default()).unwrap();
    let err = max_interior_error(&flow, |_, _| (du, dv));
    assert!(err < 0.1, "worst interior error {err} px");
}

#[test]
fn rotation_gives_the_rotation_field() {
    let angle = 3f64.to_radians();
    let (cx, cy) = (W as f64 / 2.0, H as f64 / 2.0);
    let (s, c) = angle.sin_cos();
    let a = render(W, H, |x, y| (x, y));
    // The content turns by `angle` about the centre: next(p) = prev(R^-1 (p - c) + c).
    let b = render(W, H, |x, y| {
        let (dx, dy) = (x - cx, y - cy);
        (c * dx + s * dy + cx, -s * dx + c * dy + cy)
    });
    let flow = farneback(
        &a,
        &b,
        &FarnebackParams::default().with_flag(OPTFLOW_FARNEBACK_GAUSSIAN, true),
    )
    .unwrap();
    let truth = |x: f64, y: f64| {
        let (dx, dy) = (x - cx, y - cy);
        (c * dx - s * dy - dx, s * dx + c * dy - dy)
    };
    let err = max_interior_error(&flow, truth);
    let mut sq = 0.0;
    let mut count = 0.0;
    for y in MARGIN..H - MARGIN {
        for x in MARGIN..W - MARGIN {
            let [u, v] = flow.at(x, y);
            let (tu, tv) = truth(x as f64, y as f64);
            sq += (u as f64 - tu).powi(2) + (v as f64 - tv).powi(2);
            count += 1.0;
        }
    }
    let rms = (sq / count).sqrt();
    // At 70 px from the centre the field reaches 3.7 px and varies across the window, which
    // the locally constant model averages.
    assert!(
        rms < 0.1 && err < 0.25,
        "interior error: rms {rms} px, worst {err} px"
    );
}

#[test]
fn identical_frames_give_zero_flow_inside() {
    let a = render(W, H, |x, y| (x, y));
    let flow = farneback(&a, &a, &FarnebackParams::default()).unwrap();
    // OpenCV treats a match that falls on the last row or column as outside the image, which
    // leaves a small spurious flow along the border; the interior is exactly still.
    let err = max_interior_error(&flow, |_, _| (0.0, 0.0));
    assert!(err < 1e-4, "largest interior flow {err} px");
}

#[test]
fn an_initial_flow_lets_a_far_shift_be_refined() {
    // 61.6 px is far beyond what a 4-scale pyramid with a 15 px window tracks from zero.
    let (du, dv) = (-61.6, 0.4);
    let (w, h) = (240, 120);
    let a = render(w, h, |x, y| (x, y));
    let b = render(w, h, |x, y| (x - du, y - dv));
    let from_zero = farneback(&a, &b, &FarnebackParams::default()).unwrap();
    let truth = |x: f64, _y: f64| {
        if x + du >= 0.0 {
            (du, dv)
        } else {
            (f64::NAN, f64::NAN)
        }
    };
    let interior_err = |f: &FlowField| {
        let mut worst = 0f64;
        for y in MARGIN..h - MARGIN {
            for x in 100..w - MARGIN {
                let [u, v] = f.at(x, y);
                let (tu, tv) = truth(x as f64, y as f64);
                worst = worst.max((u as f64 - tu).hypot(v as f64 - tv));
            }
        }
        worst
    };
    assert!(
        interior_err(&from_zero) > 5.0,
        "unexpectedly tracked from zero"
    );
    // A guess 1.5 px off, as the flat-floor prediction would give.
    let guess = FlowField::from_fn(w, h, |_, _| [(du + 1.2) as f32, (dv - 0.9) as f32]);
    let refined = farneback_from(&a, &b, &guess, &FarnebackParams::default()).unwrap();
    let err = interior_err(&refined);
    assert!(err < 0.1, "worst interior error {err} px");
}

#[test]
fn bad_inputs_are_errors() {
    let a = Plane::filled(40, 40, 1.0);
    let b = Plane::filled(41, 40, 1.0);
    assert_eq!(
        farneback(&a, &b, &FarnebackParams::default()),
        Err(FlowError::SizeMismatch(40, 40, 41, 40))
    );
    let tiny = Plane::filled(4, 4, 1.0);
    assert_eq!(
        farneback(&tiny, &tiny, &FarnebackParams::default()),
        Err(FlowError::TooSmall(4, 4))
    );
    let p = FarnebackParams {
        poly_n: 4,
        ..FarnebackParams::default()
    };
    assert!(matches!(farneback(&a, &a, &p), Err(FlowError::Params(_))));
    let mut wrong = FlowField::zeros(10, 10);
    let p =
        FarnebackParams::default().with_flag(groundnav_depth::flow::OPTFLOW_USE_INITIAL_FLOW, true);
    assert_eq!(
        calc_optical_flow_farneback(&a, &a, &mut wrong, &p),
        Err(FlowError::InitialFlowSize(10, 10, 40, 40))
    );
}

/// A passed deadline stops the flow with `DeadlinePassed`; the same call without one gives
/// the flow (the deadline is the only difference).
#[test]
fn a_passed_deadline_stops_the_flow() {
    let a = Plane::from_fn(64, 48, |x, y| ((x * 7 + y * 3) % 17) as f32 / 17.0);
    let b = Plane::from_fn(64, 48, |x, y| (((x + 1) * 7 + y * 3) % 17) as f32 / 17.0);
    let open = FarnebackParams::default();
    assert!(farneback(&a, &b, &open).is_ok());
    let stopped = FarnebackParams {
        deadline: groundnav_core::Deadline::at(std::time::Instant::now()),
        ..open
    };
    assert_eq!(farneback(&a, &b, &stopped), Err(FlowError::DeadlinePassed));
}

//! `/v1/segment` with the frame before it (`multipart/form-data`: `frame`, `previous`,
//! optionally `motion` and `camera`): the plane cue fused, its motion reported, and every bad
//! input refused with a clear 4xx naming the part.

mod support;

use groundnav_core::camera::{CameraMount, CameraPose, Intrinsics, Pose2};
use groundnav_server::ServerConfig;
use groundnav_sim::{RenderParams, Simulator};
use support::{multipart, request, start};

/// The simulated car's camera, as `/v1/segment`'s defaults take it: 10 cm high, 10° down.
const MOUNT: CameraMount = CameraMount::SIMULATED_CAR;

/// Two 640x480 PNG frames of simulator room 1: from a pose, then after the car stepped 5 cm
/// ahead, 2 mm left and turned 0.03 rad left.
fn pair() -> (Vec<u8>, Vec<u8>) {
    let sim = Simulator::new(1);
    let k = Intrinsics::raspberry_pi_640x480();
    let e = sim.room.extent;
    let (x0, y0) = (e[0] as f64 * 0.3, e[1] as f64 * 0.5);
    let render = |dx: f64, dy: f64, dyaw: f64, seed| {
        let frame = sim.render(
            &CameraPose {
                pose: Pose2::new(x0 + dx, y0 + dy, dyaw),
                mount: MOUNT,
            },
            &k,
            &RenderParams {
                noise_seed: seed,
                exposure: Some(1.0),
                ..RenderParams::default()
            },
        );
        png(&frame.rgb)
    };
    (render(0.0, 0.0, 0.0, 0), render(0.05, 0.002, 0.03, 1))
}

fn png(img: &image::RgbImage) -> Vec<u8> {
    let mut out = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
        .unwrap();
    out
}

async fn post(addr: std::net::SocketAddr, parts: &[(&str, &[u8])]) -> support::Resp {
    let (ctype, body) = multipart(parts);
    request(
        addr,
        "POST",
        "/v1/segment",
        &[("Content-Type", &ctype)],
        &body,
    )
    .await
}

/// With the motion given, the answer carries the mask and the plane cue under that motion
/// (not estimated, covering part of the frame); without it, the motion the near floor gives,
/// within 5 mm and 0.01 rad of the true step.
#[tokio::test]
async fn the_previous_frame_adds_the_plane_cue_under_the_given_or_estimated_motion() {
    let server = start(ServerConfig::default()).await;
    let (previous, frame) = pair();
    let motion = br#"{"forward_m": 0.05, "left_m": 0.002, "yaw_rad": 0.03}"#;
    let r = post(
        server.addr,
        &[
            ("frame", &frame),
            ("previous", &previous),
            ("motion", motion),
        ],
    )
    .await;
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    let v = r.json();
    assert_eq!(
        (v["width"].as_u64(), v["height"].as_u64()),
        (Some(640), Some(480))
    );
    let cue = &v["plane_cue"];
    assert_eq!(cue["estimated"], false, "{cue}");
    assert_eq!(cue["motion"]["forward_m"].as_f64(), Some(0.05));
    assert_eq!(cue["motion"]["yaw_rad"].as_f64(), Some(0.03));
    let coverage = cue["coverage"].as_f64().unwrap();
    assert!(coverage > 0.05 && coverage < 1.0, "{cue}");

    let r = post(server.addr, &[("frame", &frame), ("previous", &previous)]).await;
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    let cue = &r.json()["plane_cue"];
    assert_eq!(cue["estimated"], true, "{cue}");
    let (dx, dyaw) = (
        cue["motion"]["forward_m"].as_f64().unwrap(),
        cue["motion"]["yaw_rad"].as_f64().unwrap(),
    );
    assert!(
        (dx - 0.05).abs() < 0.005 && (dyaw - 0.03).abs() < 0.01,
        "{cue}"
    );

    // One frame alone: the answer of before, no plane cue.
    let r = request(
        server.addr,
        "POST",
        "/v1/segment",
        &[("Content-Type", "image/png")],
        &frame,
    )
    .await;
    assert_eq!(r.status, 200);
    assert!(r.json().get("plane_cue").is_none());
    server.stop().await;
}

/// Every bad pair is a 4xx whose code and message say what is wrong, and the server keeps
/// serving.
#[tokio::test]
async fn bad_pairs_are_refused_naming_the_part() {
    let config = ServerConfig {
        max_body_bytes: 1024 * 1024,
        ..ServerConfig::default()
    };
    let server = start(config).await;
    let grey = |w, h| png(&image::RgbImage::from_pixel(w, h, image::Rgb([90, 90, 90])));
    let (a, b, small) = (grey(64, 48), grey(64, 48), grey(32, 24));
    // Noise does not compress: a PNG of 700x700 noisy pixels is over the 1 MiB limit twice.
    let big = png(&image::RgbImage::from_fn(700, 700, |x, y| {
        let v = (x.wrapping_mul(2_654_435_761) ^ y.wrapping_mul(40_503)) as u8;
        image::Rgb([v, v.wrapping_mul(7), v.wrapping_mul(13)])
    }));
    let ok_motion: &[u8] = br#"{"forward_m": 0.05, "left_m": 0, "yaw_rad": 0}"#;
    type Case<'a> = (&'a str, Vec<(&'a str, &'a [u8])>, u16, &'a str, &'a str);
    let cases: Vec<Case> = vec![
        (
            "no previous",
            vec![("frame", &a)],
            400,
            "invalid_multipart",
            "previous",
        ),
        (
            "unknown part",
            vec![("frame", &a), ("previous", &b), ("pose", b"{}")],
            400,
            "invalid_multipart",
            "pose",
        ),
        (
            "sizes differ",
            vec![("frame", &a), ("previous", &small), ("motion", ok_motion)],
            422,
            "size_mismatch",
            "previous",
        ),
        (
            "motion not numbers",
            vec![
                ("frame", &a),
                ("previous", &b),
                ("motion", br#"{"forward_m": "far"}"#),
            ],
            422,
            "invalid_motion",
            "motion",
        ),
        (
            "motion of two numbers",
            vec![
                ("frame", &a),
                ("previous", &b),
                ("motion", br#"{"forward_m": 0.1, "left_m": 0}"#),
            ],
            422,
            "invalid_motion",
            "yaw_rad",
        ),
        (
            "a step of 5 m",
            vec![
                ("frame", &a),
                ("previous", &b),
                ("motion", br#"{"forward_m": 5, "left_m": 0, "yaw_rad": 0}"#),
            ],
            422,
            "invalid_motion",
            "at most",
        ),
        (
            "a camera under the floor",
            vec![
                ("frame", &a),
                ("previous", &b),
                (
                    "camera",
                    br#"{"mount": {"height_m": -0.1, "pitch_rad": 0.2}}"#,
                ),
            ],
            422,
            "invalid_camera",
            "height_m",
        ),
        (
            "a flat grey pair without a motion: the floor gives none",
            vec![("frame", &a), ("previous", &b)],
            422,
            "plane_cue_failed",
            "no motion given",
        ),
        (
            "truncated previous",
            vec![
                ("frame", &a),
                ("previous", &b[..b.len() / 2]),
                ("motion", ok_motion),
            ],
            400,
            "invalid_image",
            "previous",
        ),
        (
            "over the body limit",
            vec![("frame", &big), ("previous", &big)],
            413,
            "payload_too_large",
            "",
        ),
    ];
    for (what, parts, status, code, names) in cases {
        let r = post(server.addr, &parts).await;
        let text = String::from_utf8_lossy(&r.body).to_string();
        assert_eq!(r.status, status, "{what}: {text}");
        let v = r.json();
        assert_eq!(v["error"]["code"], code, "{what}: {text}");
        let message = v["error"]["message"].as_str().unwrap_or("");
        assert!(message.contains(names), "{what}: {message}");
    }
    // Still serving: a good pair with a motion answers.
    let r = post(
        server.addr,
        &[("frame", &a), ("previous", &b), ("motion", ok_motion)],
    )
    .await;
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    server.stop().await;
}

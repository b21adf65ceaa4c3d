//! `/v1/segment`, `/v1/depth` and `/v1/models` on the real server with simulator frames the
//! default models were not trained on (support::held_out_scene), and every bad input the issue
//! names.

mod support;

use base64::Engine;
use groundnav_server::{ModelSource, ServerConfig};
use std::path::PathBuf;
use support::{MODELS_JSON, Resp, multipart, request, start, start_with};

/// The held-out scene these tests use (seed 2, scene 5: a room whose floor the default models
/// find with IoU 0.97 by `groundnav eval`).
const SCENE: u64 = 5;

fn scene(name: &str) -> PathBuf {
    support::held_out_scene(SCENE).join(name)
}

fn read(name: &str) -> Vec<u8> {
    std::fs::read(scene(name)).unwrap()
}

fn png_header(width: u32, height: u32) -> Vec<u8> {
    // A PNG signature and an IHDR chunk with a correct CRC, then nothing: a header claiming a
    // huge image, as a decompression bomb would.
    let mut ihdr = b"IHDR".to_vec();
    ihdr.extend_from_slice(&width.to_be_bytes());
    ihdr.extend_from_slice(&height.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    let crc = crc32(&ihdr);
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    out.extend_from_slice(&13u32.to_be_bytes());
    out.extend_from_slice(&ihdr);
    out.extend_from_slice(&crc.to_be_bytes());
    out
}

fn crc32(data: &[u8]) -> u32 {
    let mut crc = 0xffff_ffffu32;
    for &b in data {
        crc ^= b as u32;
        for _ in 0..8 {
            crc = if crc & 1 == 1 {
                (crc >> 1) ^ 0xedb8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

fn decode_b64_png(v: &serde_json::Value) -> image::DynamicImage {
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(v.as_str().expect("a base64 string"))
        .expect("valid base64");
    image::load_from_memory(&bytes).expect("a PNG")
}

/// IoU of the floor (value >= 128) of two same-size grey masks.
fn iou(a: &image::GrayImage, b: &image::GrayImage) -> f64 {
    let (mut inter, mut union) = (0u64, 0u64);
    for (p, q) in a.pixels().zip(b.pixels()) {
        let (x, y) = (p[0] >= 128, q[0] >= 128);
        inter += (x && y) as u64;
        union += (x || y) as u64;
    }
    inter as f64 / union.max(1) as f64
}

fn error_code(r: &Resp) -> String {
    r.json()["error"]["code"].as_str().unwrap_or("").to_string()
}

const PNG: (&str, &str) = ("Content-Type", "image/png");

/// A bad request to `/v1/segment`: what it is, headers, body, expected status and code.
type BodyCase<'a> = (&'a str, Vec<(&'a str, &'a str)>, Vec<u8>, u16, &'a str);

/// A bad request to `/v1/depth`: what it is, parts, expected status, code, and a word the
/// message must contain.
type PartsCase<'a> = (&'a str, Vec<(&'a str, &'a [u8])>, u16, &'a str, &'a str);

#[tokio::test]
async fn segment_answers_the_mask_as_json_as_png_and_as_an_overlay() {
    let server = start(ServerConfig::default()).await;
    let frame = read("frame0.png");
    let truth = image::open(scene("floor0.png")).unwrap().to_luma8();

    let r = request(server.addr, "POST", "/v1/segment", &[PNG], &frame).await;
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    let v = r.json();
    assert_eq!(
        (v["width"].as_u64(), v["height"].as_u64()),
        (Some(640), Some(480))
    );
    let mask = decode_b64_png(&v["mask_png_base64"]).to_luma8();
    assert_eq!(mask.dimensions(), (640, 480));
    assert!(mask.pixels().all(|p| p[0] == 0 || p[0] == 255));
    let score = iou(&mask, &truth);
    assert!(score > 0.8, "IoU against the true floor {score}");
    let floor_share = mask.pixels().filter(|p| p[0] == 255).count() as f64 / (640.0 * 480.0);
    assert!((v["ground_fraction"].as_f64().unwrap() - floor_share).abs() < 1e-9);
    let rows = v["free_space_rows"].as_array().unwrap();
    assert_eq!(rows.len(), 640);
    // The boundary of a column is the top of its bottom run of floor pixels.
    for x in [0u32, 200, 320, 639] {
        let y0 = rows[x as usize].as_u64().unwrap() as u32;
        assert!((y0..480).all(|y| mask.get_pixel(x, y)[0] == 255));
        assert!(y0 == 0 || mask.get_pixel(x, y0 - 1)[0] == 0);
    }
    let version = v["model_version"].as_str().unwrap().to_string();
    assert_eq!(version.len(), 16);
    assert!(v["timings_ms"]["stages"]["total_ms"].as_f64().unwrap() > 0.0);

    // Accept: image/png gives the same mask as a PNG.
    let r = request(
        server.addr,
        "POST",
        "/v1/segment",
        &[PNG, ("Accept", "image/png")],
        &frame,
    )
    .await;
    assert_eq!(r.status, 200);
    assert_eq!(r.header("content-type"), Some("image/png"));
    assert_eq!(r.header("x-model-version"), Some(version.as_str()));
    let same = image::load_from_memory(&r.body).unwrap().to_luma8();
    assert_eq!(same, mask, "the segmentation is deterministic");

    // ?overlay=1 gives a JPEG of the frame's size, greener where the mask says floor.
    let r = request(server.addr, "POST", "/v1/segment?overlay=1", &[PNG], &frame).await;
    assert_eq!(r.status, 200);
    assert_eq!(r.header("content-type"), Some("image/jpeg"));
    let overlay = image::load_from_memory(&r.body).unwrap().to_rgb8();
    let original = image::load_from_memory(&frame).unwrap().to_rgb8();
    assert_eq!(overlay.dimensions(), (640, 480));
    let mean_green_gain = |floor: bool| {
        let (mut sum, mut n) = (0.0, 0.0);
        for (x, y, p) in overlay.enumerate_pixels() {
            if (mask.get_pixel(x, y)[0] == 255) == floor {
                sum += p[1] as f64 - original.get_pixel(x, y)[1] as f64;
                n += 1.0;
            }
        }
        sum / n
    };
    assert!(mean_green_gain(true) > 20.0, "floor is tinted green");
    assert!(mean_green_gain(false).abs() < 5.0, "the rest is left alone");

    // The stages are in the metrics.
    let m = request(server.addr, "GET", "/metrics", &[], b"").await;
    let text = String::from_utf8_lossy(&m.body);
    assert!(text.contains("stage=\"slic\""), "{text}");
    assert!(text.contains("stage=\"cut\""));
    server.stop().await;
}

#[tokio::test]
async fn segment_refuses_bad_images_with_clear_errors_and_keeps_serving() {
    let config = ServerConfig {
        max_body_bytes: 2 * 1024 * 1024,
        ..ServerConfig::default()
    };
    let server = start(config).await;
    let frame = read("frame0.png");
    let jpeg = {
        let img = image::load_from_memory(&frame).unwrap().to_rgb8();
        let mut out = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 85)
            .encode_image(&img)
            .unwrap();
        out
    };
    let cases: Vec<BodyCase> = vec![
        (
            "truncated JPEG",
            vec![("Content-Type", "image/jpeg")],
            jpeg[..jpeg.len() / 3].to_vec(),
            400,
            "invalid_image",
        ),
        (
            "wrong content type",
            vec![("Content-Type", "text/plain")],
            frame.clone(),
            415,
            "unsupported_media_type",
        ),
        (
            "no content type",
            vec![],
            frame.clone(),
            415,
            "unsupported_media_type",
        ),
        ("empty body", vec![PNG], Vec::new(), 400, "empty_body"),
        (
            "not an image",
            vec![PNG],
            b"hello, world".to_vec(),
            415,
            "unsupported_media_type",
        ),
        (
            "100000x100000 header",
            vec![PNG],
            png_header(100_000, 100_000),
            413,
            "image_too_large",
        ),
        (
            "body over the limit",
            vec![PNG],
            vec![0u8; 3 * 1024 * 1024],
            413,
            "payload_too_large",
        ),
    ];
    for (what, headers, body, status, code) in cases {
        let r = request(server.addr, "POST", "/v1/segment", &headers, &body).await;
        assert_eq!(
            r.status,
            status,
            "{what}: {}",
            String::from_utf8_lossy(&r.body)
        );
        assert_eq!(error_code(&r), code, "{what}");
        assert!(!r.json()["error"]["message"].as_str().unwrap().is_empty());
    }
    let r = request(
        server.addr,
        "POST",
        "/v1/segment?overlay=maybe",
        &[PNG],
        &frame,
    )
    .await;
    assert_eq!((r.status, error_code(&r).as_str()), (400, "invalid_query"));
    let r = request(server.addr, "POST", "/v1/segment?colour=1", &[PNG], &frame).await;
    assert_eq!((r.status, error_code(&r).as_str()), (400, "invalid_query"));
    // A tiny image is a 422, not a crash.
    let tiny = {
        let img = image::RgbImage::from_pixel(4, 4, image::Rgb([90, 90, 90]));
        let mut out = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
            .unwrap();
        out
    };
    let r = request(server.addr, "POST", "/v1/segment", &[PNG], &tiny).await;
    assert_eq!(
        (r.status, error_code(&r).as_str()),
        (422, "segmentation_failed")
    );
    // After all of it the server is healthy and still segments.
    assert_eq!(
        request(server.addr, "GET", "/healthz", &[], b"")
            .await
            .status,
        200
    );
    let r = request(
        server.addr,
        "POST",
        "/v1/segment",
        &[("Content-Type", "image/jpeg")],
        &jpeg,
    )
    .await;
    assert_eq!(r.status, 200);
    server.stop().await;
}

#[tokio::test]
async fn depth_of_a_pair_matches_the_true_depth() {
    let server = start(ServerConfig::default()).await;
    let (f0, f1, meta, floor) = (
        read("frame0.png"),
        read("frame1.png"),
        read("meta.json"),
        read("floor0.png"),
    );
    let truth = image::open(scene("depth0.png")).unwrap().to_luma16();
    let parts: [(&str, &[u8]); 4] = [
        ("frame0", &f0),
        ("frame1", &f1),
        ("meta", &meta),
        ("floor", &floor),
    ];
    let v = served_depth(server.addr, &parts).await;
    let depth = decode_b64_png(&v["depth_png_base64"]).to_luma16();
    assert_eq!(depth.dimensions(), (640, 480));
    // AbsRel on valid pixels within 4 m, against the renderer's exact depth.
    let (abs_rel, coverage) = abs_rel_and_coverage(&depth, &truth);
    assert!(abs_rel < 0.10, "AbsRel {abs_rel}");
    assert!(coverage > 0.5, "coverage {coverage}");
    let valid_fraction = depth.pixels().filter(|p| p[0] > 0).count() as f64 / (640.0 * 480.0);
    assert!((v["valid_fraction"].as_f64().unwrap() - valid_fraction).abs() < 1e-9);
    let confidence = decode_b64_png(&v["confidence_png_base64"]).to_luma8();
    // Confidence is 0 wherever depth is invalid, and positive on valid pixels on the whole.
    assert!(
        depth
            .pixels()
            .zip(confidence.pixels())
            .all(|(d, c)| d[0] > 0 || c[0] == 0)
    );
    let valid_confidence: Vec<f64> = depth
        .pixels()
        .zip(confidence.pixels())
        .filter(|(d, _)| d[0] > 0)
        .map(|(_, c)| c[0] as f64 / 255.0)
        .collect();
    let mean_confidence = valid_confidence.iter().sum::<f64>() / valid_confidence.len() as f64;
    assert!(mean_confidence > 0.1, "mean confidence {mean_confidence}");
    let columns = v["columns"]
        .as_array()
        .expect("per-column distances with a mount and a mask");
    assert_eq!(columns.len(), 640);
    let flat = columns
        .iter()
        .filter(|c| c["flat_floor_m"].is_number())
        .count();
    assert!(
        flat > 320,
        "most columns have a flat-floor distance ({flat})"
    );

    // Without a floor mask the server segments frame0 itself; Accept: image/png gives the PNG.
    let (ctype, body) = multipart(&[("frame0", &f0), ("frame1", &f1), ("meta", &meta)]);
    let r = request(
        server.addr,
        "POST",
        "/v1/depth",
        &[("Content-Type", &ctype), ("Accept", "image/png")],
        &body,
    )
    .await;
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    assert_eq!(r.header("content-type"), Some("image/png"));
    let d = image::load_from_memory(&r.body).unwrap();
    assert_eq!((d.width(), d.height()), (640, 480));
    assert_eq!(d.color(), image::ColorType::L16);
    server.stop().await;
}

/// AbsRel of a served depth PNG against a true `depth0.png` (16-bit mm, the same size) on the
/// valid pixels whose truth lies within 4 m, and the share of those pixels that are valid.
fn abs_rel_and_coverage(
    depth: &image::ImageBuffer<image::Luma<u16>, Vec<u16>>,
    truth: &image::ImageBuffer<image::Luma<u16>, Vec<u16>>,
) -> (f64, f64) {
    let (mut sum, mut n, mut candidates) = (0.0, 0usize, 0usize);
    for (p, t) in depth.pixels().zip(truth.pixels()) {
        if t[0] == 0 || t[0] > 4000 {
            continue;
        }
        candidates += 1;
        if p[0] > 0 {
            sum += (p[0] as f64 - t[0] as f64).abs() / t[0] as f64;
            n += 1;
        }
    }
    (sum / n.max(1) as f64, n as f64 / candidates.max(1) as f64)
}

/// `/v1/depth` of the multipart `parts`; the JSON answer (the status must be 200).
async fn served_depth(addr: std::net::SocketAddr, parts: &[(&str, &[u8])]) -> serde_json::Value {
    let (ctype, body) = multipart(parts);
    let r = request(
        addr,
        "POST",
        "/v1/depth",
        &[("Content-Type", &ctype)],
        &body,
    )
    .await;
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    r.json()
}

/// As a client calls it: a pair and its `meta`, no floor mask (the server segments frame0 with
/// its models), at the camera's size and at twice it. The larger pair is computed at 640 x 480
/// (the working size) and meets the same bar; the prior check is on by default.
#[tokio::test]
async fn depth_without_a_floor_mask_meets_the_depth_bar_at_a_bounded_size() {
    let server = start(ServerConfig::default()).await;
    let dir = support::held_out_scene(0);
    let file = |n: &str| std::fs::read(dir.join(n)).unwrap();
    let truth = image::open(dir.join("depth0.png")).unwrap().to_luma16();
    let double = |n: &str| {
        let img = image::open(dir.join(n)).unwrap().to_rgb8();
        let big = image::imageops::resize(&img, 1280, 960, image::imageops::FilterType::Triangle);
        let mut out = Vec::new();
        big.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
            .unwrap();
        out
    };
    let meta = file("meta.json");
    for (f0, f1) in [
        (file("frame0.png"), file("frame1.png")),
        (double("frame0.png"), double("frame1.png")),
    ] {
        let v = served_depth(
            server.addr,
            &[("frame0", &f0), ("frame1", &f1), ("meta", &meta)],
        )
        .await;
        assert_eq!(
            (v["width"].as_u64(), v["height"].as_u64()),
            (Some(640), Some(480))
        );
        let depth = decode_b64_png(&v["depth_png_base64"]).to_luma16();
        let (abs_rel, coverage) = abs_rel_and_coverage(&depth, &truth);
        assert!(abs_rel < 0.10, "AbsRel {abs_rel}");
        assert!(coverage > 0.5, "coverage {coverage}");
    }
    server.stop().await;
}

/// The served depth runs the prior check: on scene 3 of seed 2 the flow of wall columns far
/// from any confirmed floor boundary follows the floor prior rather than the frames, and
/// `groundnav eval-depth --prior segment` gives AbsRel 0.28 with the check against 0.40
/// without it.
#[tokio::test]
async fn served_depth_drops_the_pixels_the_prior_decided() {
    let server = start(ServerConfig::default()).await;
    let dir = support::held_out_scene(3);
    let file = |n: &str| std::fs::read(dir.join(n)).unwrap();
    let truth = image::open(dir.join("depth0.png")).unwrap().to_luma16();
    let (f0, f1, meta) = (file("frame0.png"), file("frame1.png"), file("meta.json"));
    let v = served_depth(
        server.addr,
        &[("frame0", &f0), ("frame1", &f1), ("meta", &meta)],
    )
    .await;
    let depth = decode_b64_png(&v["depth_png_base64"]).to_luma16();
    let (abs_rel, _) = abs_rel_and_coverage(&depth, &truth);
    assert!(
        abs_rel < 0.33,
        "AbsRel {abs_rel} (0.28 with the check, 0.40 without)"
    );
    server.stop().await;
}

#[tokio::test]
async fn depth_refuses_bad_requests_naming_the_part() {
    let server = start(ServerConfig::default()).await;
    let (f0, f1, meta) = (read("frame0.png"), read("frame1.png"), read("meta.json"));
    let camera = br#"{"intrinsics": {"width": 640, "height": 480, "fx": 532.6, "fy": 532.6, "cx": 319.5, "cy": 239.5}}"#;
    // Lens distortion inside the intrinsics (`groundnav_core::lens`): read, and checked.
    let folding_lens = br#"{"intrinsics": {"width": 640, "height": 480, "fx": 532.6, "fy": 532.6, "cx": 319.5, "cy": 239.5, "distortion": {"model": "radial_tangential", "k1": -3.0}}}"#;
    let unknown_lens = br#"{"intrinsics": {"width": 640, "height": 480, "fx": 532.6, "fy": 532.6, "cx": 319.5, "cy": 239.5, "distortion": {"model": "tilted", "k1": 0.1}}}"#;
    let huge = png_header(100_000, 100_000);
    let small = {
        let img = image::RgbImage::from_pixel(64, 48, image::Rgb([90, 90, 90]));
        let mut out = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
            .unwrap();
        out
    };
    let cases: Vec<PartsCase> = vec![
        (
            "no frame1",
            vec![("frame0", &f0), ("meta", &meta)],
            400,
            "invalid_multipart",
            "frame1",
        ),
        (
            "no camera",
            vec![("frame0", &f0), ("frame1", &f1)],
            400,
            "invalid_multipart",
            "meta",
        ),
        (
            "camera without motion",
            vec![("frame0", &f0), ("frame1", &f1), ("camera", camera)],
            400,
            "invalid_multipart",
            "motion",
        ),
        (
            "zero motion",
            vec![
                ("frame0", &f0),
                ("frame1", &f1),
                ("camera", camera),
                ("motion", br#"{"translation_m": [0, 0, 0]}"#),
            ],
            422,
            "invalid_camera",
            "translation_m",
        ),
        (
            "a lens that folds over inside the frame",
            vec![
                ("frame0", &f0),
                ("frame1", &f1),
                ("camera", folding_lens),
                ("motion", br#"{"translation_m": [0.1, 0, 0]}"#),
            ],
            422,
            "invalid_camera",
            "does not invert",
        ),
        (
            "an unknown lens model",
            vec![
                ("frame0", &f0),
                ("frame1", &f1),
                ("camera", unknown_lens),
                ("motion", br#"{"translation_m": [0.1, 0, 0]}"#),
            ],
            422,
            "invalid_camera",
            "radial_tangential",
        ),
        (
            "bad meta",
            vec![("frame0", &f0), ("frame1", &f1), ("meta", b"{not json")],
            422,
            "invalid_camera",
            "meta",
        ),
        (
            "unknown part",
            vec![
                ("frame0", &f0),
                ("frame1", &f1),
                ("meta", &meta),
                ("extra", b"1"),
            ],
            400,
            "invalid_multipart",
            "extra",
        ),
        (
            "sizes differ",
            vec![("frame0", &f0), ("frame1", &small), ("meta", &meta)],
            422,
            "size_mismatch",
            "frame1",
        ),
        (
            "truncated frame",
            vec![
                ("frame0", &f0[..f0.len() / 2]),
                ("frame1", &f1),
                ("meta", &meta),
            ],
            400,
            "invalid_image",
            "frame0",
        ),
        (
            "huge header",
            vec![("frame0", &huge), ("frame1", &f1), ("meta", &meta)],
            413,
            "image_too_large",
            "frame0",
        ),
    ];
    for (what, parts, status, code, names) in cases {
        let (ctype, body) = multipart(&parts);
        let r = request(
            server.addr,
            "POST",
            "/v1/depth",
            &[("Content-Type", &ctype)],
            &body,
        )
        .await;
        assert_eq!(
            r.status,
            status,
            "{what}: {}",
            String::from_utf8_lossy(&r.body)
        );
        assert_eq!(error_code(&r), code, "{what}");
        let message = r.json()["error"]["message"].as_str().unwrap().to_string();
        assert!(
            message.contains(names),
            "{what}: {message:?} should name {names}"
        );
    }
    let r = request(server.addr, "POST", "/v1/depth", &[PNG], &f0).await;
    assert_eq!(
        (r.status, error_code(&r).as_str()),
        (415, "unsupported_media_type")
    );
    assert_eq!(
        request(server.addr, "GET", "/healthz", &[], b"")
            .await
            .status,
        200
    );
    server.stop().await;
}

#[tokio::test]
async fn models_are_reported_and_reloaded_without_failing_requests_in_flight() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("models.json");
    std::fs::write(&path, MODELS_JSON).unwrap();
    let config = ServerConfig {
        token: Some("admin-secret".into()),
        workers: 1,
        queue: 8,
        ..ServerConfig::default()
    };
    let server = start_with(config, ModelSource::File(path.clone())).await;
    let auth = ("Authorization", "Bearer admin-secret");
    let r = request(server.addr, "GET", "/v1/models", &[auth], b"").await;
    assert_eq!(r.status, 200);
    let before = r.json()["segmentation"]["version"]
        .as_str()
        .unwrap()
        .to_string();
    assert_eq!(
        r.json()["segmentation"]["source"],
        path.display().to_string()
    );

    // The mask of the models in service before the reload.
    let frame = read("frame0.png");
    let segment = |addr| {
        let frame = frame.clone();
        async move {
            request(
                addr,
                "POST",
                "/v1/segment",
                &[PNG, ("Authorization", "Bearer admin-secret")],
                &frame,
            )
            .await
        }
    };
    let mask_of = |r: &support::Resp| {
        assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
        (
            r.header("x-model-version").unwrap().to_string(),
            r.json()["mask_png_base64"].as_str().unwrap().to_string(),
        )
    };
    let (v, old_mask) = mask_of(&segment(server.addr).await);
    assert_eq!(v, before);

    // Other models: the fusion's threshold lowered from 0.48 to 0.05 (more superpixels pass
    // as floor before the cut), and another training note.
    let mut changed: serde_json::Value = serde_json::from_str(MODELS_JSON).unwrap();
    changed["metadata"]["created_by"] = "reload test".into();
    changed["fusion"]["weights"]["threshold"] = 0.05.into();
    // Four requests on one worker: one runs, three wait. All four took their snapshot of the
    // models when they started, before the reload.
    let mut in_flight = Vec::new();
    for _ in 0..4 {
        in_flight.push(tokio::spawn(segment(server.addr)));
    }
    let pool = &server.state.pool;
    for _ in 0..400 {
        if pool.running() + pool.waiting() == 4 {
            break;
        }
        tokio::time::sleep(std::time::Duration::from_millis(5)).await;
    }
    assert_eq!(pool.running() + pool.waiting(), 4, "the four are in flight");
    std::fs::write(&path, serde_json::to_string(&changed).unwrap()).unwrap();
    let r = request(server.addr, "POST", "/v1/models/reload", &[auth], b"").await;
    assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
    let after = r.json()["segmentation"]["version"]
        .as_str()
        .unwrap()
        .to_string();
    assert_ne!(before, after);
    // The requests in flight finish with the old models: their version and their mask.
    for t in in_flight {
        let (v, mask) = mask_of(&t.await.unwrap());
        assert_eq!(v, before, "a request in flight during the reload");
        assert_eq!(mask, old_mask, "a request in flight during the reload");
    }
    // A request after the reload uses the new ones: another version and another mask.
    let (v, new_mask) = mask_of(&segment(server.addr).await);
    assert_eq!(v, after);
    assert_ne!(new_mask, old_mask, "the new models give another mask");
    let r = request(server.addr, "GET", "/v1/models", &[auth], b"").await;
    assert_eq!(r.json()["segmentation"]["version"], after.as_str());
    assert_eq!(r.json()["segmentation"]["created_by"], "reload test");

    // A broken file: 422, and the old models stay in service.
    std::fs::write(&path, "{\"format_version\": 1").unwrap();
    let r = request(server.addr, "POST", "/v1/models/reload", &[auth], b"").await;
    assert_eq!((r.status, error_code(&r).as_str()), (422, "invalid_models"));
    let r = request(server.addr, "GET", "/v1/models", &[auth], b"").await;
    assert_eq!(r.json()["segmentation"]["version"], after.as_str());
    // Without the token the admin route is refused like every /v1 route.
    let r = request(server.addr, "POST", "/v1/models/reload", &[], b"").await;
    assert_eq!(r.status, 401);
    server.stop().await;

    // With no token configured, the reload route is disabled.
    let open = start(ServerConfig::default()).await;
    let r = request(open.addr, "POST", "/v1/models/reload", &[], b"").await;
    assert_eq!((r.status, error_code(&r).as_str()), (403, "admin_disabled"));
    open.stop().await;
}

#[tokio::test]
async fn shutdown_finishes_the_requests_in_flight() {
    let server = start(ServerConfig::default()).await;
    let frame = read("frame0.png");
    let addr = server.addr;
    let in_flight =
        tokio::spawn(async move { request(addr, "POST", "/v1/segment", &[PNG], &frame).await });
    tokio::time::sleep(std::time::Duration::from_millis(40)).await;
    // stop() waits for the server to drain; the request started before must still succeed.
    server.stop().await;
    let r = in_flight.await.unwrap();
    assert_eq!(r.status, 200);
    assert!(r.json()["mask_png_base64"].is_string());
    // And the port is closed afterwards.
    assert!(tokio::net::TcpStream::connect(addr).await.is_err());
}

#[tokio::test]
async fn a_100_mb_body_is_refused_from_its_length_without_being_read() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let server = start(ServerConfig::default()).await;
    for path in ["/v1/segment", "/v1/plan"] {
        let mut s = tokio::net::TcpStream::connect(server.addr).await.unwrap();
        let ctype = if path == "/v1/plan" {
            "application/json"
        } else {
            "image/png"
        };
        let head = format!(
            "POST {path} HTTP/1.1\r\nHost: test\r\nConnection: close\r\nContent-Type: {ctype}\r\nContent-Length: {}\r\n\r\n",
            100 * 1024 * 1024
        );
        s.write_all(head.as_bytes()).await.unwrap();
        // Only the first megabyte is ever sent: the answer must come from the length alone.
        let _ = s.write_all(&vec![0u8; 1024 * 1024]).await;
        let mut raw = Vec::new();
        let mut buf = [0u8; 4096];
        let read = tokio::time::timeout(std::time::Duration::from_secs(10), async {
            while let Ok(n) = s.read(&mut buf).await {
                if n == 0 {
                    break;
                }
                raw.extend_from_slice(&buf[..n]);
                if raw.windows(4).any(|w| w == b"\r\n\r\n") && raw.ends_with(b"}") {
                    break;
                }
            }
        })
        .await;
        assert!(read.is_ok(), "{path}: no answer within 10 s");
        let text = String::from_utf8_lossy(&raw);
        assert!(text.starts_with("HTTP/1.1 413"), "{path}: {text}");
        assert!(text.contains("payload_too_large"), "{path}: {text}");
    }
    assert_eq!(
        request(server.addr, "GET", "/healthz", &[], b"")
            .await
            .status,
        200
    );
    server.stop().await;
}

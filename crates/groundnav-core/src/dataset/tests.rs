//! Reader and writer tests on scenes written here.

use super::*;
use crate::camera::Intrinsics;
use image::{GrayImage, Luma, RgbImage};
use std::path::Path;

fn meta_for(w: u32, h: u32) -> SceneMeta {
    let k = Intrinsics::from_hfov(w, h, 62f64.to_radians());
    let text = format!(
        r#"{{"width":{w},"height":{h},"fx":{},"fy":{},"cx":{},"cy":{},
            "camera":{{"height_m":0.1,"pitch_deg":5,"x":1,"y":2,"yaw_deg":90,"map_px":[1,2],"note":"kept"}},
            "baseline_m":0.1,"direction":"right",
            "room":{{"width_x_m":1.0,"depth_y_m":0.5}},
            "map":{{"resolution_m":0.1,"margin_m":0.1}},
            "generator":"test"}}"#,
        k.fx, k.fy, k.cx, k.cy
    );
    SceneMeta::from_json(&text).unwrap()
}

fn write_sample(dir: &Path) -> SceneData {
    let (w, h) = (16, 12);
    let data = SceneData {
        frame0: RgbImage::from_fn(w, h, |x, y| image::Rgb([x as u8 * 10, y as u8 * 10, 7])),
        frame1: Some(RgbImage::from_fn(w, h, |x, _| image::Rgb([x as u8, 0, 0]))),
        floor0: Some(GrayImage::from_fn(w, h, |_, y| {
            Luma([if y >= 6 { 255 } else { 0 }])
        })),
        depth0: Some(DepthImage::from_fn(w, h, |_, y| {
            Luma([if y == 0 { 0 } else { 500 + y as u16 * 100 }])
        })),
        map: Some(GrayImage::from_fn(12, 7, |x, _| {
            Luma([if x == 0 { 0 } else { 255 }])
        })),
        meta: meta_for(w, h),
    };
    write_scene(&dir.join("scenes").join("000"), &data).unwrap();
    data
}

#[test]
fn written_scene_reads_back_identically() {
    let tmp = tempfile::tempdir().unwrap();
    let data = write_sample(tmp.path());
    let ds = Dataset::open(tmp.path()).unwrap();
    assert_eq!(ds.scenes().len(), 1);
    let s = &ds.scenes()[0];
    assert_eq!(s.name(), "000");
    assert_eq!(s.files(), SceneFile::ALL.to_vec());
    assert_eq!(s.frame0().unwrap(), data.frame0);
    assert_eq!(s.frame1().unwrap(), data.frame1.unwrap());
    assert_eq!(s.floor0().unwrap(), data.floor0.unwrap());
    assert_eq!(s.depth0().unwrap(), data.depth0.unwrap());
    let meta = s.meta().unwrap();
    assert_eq!(meta, data.meta);
    assert_eq!(meta.camera.extra["note"], "kept");
    assert_eq!(meta.extra["generator"], "test");
    assert_eq!(meta.translation_m(), Some([0.1, 0.0, 0.0]));
    // map.png placement: pixel (0, 0) is centred at x = 0.5*0.1 - 0.1, y = 0.5 + 0.1 - 0.05.
    let g = s.map().unwrap();
    let [x, y] = g.cell_centre(0, 0);
    assert!(
        (x + 0.05).abs() < 1e-9 && (y - 0.55).abs() < 1e-9,
        "{x} {y}"
    );
    let report = check_dataset(&ds);
    assert!(report.ok(), "{:?}", report.per_scene[0].problems);
    assert_eq!(report.per_scene[0].floor_fraction, Some(0.5));
    assert_eq!(report.depth_min_m, Some(0.6));
}

#[test]
fn same_scene_gives_the_same_bytes() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    write_sample(a.path());
    write_sample(b.path());
    for f in SceneFile::ALL {
        let p = |d: &Path| d.join("scenes/000").join(f.name());
        assert_eq!(
            std::fs::read(p(a.path())).unwrap(),
            std::fs::read(p(b.path())).unwrap(),
            "{}",
            f.name()
        );
    }
}

#[test]
fn not_a_dataset_says_so() {
    let tmp = tempfile::tempdir().unwrap();
    let e = Dataset::open(tmp.path()).unwrap_err().to_string();
    assert!(
        e.contains("is not a dataset") && e.contains("scenes"),
        "{e}"
    );
}

#[test]
fn a_dataset_without_scenes_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::create_dir(tmp.path().join("scenes")).unwrap();
    std::fs::write(tmp.path().join("scenes/README.txt"), "no scenes here").unwrap();
    let e = Dataset::open(tmp.path()).unwrap_err().to_string();
    assert!(e.contains("holds no scene folders"), "{e}");
}

#[cfg(unix)]
#[test]
fn a_dangling_scene_link_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    write_sample(tmp.path());
    let link = tmp.path().join("scenes/001");
    std::os::unix::fs::symlink(tmp.path().join("nowhere"), &link).unwrap();
    let e = Dataset::open(tmp.path()).unwrap_err().to_string();
    assert!(e.contains("001") && e.contains("a link to nothing"), "{e}");
    // The same dataset without the bad link opens with its one scene.
    std::fs::remove_file(&link).unwrap();
    assert_eq!(Dataset::open(tmp.path()).unwrap().scenes().len(), 1);
}

#[test]
fn each_missing_file_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    write_sample(tmp.path());
    let dir = tmp.path().join("scenes/000");
    for f in SceneFile::ALL {
        std::fs::remove_file(dir.join(f.name())).unwrap();
    }
    let s = Scene::at(&dir);
    let errors = [
        s.frame0().unwrap_err(),
        s.frame1().unwrap_err(),
        s.floor0().unwrap_err(),
        s.depth0().unwrap_err(),
        s.meta().unwrap_err(),
        s.map_image().unwrap_err(),
    ];
    for (e, f) in errors.iter().zip(SceneFile::ALL) {
        assert_eq!(e.to_string(), format!("scene 000: {} is missing", f.name()));
    }
}

#[test]
fn each_malformed_file_is_named() {
    let tmp = tempfile::tempdir().unwrap();
    write_sample(tmp.path());
    let dir = tmp.path().join("scenes/000");
    let s = Scene::at(&dir);
    // Truncated images.
    for f in [
        SceneFile::Frame0,
        SceneFile::Frame1,
        SceneFile::Floor0,
        SceneFile::Map,
    ] {
        let bytes = std::fs::read(dir.join(f.name())).unwrap();
        std::fs::write(dir.join(f.name()), &bytes[..bytes.len() / 2]).unwrap();
    }
    for (r, f) in [
        (s.frame0().map(|_| ()), "frame0.png"),
        (s.frame1().map(|_| ()), "frame1.png"),
        (s.floor0().map(|_| ()), "floor0.png"),
        (s.map_image().map(|_| ()), "map.png"),
    ] {
        let e = r.unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("scene 000: {f} is malformed")),
            "{e}"
        );
    }
    // An 8-bit depth image is not millimetres.
    GrayImage::new(16, 12).save(dir.join("depth0.png")).unwrap();
    let e = s.depth0().unwrap_err().to_string();
    assert!(
        e.contains("depth0.png is malformed") && e.contains("16-bit"),
        "{e}"
    );
    // meta.json: not JSON, a missing key, an impossible value.
    for (text, needle) in [
        ("{", "EOF"),
        (
            r#"{"width":16,"height":12,"fx":1,"fy":1,"cx":1,"cy":1}"#,
            "camera",
        ),
        (
            r#"{"width":16,"height":12,"fx":-1,"fy":1,"cx":1,"cy":1,"camera":{"height_m":0.1,"pitch_deg":0}}"#,
            "positive",
        ),
        (
            r#"{"width":16,"height":12,"fx":1,"fy":1,"cx":1,"cy":1,"camera":{"height_m":0.1,"pitch_deg":0},"direction":"sideways"}"#,
            "sideways",
        ),
    ] {
        std::fs::write(dir.join("meta.json"), text).unwrap();
        let e = s.meta().unwrap_err().to_string();
        assert!(
            e.starts_with("scene 000: meta.json is malformed") && e.contains(needle),
            "{e}"
        );
    }
}

#[test]
fn check_reports_inconsistent_sizes_and_soft_masks() {
    let tmp = tempfile::tempdir().unwrap();
    write_sample(tmp.path());
    let dir = tmp.path().join("scenes/000");
    GrayImage::from_pixel(8, 8, Luma([100]))
        .save(dir.join("floor0.png"))
        .unwrap();
    let report = check_dataset(&Dataset::open(tmp.path()).unwrap());
    assert!(!report.ok());
    let p = &report.per_scene[0].problems;
    assert!(
        p.iter()
            .any(|m| m.contains("floor0.png is 8x8 but frame0.png is 16x12")),
        "{p:?}"
    );
    assert!(p.iter().any(|m| m.contains("neither 0 nor 255")), "{p:?}");
}

//! `groundnav train` from LabelMe JSON folders: polygons written from simulator scenes' true
//! floor masks must train exactly the models the masks themselves train.

use assert_cmd::Command;
use image::GrayImage;
use std::path::Path;

fn groundnav() -> Command {
    Command::cargo_bin("groundnav").expect("the groundnav binary is built for tests")
}

/// Maximal runs `[x0, x1)` of `value` in each row, merged down while the next row has the
/// same run: rectangles `[x0, y0, x1, y1)` (pixel edges) that tile exactly the pixels equal
/// to `value`.
fn rectangles(mask: &GrayImage, value: bool) -> Vec<[u32; 4]> {
    let (w, h) = mask.dimensions();
    let at = |x: u32, y: u32| (mask.get_pixel(x, y).0[0] > 127) == value;
    let mut open: Vec<[u32; 4]> = Vec::new();
    let mut done = Vec::new();
    for y in 0..h {
        let mut runs = Vec::new();
        let mut x = 0;
        while x < w {
            if at(x, y) {
                let x0 = x;
                while x < w && at(x, y) {
                    x += 1;
                }
                runs.push((x0, x));
            } else {
                x += 1;
            }
        }
        let mut next = Vec::new();
        for r in open.drain(..) {
            if let Some(i) = runs.iter().position(|&(a, b)| (a, b) == (r[0], r[2])) {
                runs.remove(i);
                next.push([r[0], r[1], r[2], y + 1]);
            } else {
                done.push(r);
            }
        }
        next.extend(runs.into_iter().map(|(a, b)| [a, y, b, y + 1]));
        open = next;
    }
    done.extend(open);
    done
}

fn encode_base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in bytes.chunks(3) {
        let v = (u32::from(c[0]) << 16)
            | (u32::from(*c.get(1).unwrap_or(&0)) << 8)
            | u32::from(*c.get(2).unwrap_or(&0));
        for k in 0..=c.len() {
            s.push(A[((v >> (18 - 6 * k)) & 63) as usize] as char);
        }
    }
    while !s.len().is_multiple_of(4) {
        s.push('=');
    }
    s
}

/// Writes one LabelMe file per scene: odd scenes as floor polygons with the image next to
/// the JSON; even scenes as one "Floor" rectangle over the whole image with "wall"
/// rectangles drawn over the non-floor pixels (holes), the image embedded as base64.
fn write_labelme(scenes: &Path, out: &Path) {
    std::fs::create_dir_all(out.join("images")).unwrap();
    let mut names: Vec<_> = std::fs::read_dir(scenes)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    for (i, name) in names.iter().enumerate() {
        let dir = scenes.join(name);
        let floor = image::open(dir.join("floor0.png")).unwrap().to_luma8();
        let (w, h) = floor.dimensions();
        let frame_bytes = std::fs::read(dir.join("frame0.png")).unwrap();
        let (shapes, image_path, image_data) = if i % 2 == 1 {
            std::fs::write(out.join("images").join(format!("{name}.png")), &frame_bytes).unwrap();
            let shapes: Vec<serde_json::Value> = rectangles(&floor, true)
                .iter()
                .map(|r| {
                    serde_json::json!({"label": "floor", "shape_type": "polygon", "flags": {},
                        "points": [[r[0], r[1]], [r[2], r[1]], [r[2], r[3]], [r[0], r[3]]]})
                })
                .collect();
            (
                shapes,
                format!("images/{name}.png"),
                serde_json::Value::Null,
            )
        } else {
            let mut shapes = vec![
                serde_json::json!({"label": "Floor", "shape_type": "rectangle",
                "points": [[0, 0], [w, h]]}),
            ];
            shapes.extend(rectangles(&floor, false).iter().map(|r| {
                serde_json::json!({"label": "wall", "shape_type": "rectangle",
                    "points": [[r[0], r[1]], [r[2], r[3]]]})
            }));
            (
                shapes,
                "not-here.png".to_string(),
                serde_json::Value::String(encode_base64(&frame_bytes)),
            )
        };
        let doc = serde_json::json!({"version": "5.4.1", "flags": {}, "shapes": shapes,
            "imagePath": image_path, "imageData": image_data,
            "imageHeight": h, "imageWidth": w});
        std::fs::write(out.join(format!("{name}.json")), doc.to_string()).unwrap();
    }
}

/// A temporary folder holding `ds/`, four simulator scenes of seed 5.
fn four_sim_scenes() -> (tempfile::TempDir, std::path::PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    let ds = tmp.path().join("ds");
    groundnav()
        .args(["sim", "dataset", "--seed", "5", "--count", "4", "--out"])
        .arg(&ds)
        .assert()
        .success();
    (tmp, ds)
}

fn train(args: &[&std::ffi::OsStr], out: &Path) -> serde_json::Value {
    let output = groundnav()
        .arg("train")
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let text = std::fs::read_to_string(out.join("segment-models.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

#[test]
fn labelme_polygons_of_the_true_masks_train_the_same_models_as_the_masks() {
    let (tmp, ds) = four_sim_scenes();
    let lm = tmp.path().join("labelme");
    write_labelme(&ds.join("scenes"), &lm);

    let from_masks = train(
        &["--dataset".as_ref(), ds.as_os_str()],
        &tmp.path().join("m1"),
    );
    let from_labelme = train(
        &["--labelme".as_ref(), lm.as_os_str()],
        &tmp.path().join("m2"),
    );
    // Auto-detection: a --dataset folder of *.json files is read as LabelMe.
    let detected = train(
        &["--dataset".as_ref(), lm.as_os_str()],
        &tmp.path().join("m3"),
    );

    // Same superpixels with the same labels in the same order: the same counts and floor
    // share, and then bit-identical SVM, calibration and KDE tables.
    let meta = |m: &serde_json::Value, k: &str| m["metadata"][k].clone();
    assert_eq!(meta(&from_masks, "images"), 4);
    for k in ["superpixels", "floor_share", "kde_points", "cv_accuracy"] {
        assert_eq!(meta(&from_masks, k), meta(&from_labelme, k), "{k}");
    }
    for k in ["svm", "kde", "kde_all", "floor_prior"] {
        assert!(from_masks[k] == from_labelme[k], "{k} differs");
        assert!(
            from_labelme[k] == detected[k],
            "{k} differs (auto-detected)"
        );
    }
    let datasets = meta(&from_labelme, "datasets");
    assert!(
        datasets[0].as_str().unwrap().starts_with("labelme:"),
        "{datasets}"
    );
}

#[test]
fn a_bad_labelme_file_is_an_error_naming_it() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(
        tmp.path().join("broken.json"),
        r#"{"imagePath": "missing.jpg", "shapes": []}"#,
    )
    .unwrap();
    let output = groundnav()
        .arg("train")
        .arg("--labelme")
        .arg(tmp.path())
        .arg("--out")
        .arg(tmp.path().join("m"))
        .output()
        .unwrap();
    assert!(!output.status.success());
    let err = String::from_utf8_lossy(&output.stderr);
    assert!(
        err.contains("broken.json") && err.contains("missing.jpg"),
        "{err}"
    );
}

#[test]
fn quadratic_svm_features_are_trained_recorded_and_used() {
    let (tmp, ds) = four_sim_scenes();
    let out = tmp.path().join("mq");
    let models = train(
        &[
            "--dataset".as_ref(),
            ds.as_os_str(),
            "--svm-features".as_ref(),
            "quadratic".as_ref(),
            "--svm-c".as_ref(),
            "0.05".as_ref(),
        ],
        &out,
    );
    // 41 features standardised, then 41 + 41 * 42 / 2 = 902 for each member's SVM.
    let svm = &models["svm"];
    assert_eq!(svm["feature_map"]["kind"], "quadratic");
    assert_eq!(
        svm["feature_map"]["standardizer"]["mean"]
            .as_array()
            .unwrap()
            .len(),
        41
    );
    for member in svm["members"].as_array().unwrap() {
        assert_eq!(member["svm"]["weights"].as_array().unwrap().len(), 902);
    }
    let params = &models["metadata"]["svm_params"];
    assert_eq!(params["feature_map"], "quadratic");
    assert_eq!(params["svm"]["c"], 0.05);
    // The file is a working model: it segments its own training scenes well.
    let eval = groundnav()
        .args(["eval", "--json", "--dataset"])
        .arg(&ds)
        .arg("--models")
        .arg(out.join("segment-models.json"))
        .output()
        .unwrap();
    assert!(eval.status.success());
    let summary: serde_json::Value = serde_json::from_slice(&eval.stdout).unwrap();
    let iou = summary["mean_iou"].as_f64().unwrap();
    assert!(iou > 0.85, "mean IoU {iou} on the training scenes");

    for bad in ["0", "-1", "nan"] {
        let output = groundnav()
            .args(["train", "--dataset"])
            .arg(&ds)
            .arg(format!("--svm-c={bad}"))
            .arg("--out")
            .arg(tmp.path().join("never"))
            .output()
            .unwrap();
        assert!(!output.status.success(), "--svm-c {bad} accepted");
        let err = String::from_utf8_lossy(&output.stderr);
        assert!(err.contains("--svm-c"), "{err}");
        assert!(!tmp.path().join("never").exists());
    }
}

#[test]
fn the_invariant_feature_set_is_trained_recorded_and_used() {
    let (tmp, ds) = four_sim_scenes();
    let out = tmp.path().join("mi");
    let models = train(
        &[
            "--dataset".as_ref(),
            ds.as_os_str(),
            "--feature-set".as_ref(),
            "invariant".as_ref(),
        ],
        &out,
    );
    // The file names its set and lists the 41 features, then the 14 invariant ones.
    assert_eq!(models["feature_set"], "invariant");
    let names = models["feature_names"].as_array().unwrap();
    assert_eq!(names.len(), 55);
    assert_eq!(
        (names[40].as_str(), names[41].as_str()),
        (Some("height_minus_width"), Some("gw_log_rg"))
    );
    // A working model: `eval` computes the 55 features it needs.
    let eval = groundnav()
        .args(["eval", "--json", "--dataset"])
        .arg(&ds)
        .arg("--models")
        .arg(out.join("segment-models.json"))
        .output()
        .unwrap();
    assert!(
        eval.status.success(),
        "{}",
        String::from_utf8_lossy(&eval.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&eval.stdout).unwrap();
    let iou = summary["mean_iou"].as_f64().unwrap();
    assert!(iou > 0.85, "mean IoU {iou} on the training scenes");
}

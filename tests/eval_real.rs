//! `groundnav eval --labelme` and `groundnav eval-ahead` on small generated frames: the
//! figures that do not depend on the segmenter (the fixed bottom-60 % mask, frames whose labels
//! are all `ignore`, accuracies at extreme thresholds, AUC from the per-image scores) are
//! checked exactly, the rest for consistency between the outputs.

use assert_cmd::Command;
use image::{Rgb, RgbImage};
use std::path::Path;

fn groundnav() -> Command {
    Command::cargo_bin("groundnav").expect("the groundnav binary is built for tests")
}

/// A 64x48 frame: a striped warm wall above row 19, a grey speckled floor below, and
/// optionally a dark box over columns 16..48, rows 30..48 (on the floor, in the middle).
fn frame(box_ahead: bool, seed: u32) -> RgbImage {
    RgbImage::from_fn(64, 48, |x, y| {
        let n = ((x * 7 + y * 13 + seed * 31) % 11) as u8;
        if box_ahead && (16..48).contains(&x) && y >= 30 {
            Rgb([30 + n, 25 + n, 20 + n])
        } else if y < 19 {
            Rgb([200 - ((x / 4) % 2) as u8 * 60, 150, 90 + n])
        } else {
            Rgb([120 + n, 120 + n, 125 + n])
        }
    })
}

fn rect(label: &str, a: [u32; 2], b: [u32; 2]) -> serde_json::Value {
    serde_json::json!({"label": label, "shape_type": "rectangle", "points": [a, b]})
}

/// Writes `NAME.png` and `NAME.json` (LabelMe, image next to it) into `dir`.
fn labelled(dir: &Path, name: &str, img: &RgbImage, shapes: Vec<serde_json::Value>) {
    img.save(dir.join(format!("{name}.png"))).unwrap();
    let doc = serde_json::json!({"version": "5.4.1", "flags": {}, "shapes": shapes,
        "imagePath": format!("{name}.png"), "imageData": null,
        "imageHeight": 48, "imageWidth": 64});
    std::fs::write(dir.join(format!("{name}.json")), doc.to_string()).unwrap();
}

fn read_csv(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

#[test]
fn eval_labelme_scores_against_floor_notfloor_and_ignore_shapes() {
    let tmp = tempfile::tempdir().unwrap();
    let (dir, out) = (tmp.path().join("labelme"), tmp.path().join("out"));
    std::fs::create_dir_all(&dir).unwrap();
    // a: floor exactly the bottom 60 % (rows 19..48 = round(0.4 x 48)..48).
    labelled(
        &dir,
        "a",
        &frame(false, 1),
        vec![rect("floor", [0, 19], [64, 48])],
    );
    // b: the same floor with a box cut out of the middle by a notfloor shape.
    labelled(
        &dir,
        "b",
        &frame(true, 2),
        vec![
            rect("floor", [0, 19], [64, 48]),
            rect("notfloor", [16, 30], [48, 48]),
        ],
    );
    // c: everything uncertain: no pixel is scored.
    labelled(
        &dir,
        "c",
        &frame(false, 3),
        vec![rect("ignore", [0, 0], [64, 48])],
    );
    let run = groundnav()
        .args(["eval", "--labelme"])
        .arg(&dir)
        .arg("--out")
        .arg(&out)
        .args(["--worst", "2", "--json"])
        .assert()
        .success();
    let v: serde_json::Value = serde_json::from_slice(&run.get_output().stdout).unwrap();
    assert_eq!(v["frames"], 3);
    let per = v["per_image"].as_array().unwrap();
    let names: Vec<&str> = per.iter().map(|r| r["file"].as_str().unwrap()).collect();
    assert_eq!(names, ["a.json", "b.json", "c.json"]);
    // The bottom-60 % mask is right on a; on b it takes the box for floor: IoU 1280 / 1856
    // (floor 64 x 29 less the 32 x 18 box, inside the mask's 64 x 29), and every central
    // column (16..48) misses: the labels' floor run there is empty (row 48), the mask's
    // reaches row 19.
    assert_eq!(per[0]["bottom_mask"]["iou"], 1.0);
    assert_eq!(per[0]["bottom_free_row_miss"], 0.0);
    let iou_b = per[1]["bottom_mask"]["iou"].as_f64().unwrap();
    assert!((iou_b - 1280.0 / 1856.0).abs() < 1e-12, "{iou_b}");
    assert_eq!(per[1]["bottom_free_row_miss"], 1.0);
    assert_eq!(per[1]["label_free_space_score"], 1.0);
    // All ignored: IoU and boundary F are 1 whatever the mask; the labels count the ignored
    // pixels as floor, so their free-space score is 0.
    assert_eq!(per[2]["mask"]["iou"], 1.0);
    assert_eq!(per[2]["mask"]["boundary_f"], 1.0);
    assert_eq!(per[2]["bottom_mask"]["iou"], 1.0);
    assert_eq!(per[2]["label_free_space_score"], 0.0);
    // The means are the means of the rows.
    let mean = |f: &dyn Fn(&serde_json::Value) -> f64| per.iter().map(f).sum::<f64>() / 3.0;
    let m_iou = mean(&|r| r["mask"]["iou"].as_f64().unwrap());
    assert!((v["mean_iou"].as_f64().unwrap() - m_iou).abs() < 1e-12);
    let m_miss = mean(&|r| r["free_row_miss"].as_f64().unwrap());
    assert!((v["mean_free_row_miss"].as_f64().unwrap() - m_miss).abs() < 1e-12);
    // On c the labels' floor run reaches the top (row 0), the bottom mask's row 19: all miss.
    assert_eq!(per[2]["bottom_free_row_miss"], 1.0);
    let b_miss = v["bottom_60"]["mean_free_row_miss"].as_f64().unwrap();
    assert!((b_miss - 2.0 / 3.0).abs() < 1e-12, "{b_miss}");
    // The files: a row per image, the two lowest IoUs on the sheet, lowest first.
    assert_eq!(read_csv(&out.join("labelme-per-image.csv")).len(), 3);
    let worst = read_csv(&out.join("labelme-worst.csv"));
    let mut by_iou: Vec<(f64, &str)> = per
        .iter()
        .map(|r| {
            (
                r["mask"]["iou"].as_f64().unwrap(),
                r["file"].as_str().unwrap(),
            )
        })
        .collect();
    by_iou.sort_by(|a, b| a.0.total_cmp(&b.0));
    let sheet_files: Vec<&str> = worst.iter().map(|r| r[1].as_str()).collect();
    assert_eq!(sheet_files, [by_iou[0].1, by_iou[1].1]);
    let sheet = image::open(out.join("labelme-worst.png")).unwrap();
    // Two 320x240 tiles side by side with 4-pixel margins.
    assert_eq!((sheet.width(), sheet.height()), (4 + 2 * 324, 4 + 244));
    assert!(out.join("labelme-summary.json").is_file());
}

/// `DIR/free/` with three open frames and `DIR/blocked/` with three boxed ones.
fn free_blocked(dir: &Path) {
    for (class, boxed) in [("free", false), ("blocked", true)] {
        std::fs::create_dir_all(dir.join(class)).unwrap();
        for i in 0..3 {
            frame(boxed, i)
                .save(dir.join(class).join(format!("{class}-{i}.png")))
                .unwrap();
        }
    }
    // Not an image: skipped.
    std::fs::write(dir.join("free").join("notes.txt"), "x").unwrap();
}

fn ahead(dataset: &Path, out: &Path, threshold: &str) -> serde_json::Value {
    let run = groundnav()
        .arg("eval-ahead")
        .arg("--dataset")
        .arg(dataset)
        .arg("--out")
        .arg(out)
        .arg(format!("--threshold={threshold}"))
        .args(["--worst", "3", "--json"])
        .assert()
        .success();
    serde_json::from_slice(&run.get_output().stdout).unwrap()
}

#[test]
fn eval_ahead_scores_free_and_blocked_frames() {
    let tmp = tempfile::tempdir().unwrap();
    let (ds, out) = (tmp.path().join("ds"), tmp.path().join("out"));
    free_blocked(&ds);
    let v = ahead(&ds, &out, "0.5");
    assert_eq!(
        (v["free"].as_u64(), v["blocked"].as_u64()),
        (Some(3), Some(3))
    );
    let rows = read_csv(&out.join("ahead-per-image.csv"));
    assert_eq!(rows.len(), 6);
    // Parts alternate within each class's sorted list: 0 and 2 in A, 1 in B.
    let parts: Vec<&str> = rows.iter().map(|r| r[2].as_str()).collect();
    assert_eq!(parts, ["A", "B", "A", "A", "B", "A"]);
    // The AUC is the brute-force pair count over the per-image scores (a frame's score is a
    // multiple of 1/96, so four decimals keep every order and tie).
    let score = |class: &str| -> Vec<f64> {
        rows.iter()
            .filter(|r| r[0] == class)
            .map(|r| r[3].parse().unwrap())
            .collect()
    };
    let (pos, neg) = (score("blocked"), score("free"));
    let mut pairs = 0.0;
    for p in &pos {
        for n in &neg {
            pairs += if p > n {
                1.0
            } else if p == n {
                0.5
            } else {
                0.0
            };
        }
    }
    assert!((v["auc"].as_f64().unwrap() - pairs / 9.0).abs() < 1e-12);
    // Accuracy at the threshold: the share of rows called right, each called by score > 0.5.
    for r in &rows {
        let called = if r[3].parse::<f64>().unwrap() > 0.5 {
            "blocked"
        } else {
            "free"
        };
        assert_eq!(r[4], called);
        assert_eq!(r[5], (r[0] == r[4]).to_string());
    }
    let right = rows.iter().filter(|r| r[5] == "true").count() as f64;
    assert!((v["accuracy"].as_f64().unwrap() - right / 6.0).abs() < 1e-12);
    // A threshold above every score calls all free, one below all blocked: half right each.
    assert_eq!(ahead(&ds, &out, "2")["accuracy"], 0.5);
    assert_eq!(ahead(&ds, &out, "-1")["accuracy"], 0.5);
    // The sheet: the three frames called most wrongly, three tiles in a row.
    assert_eq!(read_csv(&out.join("ahead-worst.csv")).len(), 3);
    let sheet = image::open(out.join("ahead-worst.png")).unwrap();
    assert_eq!((sheet.width(), sheet.height()), (4 + 3 * 324, 4 + 244));
}

#[test]
fn eval_ahead_needs_both_folders() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(tmp.path().join("free")).unwrap();
    frame(false, 0).save(tmp.path().join("free/a.png")).unwrap();
    let out = groundnav()
        .arg("eval-ahead")
        .arg("--dataset")
        .arg(tmp.path())
        .arg("--out")
        .arg(tmp.path().join("out"))
        .assert()
        .failure();
    let err = String::from_utf8_lossy(&out.get_output().stderr).into_owned();
    assert!(err.contains("blocked"), "{err}");
}

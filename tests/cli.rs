//! The real `groundnav` binary on real files.

use assert_cmd::Command;
use std::path::PathBuf;

fn groundnav() -> Command {
    Command::cargo_bin("groundnav").expect("the groundnav binary is built for tests")
}

/// Renders `count` simulator scenes of `seed` into `out` (a DATASET.md folder).
fn sim_dataset(seed: u32, count: u32, out: &std::path::Path) {
    groundnav()
        .args(["sim", "dataset", "--seed", &seed.to_string()])
        .args(["--count", &count.to_string(), "--out"])
        .arg(out)
        .assert()
        .success();
}

/// Runs `groundnav ARGS... PATH`, requires success and parses its standard output as JSON.
fn json_of(args: &[&str], path: &std::path::Path) -> serde_json::Value {
    let output = groundnav().args(args).arg(path).output().unwrap();
    assert!(
        output.status.success(),
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).unwrap()
}

/// Runs `command`, requires it to fail and returns its exit code and standard error.
fn failure(command: &mut Command) -> (Option<i32>, String) {
    let output = command.output().unwrap();
    assert!(!output.status.success(), "succeeded: {command:?}");
    (
        output.status.code(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

/// Scene `index` of simulator seed 2 (a seed the default models were not trained on), written
/// under `dir` by `groundnav sim dataset`; the scene's folder. The suite needs nothing beside
/// the repository.
fn held_out_scene(index: u32, dir: &std::path::Path) -> PathBuf {
    groundnav()
        .args([
            "sim",
            "dataset",
            "--seed",
            "2",
            "--first",
            &index.to_string(),
        ])
        .args(["--count", "1", "--out"])
        .arg(dir)
        .assert()
        .success();
    dir.join(format!("scenes/{index:03}"))
}

#[test]
fn sim_dataset_writes_scenes_that_pass_the_check() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("ds");
    sim_dataset(21, 2, &out);
    for scene in ["000", "001"] {
        for f in [
            "frame0.png",
            "frame1.png",
            "floor0.png",
            "depth0.png",
            "map.png",
            "meta.json",
        ] {
            assert!(
                out.join("scenes").join(scene).join(f).is_file(),
                "{scene}/{f} missing"
            );
        }
    }
    let report = json_of(&["dataset", "check", "--json"], &out);
    assert_eq!(report["scenes"], 2);
    assert_eq!(report["scenes_with_problems"], 0);
    let floor = report["mean_floor_fraction"].as_f64().unwrap();
    assert!((0.1..0.95).contains(&floor), "floor fraction {floor}");
}

#[test]
fn small_robot_scenes_pass_the_check_and_say_what_camera_took_them() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("ds");
    groundnav()
        .args(["sim", "dataset", "--seed", "4", "--count", "3"])
        .args(["--style", "small-robot", "--view", "near-obstacle", "--out"])
        .arg(&out)
        .assert()
        .success();
    let report = json_of(&["dataset", "check", "--json"], &out);
    assert_eq!(report["scenes"], 3);
    assert_eq!(report["scenes_with_problems"], 0);
    for scene in ["000", "001", "002"] {
        let dir = out.join("scenes").join(scene);
        let meta: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("meta.json")).unwrap()).unwrap();
        assert_eq!(meta["style"], "small_robot");
        let (w, h) = (
            meta["width"].as_u64().unwrap(),
            meta["height"].as_u64().unwrap(),
        );
        assert!(
            [(224, 224), (320, 240), (640, 480)].contains(&(w, h)),
            "{w}x{h}"
        );
        let frame = image::open(dir.join("frame0.png")).unwrap();
        assert_eq!((frame.width() as u64, frame.height() as u64), (w, h));
        let height = meta["camera"]["height_m"].as_f64().unwrap();
        assert!((0.05..=0.30).contains(&height), "{height}");
    }
}

#[test]
fn a_broken_dataset_fails_the_check_naming_scene_and_file() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("ds");
    groundnav()
        .args(["sim", "dataset", "--seed", "3", "--count", "1", "--out"])
        .arg(&out)
        .assert()
        .success();
    let scene = out.join("scenes/000");
    std::fs::remove_file(scene.join("frame0.png")).unwrap();
    std::fs::write(scene.join("meta.json"), b"{ not json").unwrap();
    let output = groundnav()
        .args(["dataset", "check"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(1));
    let text = String::from_utf8_lossy(&output.stdout);
    assert!(text.contains("scene 000: frame0.png is missing"), "{text}");
    assert!(text.contains("scene 000: meta.json is malformed"), "{text}");
}

#[test]
fn a_bad_threshold_shift_is_refused_before_any_work() {
    let (_, err) = failure(
        groundnav()
            .args(["eval", "--dataset", "no-such-dir", "--adaptive-threshold"])
            .args(["--threshold-max-shift", "2"]),
    );
    assert!(
        err.contains("--threshold-max-shift must be between 0 and 1"),
        "{err}"
    );
    // The shift means nothing without the per-frame threshold.
    let (code, err) = failure(
        groundnav()
            .args(["eval", "--dataset", "no-such-dir"])
            .args(["--threshold-max-shift", "0.1"]),
    );
    assert_eq!(code, Some(2));
    assert!(err.contains("--adaptive-threshold"), "{err}");
}

#[test]
fn eval_depth_models_need_the_segment_prior() {
    let tmp = tempfile::tempdir().unwrap();
    let (_, err) = failure(
        groundnav()
            .args(["eval-depth", "--dataset"])
            .arg(tmp.path())
            .args(["--prior", "mask", "--models", "models/segment-models.json"]),
    );
    assert!(err.contains("--models is for --prior segment"), "{err}");
}

#[test]
fn not_a_dataset_is_a_clear_error() {
    let tmp = tempfile::tempdir().unwrap();
    let (code, err) = failure(groundnav().args(["dataset", "check"]).arg(tmp.path()));
    assert_eq!(code, Some(2));
    assert!(err.contains("is not a dataset"), "{err}");
}

#[test]
fn sim_render_rejects_a_camera_outside_the_room() {
    let tmp = tempfile::tempdir().unwrap();
    let output = groundnav()
        .args([
            "sim", "render", "--room", "1", "--x=-5", "--y", "1", "--out",
        ])
        .arg(tmp.path())
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("outside room 1"));
}

#[test]
fn sim_render_writes_a_view_with_truth() {
    let tmp = tempfile::tempdir().unwrap();
    groundnav()
        .args(["sim", "render", "--room", "4", "--out"])
        .arg(tmp.path())
        .assert()
        .success();
    let frame = image::open(tmp.path().join("frame.png")).unwrap();
    assert_eq!((frame.width(), frame.height()), (640, 480));
    let depth = image::open(tmp.path().join("depth.png")).unwrap();
    assert!(matches!(depth, image::DynamicImage::ImageLuma16(_)));
}

/// `--style small-robot` renders the small-robot room of the seed: room 5000019 has a wooden
/// threshold 9 cm deep across the door in its wall at x = 3.87 m (centre (3.82, 1.18)), which
/// the classic room of the seed has not. Facing it from 0.7 m, the floor ends ~8 pixels lower
/// in the image (the threshold's foot at 0.63 m instead of the wall's at 0.72 m), and the
/// truth map holds the threshold.
#[test]
fn sim_render_small_robot_style_renders_the_door_threshold() {
    let tmp = tempfile::tempdir().unwrap();
    let render = |style: &str| {
        let out = tmp.path().join(style);
        groundnav()
            .args([
                "sim", "render", "--room", "5000019", "--x", "3.15", "--y", "1.18",
            ])
            .args(["--yaw-deg", "0", "--height-m", "0.08", "--pitch-deg", "12"])
            .args(["--style", style, "--out"])
            .arg(&out)
            .assert()
            .success();
        let floor = image::open(out.join("floor.png")).unwrap().to_luma8();
        // The topmost floor row of the middle column.
        let top = (0..floor.height())
            .find(|&r| floor.get_pixel(320, r).0[0] > 0)
            .unwrap();
        let map = image::open(out.join("map.png")).unwrap().to_luma8();
        (top, map)
    };
    let (classic_top, classic_map) = render("classic");
    let (small_top, small_map) = render("small-robot");
    assert!(
        (4..=14).contains(&(small_top as i64 - classic_top as i64)),
        "floor starts at row {small_top} with the threshold, {classic_top} without"
    );
    let room = groundnav_sim::room::Room::generate(5000019);
    let [col, row] = groundnav_sim::truth::room_to_map_px(&room, 3.82, 1.18);
    let at = |m: &image::GrayImage| m.get_pixel(col.round() as u32, row.round() as u32).0[0];
    assert_eq!(
        (at(&classic_map), at(&small_map)),
        (255, 0),
        "free without, blocked with"
    );
}

/// The report's planning map, as the planner's own tests keep it.
fn seed_map() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("crates/groundnav-plan/tests/data/seed-map.json")
}

#[test]
fn plan_of_the_seed_scenario_visits_every_goal_without_collision() {
    let tmp = tempfile::tempdir().unwrap();
    let png = tmp.path().join("plan.png");
    let output = groundnav()
        .args(["plan", "--json", "--scenario"])
        .arg(seed_map())
        .arg("--out")
        .arg(&png)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let visited: Vec<&str> = report["regions_visited"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    for goal in ["g1", "g2", "g3"] {
        assert!(visited.contains(&goal), "{visited:?}");
    }
    assert_eq!(visited.last(), Some(&"s"), "{visited:?}");
    assert_eq!(report["collisions"], 0);
    let img = image::open(&png).unwrap();
    assert!(img.width() >= 100 && img.height() >= 100);
}

#[test]
fn plan_with_a_bad_formula_points_at_the_column() {
    let output = groundnav()
        .args(["plan", "--scenario"])
        .arg(seed_map())
        .args(["--ltl", "<> g1 && ("])
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(2));
    let err = String::from_utf8_lossy(&output.stderr);
    assert!(err.contains("column"), "{err}");
}

#[test]
fn segment_with_the_embedded_models_finds_the_floor_of_a_held_out_frame() {
    let tmp = tempfile::tempdir().unwrap();
    // Scene 5 of seed 2: `groundnav eval` finds its floor with IoU 0.97.
    let scene = held_out_scene(5, &tmp.path().join("ds"));
    let output = groundnav()
        .arg("segment")
        .arg(scene.join("frame0.png"))
        .arg("--out")
        .arg(tmp.path())
        .arg("--overlay")
        .arg("--cues")
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let mask = image::open(tmp.path().join("frame0.png"))
        .unwrap()
        .to_luma8();
    let truth = image::open(scene.join("floor0.png")).unwrap().to_luma8();
    assert_eq!(mask.dimensions(), truth.dimensions());
    let (mut inter, mut union) = (0u64, 0u64);
    for (m, t) in mask.iter().zip(truth.iter()) {
        let (m, t) = (*m >= 128, *t >= 128);
        inter += (m && t) as u64;
        union += (m || t) as u64;
    }
    let iou = inter as f64 / union as f64;
    assert!(iou > 0.85, "IoU {iou}");
    assert!(tmp.path().join("frame0-overlay.png").is_file());
    // The cue picture: eight 640x480 panels (the frame is at the working size) with 4-pixel
    // gutters; the third of the second row is the final mask that was written, the fourth the
    // frame itself.
    let cues = image::open(tmp.path().join("frame0-cues.png"))
        .unwrap()
        .to_rgb8();
    assert_eq!(cues.dimensions(), (4 * 640 + 12, 2 * 480 + 4));
    let panel = |col: u32| image::imageops::crop_imm(&cues, col * 644, 484, 640, 480).to_image();
    assert_eq!(image::DynamicImage::ImageRgb8(panel(2)).to_luma8(), mask);
    let frame = image::open(scene.join("frame0.png")).unwrap().to_rgb8();
    assert_eq!(panel(3), frame);
}

/// The accuracy bar, end to end: the embedded default models on the 20 simulator scenes
/// of seed 2 (never trained on; the models were trained on seeds 1 and 3) reach a mean IoU of
/// 0.93, and each refinement beats what it refines: the final mask beats the generic mask, which
/// beats each single cue.
#[test]
fn the_default_models_reach_the_iou_bar_on_held_out_simulator_scenes() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("held-out");
    sim_dataset(2, 20, &out);
    let report = json_of(&["eval", "--json", "--dataset"], &out);
    assert_eq!(report["scenes"], 20);
    let iou = report["mean_iou"].as_f64().unwrap();
    assert!(iou >= 0.93, "mean IoU {iou}");
    let ablation = &report["ablation_mean_iou"];
    let generic = ablation["generic"].as_f64().unwrap();
    assert!(iou > generic, "final {iou} against generic {generic}");
    for cue in ["wa_only", "wb_only", "wc_only"] {
        let single = ablation[cue].as_f64().unwrap();
        assert!(generic > single, "generic {generic} against {cue} {single}");
    }
    // Per-stage medians: each stage is part of every frame's total, so its median is at most
    // the median total.
    let stages = &report["median_stage_ms"];
    let total = stages["total"].as_f64().unwrap();
    assert_eq!(total, report["median_total_ms"].as_f64().unwrap());
    let mut sum = 0.0;
    for stage in [
        "resize",
        "slic",
        "features",
        "svm_kde",
        "geometry",
        "canny",
        "geometry_after_canny",
        "fusion",
        "gmm",
        "cut",
        "output",
    ] {
        let ms = stages[stage].as_f64().unwrap();
        assert!((0.0..=total).contains(&ms), "{stage}: {ms} ms of {total}");
        sum += ms;
    }
    assert!(
        stages["slic"].as_f64().unwrap() > 0.0 && sum > 0.5 * total,
        "{stages}"
    );
}

/// Issue #4's depth bar, end to end: flow seeded by the default models' own masks on the 20
/// simulator pairs of seed 2 (held out), with the prior check (the default): AbsRel at most
/// 0.10 on valid pixels within 4 m, at least half of them valid and at least half of the
/// floor-boundary columns valid; without the check this set's AbsRel is 0.113.
#[test]
fn depth_with_the_segmentation_prior_reaches_the_bar_on_held_out_simulator_pairs() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("held-out");
    sim_dataset(2, 20, &out);
    let args = ["eval-depth", "--prior", "segment", "--json", "--dataset"];
    let all = &json_of(&args, &out)["all"];
    let abs_rel = all["abs_rel"].as_f64().unwrap();
    let coverage = all["coverage"].as_f64().unwrap();
    let boundary = all["boundary_valid_fraction"].as_f64().unwrap();
    assert!(abs_rel <= 0.10, "AbsRel {abs_rel}");
    assert!(coverage >= 0.5, "coverage {coverage}");
    assert!(boundary >= 0.5, "boundary columns valid {boundary}");
}

/// Valid pixels of a `depth.png` (16-bit millimetres, 0 = invalid).
fn valid_depth_pixels(dir: &std::path::Path) -> usize {
    let depth = image::open(dir.join("depth.png")).unwrap().into_luma16();
    depth.pixels().filter(|p| p.0[0] > 0).count()
}

/// AbsRel of a `depth.png` against the scene's true `depth0.png` on the valid pixels whose
/// truth lies within 4 m, and the number of those pixels.
fn abs_rel_against_truth(dir: &std::path::Path, scene: &std::path::Path) -> (f64, usize) {
    let depth = image::open(dir.join("depth.png")).unwrap().into_luma16();
    let truth = image::open(scene.join("depth0.png")).unwrap().into_luma16();
    let (mut sum, mut n) = (0.0, 0usize);
    for (p, t) in depth.pixels().zip(truth.pixels()) {
        let (p, t) = (p.0[0] as f64, t.0[0] as f64);
        if p > 0.0 && t > 0.0 && t <= 4000.0 {
            sum += (p - t).abs() / t;
            n += 1;
        }
    }
    (sum / n.max(1) as f64, n)
}

/// The depth of a pair as a client gets it: the floor mask from the default models'
/// segmentation, not the truth. On scene 3 of seed 2 the flow of a wall column far from any
/// confirmed floor boundary follows the prior rather than the frames; the prior check (the
/// default) marks those pixels invalid and the rest is nearer the truth (`groundnav
/// eval-depth --prior segment` gives AbsRel 0.28 with the check, 0.40 without).
#[test]
fn the_prior_check_removes_pixels_the_prior_decided_and_brings_depth_nearer_the_truth() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = held_out_scene(3, &tmp.path().join("ds"));
    let masks = tmp.path().join("masks");
    groundnav()
        .arg("segment")
        .arg(scene.join("frame0.png"))
        .arg("--out")
        .arg(&masks)
        .assert()
        .success();
    let run = |out: &std::path::Path, check: bool| {
        let mut c = groundnav();
        c.arg("depth")
            .arg(scene.join("frame0.png"))
            .arg(scene.join("frame1.png"))
            .args(["--baseline", "0.1", "--direction", "right", "--intrinsics"])
            .arg(scene.join("meta.json"))
            .arg("--floor")
            .arg(masks.join("frame0.png"))
            .arg("--out")
            .arg(out);
        if !check {
            c.arg("--no-prior-check");
        }
        c.assert().success();
        for f in ["depth.png", "depth_colour.png", "flow.png", "validity.png"] {
            assert!(out.join(f).is_file(), "{f} missing");
        }
        (
            valid_depth_pixels(out),
            abs_rel_against_truth(out, &scene).0,
        )
    };
    let (plain, plain_abs_rel) = run(&tmp.path().join("plain"), false);
    let (checked, checked_abs_rel) = run(&tmp.path().join("checked"), true);
    assert!(plain > 640 * 480 / 4, "{plain} valid without the check");
    assert!(
        checked < plain * 95 / 100,
        "the check keeps {checked} of {plain} pixels"
    );
    assert!(
        checked_abs_rel < 0.8 * plain_abs_rel,
        "AbsRel {checked_abs_rel} with the check, {plain_abs_rel} without"
    );
}

#[test]
fn a_pan_servo_beyond_its_range_is_refused_before_any_work() {
    for bad in ["86", "-1", "nan"] {
        let flag = format!("--camera-max-pan-deg={bad}");
        let (code, err) = failure(groundnav().args(["sim", "drive", "--room", "1", &flag]));
        assert_eq!(code, Some(2), "{bad}: {err}");
        assert!(err.contains("--camera-max-pan-deg must be"), "{bad}: {err}");
    }
}

#[test]
fn a_bad_overhang_factor_is_refused_before_any_work() {
    for bad in ["1", "0.5", "-2", "nan", "inf"] {
        let flag = format!("--overhang-min-factor={bad}");
        let (code, err) = failure(groundnav().args(["sim", "drive", "--room", "1", &flag]));
        assert_eq!(code, Some(2), "{bad}: {err}");
        assert!(
            err.contains("--overhang-min-factor must be"),
            "{bad}: {err}"
        );
        let (code, err) = failure(groundnav().args(["serve", "--bind", "127.0.0.1:0", &flag]));
        assert_eq!(code, Some(2), "{bad}: {err}");
        assert!(
            err.contains("--overhang-min-factor must be"),
            "{bad}: {err}"
        );
    }
}

#[test]
fn no_overhangs_and_an_overhang_factor_are_refused_together() {
    let (code, err) = failure(groundnav().args([
        "sim",
        "drive",
        "--room",
        "1",
        "--no-overhangs",
        "--overhang-min-factor",
        "2",
    ]));
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("cannot be used with"), "{err}");
}

/// The first line `groundnav serve` logs, with `GROUNDNAV_SPREAD_LONE_JOBS` set to `spread`
/// (unset when `None`); the server is killed once it has logged it.
fn serve_startup_line(spread: Option<&str>) -> String {
    use std::io::BufRead;
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_groundnav"));
    cmd.args(["serve", "--bind", "127.0.0.1:0"])
        .env_remove("GROUNDNAV_SPREAD_LONE_JOBS")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null());
    if let Some(v) = spread {
        cmd.env("GROUNDNAV_SPREAD_LONE_JOBS", v);
    }
    let mut child = cmd.spawn().unwrap();
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    child.kill().unwrap();
    child.wait().unwrap();
    line
}

#[test]
fn serve_spreads_lone_jobs_only_when_told_by_its_environment() {
    let one = serve_startup_line(None);
    assert!(one.contains("lone_jobs=OneCore"), "{one}");
    // Piped, the log has no colour codes.
    assert!(!one.contains('\u{1b}'), "{one}");
    let spread = serve_startup_line(Some("true"));
    assert!(spread.contains("lone_jobs=Spread"), "{spread}");
    let off = serve_startup_line(Some("false"));
    assert!(off.contains("lone_jobs=OneCore"), "{off}");
}

/// The commands that take the map-clearing flags, up to the flags.
const MAP_CLEARING_COMMANDS: [&[&str]; 2] = [
    &["sim", "drive", "--room", "1"],
    &["serve", "--bind", "127.0.0.1:0"],
];

#[test]
fn a_bad_map_clearing_distance_is_refused_before_any_work() {
    for bad in ["-1", "nan", "inf"] {
        let flag = format!("--map-clear-beyond-m={bad}");
        let keep = format!("--map-clear-keep-seen-within-m={bad}");
        for cmd in MAP_CLEARING_COMMANDS {
            let (code, err) = failure(groundnav().args(cmd).arg(&flag));
            assert_eq!(code, Some(2), "{bad}: {err}");
            assert!(err.contains("--map-clear-beyond-m must be"), "{bad}: {err}");
            let (code, err) = failure(
                groundnav()
                    .args(cmd)
                    .args(["--map-clear-beyond-m=0.5", &keep]),
            );
            assert_eq!(code, Some(2), "{bad}: {err}");
            assert!(
                err.contains("--map-clear-keep-seen-within-m must be"),
                "{bad}: {err}"
            );
        }
    }
    // Keeping what was seen near means nothing without forgetting the far obstacles.
    for cmd in MAP_CLEARING_COMMANDS {
        let (code, err) = failure(
            groundnav()
                .args(cmd)
                .arg("--map-clear-keep-seen-within-m=1.0"),
        );
        assert_eq!(code, Some(2), "{err}");
        assert!(err.contains("--map-clear-beyond-m"), "{err}");
    }
}

/// `eval-drive` runs each room as `sim drive` would (the same seeded drive: the same frames,
/// poses, collisions and map), keeps the order given, and tallies them.
#[test]
fn eval_drive_drives_each_room_as_sim_drive_does_and_tallies_them() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("eval");
    let report = json_of(
        &[
            "eval-drive",
            "--rooms",
            "5,4",
            "--max-frames",
            "6",
            "--jobs",
            "2",
            "--json",
            "--out",
        ],
        &out,
    );
    let written: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("eval-drive.json")).unwrap()).unwrap();
    assert_eq!(written, report);
    let rooms = report["rooms"].as_array().unwrap();
    assert_eq!(
        rooms.iter().map(|r| r["room"].as_u64()).collect::<Vec<_>>(),
        [Some(5), Some(4)]
    );
    for r in rooms {
        let room = r["room"].as_u64().unwrap();
        let alone = json_of(
            &[
                "sim",
                "drive",
                "--room",
                &room.to_string(),
                "--max-frames",
                "6",
                "--json",
                "--out",
            ],
            &dir.path().join(format!("alone-{room}")),
        );
        let s = &r["summary"];
        for field in [
            "frames",
            "collisions",
            "goals_reached",
            "mission_done",
            "distance_m",
            "odometry_error_m",
            "map_iou_free",
            "map_cells_compared",
            "ended_by",
        ] {
            assert_eq!(s[field], alone[field], "room {room}, {field}");
        }
        assert_eq!(s["frames"], 6, "room {room}");
        // Six frames are not a mission: not clean, not done.
        assert_eq!(r["clean"], false);
        assert!(r["error"].is_null(), "{r}");
        for file in [
            "summary.json",
            "trajectory.json",
            "drive.png",
            "map_true.png",
        ] {
            assert!(
                out.join(format!("room-{room}")).join(file).is_file(),
                "room {room}: {file}"
            );
        }
    }
    let t = &report["tally"];
    assert_eq!(t["rooms"], 2);
    assert_eq!(t["clean"], 0);
    assert_eq!(t["not_done"], 2);
    assert_eq!(t["failed"], 0);
    assert_eq!(t["frames_without_answer"], 0);
}

#[test]
fn a_bad_room_list_is_refused_before_any_drive() {
    let dir = tempfile::tempdir().unwrap();
    for (rooms, expected) in [
        ("5-1", "runs backwards"),
        ("1,x", "`x` is not a room seed"),
        ("", "empty"),
        ("2,2", "named twice"),
    ] {
        let out = dir.path().join("never");
        let (code, err) = failure(
            groundnav()
                .args(["eval-drive", "--rooms", rooms, "--out"])
                .arg(&out),
        );
        assert_eq!(code, Some(2), "{rooms}: {err}");
        assert!(err.contains(expected), "{rooms}: {err}");
        assert!(!out.exists(), "{rooms}: the output folder was made");
    }
    let out = dir.path().join("never");
    let (code, err) = failure(
        groundnav()
            .args(["eval-drive", "--rooms", "1-3", "--max-frames", "0", "--out"])
            .arg(&out),
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--max-frames must be at least 1"), "{err}");
    assert!(!out.exists());
    let (code, err) = failure(
        groundnav()
            .args([
                "eval-drive",
                "--rooms",
                "1-3",
                "--require-clean",
                "4",
                "--out",
            ])
            .arg(&out),
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("more clean rooms than the 3"), "{err}");
    assert!(!out.exists());
}

/// `--require-clean` turns the tally into an exit code: six frames are no mission, so a room
/// required clean fails the bar (exit 1), and none required passes it.
#[test]
fn eval_drive_exits_with_1_when_fewer_rooms_are_clean_than_required() {
    let dir = tempfile::tempdir().unwrap();
    let args = |k: &str, out: &str| {
        let mut c = groundnav();
        c.args(["eval-drive", "--rooms", "5", "--max-frames", "6"])
            .args(["--require-clean", k, "--out"])
            .arg(dir.path().join(out));
        c
    };
    let (code, err) = failure(&mut args("1", "one"));
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("bar not met: 0 of 1 rooms clean, 1 required"),
        "{err}"
    );
    assert!(dir.path().join("one/eval-drive.json").is_file());
    let output = args("0", "none").output().unwrap();
    assert!(output.status.success());
    assert!(
        String::from_utf8_lossy(&output.stderr).contains("bar met: 0 of 1 rooms clean, 0 required")
    );
}

//! `groundnav segment --previous FILE --motion DX,DY,DYAW`: the plane cue from the command line.

use assert_cmd::Command;
use groundnav_core::camera::{CameraMount, CameraPose, Intrinsics, Pose2};
use groundnav_sim::{RenderParams, Simulator};

/// A simulator pair (room 1), one car step of 6.2 cm, 1.2 mm, 0.04 rad apart, as PNG files.
fn pair(dir: &std::path::Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let sim = Simulator::new(1);
    let e = sim.room.extent;
    let cam = CameraPose {
        pose: Pose2::new(e[0] as f64 * 0.3, e[1] as f64 * 0.5, 0.0),
        mount: CameraMount {
            height_m: 0.10,
            pitch_rad: 10f64.to_radians(),
        },
    };
    let k = Intrinsics::raspberry_pi_640x480();
    let (a, b) = sim.render_step(&cam, [0.062, 0.0012, 0.04], &k, &RenderParams::default());
    let (pa, pb) = (dir.join("a.png"), dir.join("b.png"));
    a.rgb.save(&pa).unwrap();
    b.rgb.save(&pb).unwrap();
    (pa, pb)
}

/// With a given motion, the JSON line echoes it (not estimated) and the cue covers part of the
/// frame; `--cues` writes the cue's picture at 320x240; without `--previous` there is no cue.
/// A motion of two numbers, or `--motion` without `--previous`, is refused with a clear error.
#[test]
fn segment_with_a_previous_frame_and_a_motion_fuses_the_plane_cue() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = pair(tmp.path());
    let out = Command::cargo_bin("groundnav")
        .unwrap()
        .arg("segment")
        .arg(&b)
        .arg("--previous")
        .arg(&a)
        .args(["--motion", "0.062,0.0012,0.04", "--json", "--cues", "--out"])
        .arg(tmp.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let line: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&out.stdout).trim()).unwrap();
    let plane = &line["plane_cue"];
    assert_eq!(plane["estimated"], false);
    assert_eq!(plane["motion"], serde_json::json!([0.062, 0.0012, 0.04]));
    assert!(plane["coverage"].as_f64().unwrap() > 0.01, "{plane}");
    let picture = image::open(tmp.path().join("b-plane.png")).unwrap();
    assert_eq!((picture.width(), picture.height()), (320, 240));
    let plain = Command::cargo_bin("groundnav")
        .unwrap()
        .arg("segment")
        .arg(&b)
        .args(["--json", "--out"])
        .arg(tmp.path())
        .output()
        .unwrap();
    let line: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&plain.stdout).trim()).unwrap();
    assert!(line["plane_cue"].is_null());
    for bad in [
        vec!["--previous", a.to_str().unwrap(), "--motion", "0.06,0.01"],
        vec!["--motion", "0.06,0.01,0.02"],
    ] {
        let out = Command::cargo_bin("groundnav")
            .unwrap()
            .arg("segment")
            .arg(&b)
            .args(&bad)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{bad:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            err.contains("DX,DY,DYAW") || err.contains("--previous"),
            "{err}"
        );
    }
}

//! `sim drive --record`, `replay` and `map export` on a short simulated drive: the MCAP opens
//! with the official `mcap` reader with every topic once per frame, the replay reproduces the
//! drive's commands exactly and fails on an altered command, the exported map loads as a
//! map_server map of the drive's map.

use assert_cmd::Command;
use groundnav_core::grid::{Cell, OccupancyGrid};
use groundnav_record::topics;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn groundnav() -> Command {
    Command::cargo_bin("groundnav").unwrap()
}

/// Frames of the drive: a few, so the test is quick.
const FRAMES: u64 = 11;

/// One recorded drive shared by the tests: its output folder, recording and summary.
struct Drive {
    _dir: tempfile::TempDir,
    out: PathBuf,
    mcap: PathBuf,
    frames: u64,
}

fn drive() -> &'static Drive {
    static DRIVE: OnceLock<Drive> = OnceLock::new();
    DRIVE.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("drive");
        let mcap = dir.path().join("rec").join("drive.mcap");
        let run = groundnav()
            .args(["sim", "drive", "--room", "2", "--json"])
            .args(["--max-frames", &FRAMES.to_string()])
            .arg("--out")
            .arg(&out)
            .arg("--record")
            .arg(&mcap)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(run.status.success(), "{stderr}");
        assert!(stderr.contains("recorded"), "{stderr}");
        assert!(!stderr.contains("warning"), "{stderr}");
        let summary: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
        let frames = summary["frames"].as_u64().unwrap();
        assert_eq!(frames, FRAMES, "{summary}");
        Drive {
            _dir: dir,
            out,
            mcap,
            frames,
        }
    })
}

#[test]
fn the_recording_holds_every_topic_once_per_frame_for_the_official_reader() {
    let d = drive();
    let bytes = std::fs::read(&d.mcap).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary at close");
    let stats = summary.stats.as_ref().unwrap();
    let mut counts = BTreeMap::new();
    for (id, ch) in &summary.channels {
        let schema = ch.schema.as_ref().unwrap();
        let (_, name, encoding) = topics::TOPICS
            .iter()
            .find(|t| t.0 == ch.topic)
            .unwrap_or_else(|| panic!("unexpected topic {}", ch.topic));
        assert_eq!(
            (schema.name.as_str(), ch.message_encoding.as_str()),
            (*name, *encoding)
        );
        counts.insert(ch.topic.as_str(), stats.channel_message_counts[id]);
    }
    // Every topic but the session's once a frame.
    let per_frame: Vec<&str> = topics::TOPICS[1..].iter().map(|t| t.0).collect();
    for &t in &per_frame {
        assert_eq!(counts.get(t), Some(&d.frames), "{t}: {counts:?}");
    }
    assert_eq!(counts.get(topics::SESSION), Some(&1));
    assert_eq!(counts.len(), per_frame.len() + 1, "{counts:?}");
    // The camera messages are the JPEG frames the car sent, in time order.
    let mut last = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        assert!(m.log_time >= last);
        last = m.log_time;
    }
    let rec = groundnav_record::read_files(std::slice::from_ref(&d.mcap)).unwrap();
    assert_eq!(rec.session.source, "sim drive");
    assert!(
        rec.frames
            .iter()
            .all(|f| f.image.starts_with(&[0xFF, 0xD8]))
    );
    let seqs: Vec<u64> = rec.frames.iter().map(|f| f.header.seq).collect();
    assert_eq!(seqs, (1..=d.frames).collect::<Vec<_>>());
}

#[test]
fn replay_reproduces_the_drive_exactly() {
    let d = drive();
    let run = groundnav().arg("replay").arg(&d.mcap).output().unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let want = format!("commands {0} of {0} identical", d.frames);
    assert!(stdout.contains(&want), "{stdout}");
    assert!(stdout.contains("masks IoU min 1.0000"), "{stdout}");
    let json = groundnav()
        .args(["replay", "--json"])
        .arg(&d.mcap)
        .output()
        .unwrap();
    let report: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    assert_eq!(report["commands_differing"], 0);
    assert_eq!(report["stepped"], d.frames);
}

/// A copy of `from` in which frame `seq`'s command steers 0.1 rad more.
fn alter_command(from: &Path, to: &Path, seq: u64) {
    let bytes = std::fs::read(from).unwrap();
    let file = std::io::BufWriter::new(std::fs::File::create(to).unwrap());
    let mut w = mcap::Writer::new(file).unwrap();
    let mut altered = false;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let mut m = m.unwrap();
        if m.channel.topic == topics::COMMAND {
            let mut c: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            if c["seq"] == seq {
                let s = c["steering_rad"].as_f64().unwrap();
                c["steering_rad"] = (s + 0.1).into();
                m.data = serde_json::to_vec(&c).unwrap().into();
                altered = true;
            }
        }
        w.write(&m).unwrap();
    }
    w.finish().unwrap();
    assert!(altered);
}

#[test]
fn replay_reports_an_altered_command_and_fails() {
    let d = drive();
    let dir = tempfile::tempdir().unwrap();
    let altered = dir.path().join("altered.mcap");
    alter_command(&d.mcap, &altered, 5);
    let run = groundnav().arg("replay").arg(&altered).output().unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert_eq!(run.status.code(), Some(1), "{stdout}");
    let want = format!(
        "commands {} of {} identical, first differing at seq 5",
        d.frames - 1,
        d.frames
    );
    assert!(stdout.contains(&want), "{stdout}");
    assert!(stdout.contains("DIFFERENT"), "{stdout}");
    // Within a tolerance larger than the change it passes.
    let run = groundnav()
        .args(["replay", "--tolerance", "0.2"])
        .arg(&altered)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stdout)
    );
}

/// Reads a map_server map as map_server does (trinary, negate 0): the YAML's fields and the
/// PGM's cells, row 0 at the bottom.
fn load_map_server(yaml: &Path) -> (BTreeMap<String, String>, usize, usize, Vec<Cell>) {
    let text = std::fs::read_to_string(yaml).unwrap();
    let doc = &yaml_rust2::YamlLoader::load_from_str(&text).unwrap()[0];
    let mut fields = BTreeMap::new();
    for (k, v) in doc.as_hash().unwrap() {
        let value = match v {
            yaml_rust2::Yaml::Array(a) => format!(
                "{:?}",
                a.iter().map(|x| x.as_f64().unwrap()).collect::<Vec<_>>()
            ),
            yaml_rust2::Yaml::Real(r) => r.clone(),
            yaml_rust2::Yaml::Integer(i) => i.to_string(),
            other => other.as_str().unwrap().to_string(),
        };
        fields.insert(k.as_str().unwrap().to_string(), value);
    }
    let pgm = std::fs::read(yaml.with_file_name(&fields["image"])).unwrap();
    // Header: P5, a comment, width height, maxval, then one byte per pixel.
    let mut tokens = Vec::new();
    let mut pos = 0;
    while tokens.len() < 4 {
        if pgm[pos] == b'#' {
            while pgm[pos] != b'\n' {
                pos += 1;
            }
        } else if pgm[pos].is_ascii_whitespace() {
            pos += 1;
        } else {
            let start = pos;
            while !pgm[pos].is_ascii_whitespace() {
                pos += 1;
            }
            tokens.push(String::from_utf8_lossy(&pgm[start..pos]).into_owned());
        }
    }
    pos += 1;
    assert_eq!(tokens[0], "P5");
    let (w, h): (usize, usize) = (tokens[1].parse().unwrap(), tokens[2].parse().unwrap());
    assert_eq!(tokens[3], "255");
    let pixels = &pgm[pos..];
    assert_eq!(pixels.len(), w * h);
    let occ: f64 = fields["occupied_thresh"].parse().unwrap();
    let free: f64 = fields["free_thresh"].parse().unwrap();
    // map_server: image row (h - 1 - j) becomes grid row j.
    let mut cells = Vec::with_capacity(w * h);
    for j in 0..h {
        for i in 0..w {
            let g = pixels[(h - 1 - j) * w + i];
            let p = (255.0 - g as f64) / 255.0;
            cells.push(if p > occ {
                Cell::Occupied
            } else if p < free {
                Cell::Free
            } else {
                Cell::Unknown
            });
        }
    }
    (fields, w, h, cells)
}

fn check_map_server(yaml: &Path, map: &OccupancyGrid) {
    let (fields, w, h, cells) = load_map_server(yaml);
    assert_eq!(fields["mode"], "trinary");
    assert_eq!(fields["negate"], "0");
    assert_eq!(
        fields["resolution"].parse::<f64>().unwrap(),
        map.resolution_m()
    );
    let [x, y] = map.origin_m();
    let half = map.resolution_m() / 2.0;
    assert_eq!(
        fields["origin"],
        format!("{:?}", vec![x - half, y - half, 0.0])
    );
    assert_eq!((w, h), (map.width(), map.height()));
    // Grid row j (from the bottom) is the map's row h - 1 - j (from the top).
    for j in 0..h {
        for i in 0..w {
            assert_eq!(
                cells[j * w + i],
                map.get(i, h - 1 - j).unwrap(),
                "cell {i},{j}"
            );
        }
    }
    let (f, o, u) = map.counts();
    assert!(
        f > 0 && o > 0 && u > 0,
        "the drive's map has every state: {f} {o} {u}"
    );
}

#[test]
fn the_drive_writes_its_map_for_map_server() {
    let d = drive();
    let map = OccupancyGrid::load_json(&d.out.join("map_built.json")).unwrap();
    check_map_server(&d.out.join("map.yaml"), &map);
}

#[test]
fn map_export_writes_a_saved_map_and_a_recordings_last_map_for_map_server() {
    let d = drive();
    let dir = tempfile::tempdir().unwrap();
    let yaml = dir.path().join("room.yaml");
    groundnav()
        .args(["map", "export"])
        .arg(d.out.join("map_built.json"))
        .arg("--out")
        .arg(&yaml)
        .assert()
        .success();
    let map = OccupancyGrid::load_json(&d.out.join("map_built.json")).unwrap();
    check_map_server(&yaml, &map);
    assert!(dir.path().join("room.pgm").is_file());
    // The recording's last map is the shadow session's map after the last frame.
    let yaml = dir.path().join("rec.yaml");
    groundnav()
        .args(["map", "export"])
        .arg(&d.mcap)
        .arg("--out")
        .arg(&yaml)
        .assert()
        .success();
    let rec = groundnav_record::read_files(std::slice::from_ref(&d.mcap)).unwrap();
    check_map_server(&yaml, &rec.last_map().unwrap().unwrap());
}

#[test]
fn a_recording_cut_off_mid_file_replays_its_complete_frames() {
    let d = drive();
    let bytes = std::fs::read(&d.mcap).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let cut = dir.path().join("cut.mcap");
    // Three fifths of the file: past the session and some frames, inside a later frame's chunk.
    std::fs::write(&cut, &bytes[..bytes.len() * 3 / 5]).unwrap();
    let rec = groundnav_record::read_files(std::slice::from_ref(&cut)).unwrap();
    let n = rec.frames.len() as u64;
    assert!(n > 0 && n < d.frames, "{n} of {} frames", d.frames);
    assert_eq!(rec.cut_off.len(), 1);
    let run = groundnav().arg("replay").arg(&cut).output().unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&run.stdout),
        String::from_utf8_lossy(&run.stderr),
    );
    assert!(run.status.success(), "{stdout}{stderr}");
    assert!(stderr.contains("ends early"), "{stderr}");
    assert!(
        stdout.contains(&format!("commands {n} of {n} identical")),
        "{stdout}"
    );
}

/// A drive whose car sends dead-reckoned poses (`--odometry commands`) records that in every
/// frame header, so the replay runs the server's pose estimate as the drive did and gives the
/// same commands.
#[test]
fn a_commands_odometry_drive_records_its_pose_source_and_replays_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("commands.mcap");
    let run = groundnav()
        .args([
            "sim",
            "drive",
            "--room",
            "2",
            "--json",
            "--odometry",
            "commands",
        ])
        .args(["--max-frames", &FRAMES.to_string()])
        .arg("--out")
        .arg(dir.path().join("drive"))
        .arg("--record")
        .arg(&mcap)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let rec = groundnav_record::read_files(std::slice::from_ref(&mcap)).unwrap();
    assert_eq!(rec.frames.len() as u64, FRAMES);
    assert!(
        rec.frames
            .iter()
            .all(|f| f.header.pose_source == Some(groundnav_protocol::PoseSource::Commands)),
        "every header says commands"
    );
    let json = groundnav()
        .args(["replay", "--json"])
        .arg(&mcap)
        .output()
        .unwrap();
    let report: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    assert_eq!(report["commands_differing"], 0, "{report}");
    assert_eq!(report["stepped"], FRAMES);
}

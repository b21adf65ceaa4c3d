//! The recorder's files, read back by the official `mcap` reader and by `read_files`: topics,
//! schemas, one message per frame, rotation, and a file cut off mid-chunk.

use groundnav_core::grid::OccupancyGrid;
use groundnav_protocol::{
    CameraSpec, Command, FrameHeader, Hello, MissionSpec, PROTOCOL_VERSION, Pose, Reason, Rect,
};
use groundnav_record::{
    FrameRecord, MaskView, RecordOptions, Recorder, SessionInfo, read_files, topics,
};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn session() -> SessionInfo {
    let area = Rect {
        min_x_m: 0.0,
        min_y_m: 0.0,
        max_x_m: 2.0,
        max_y_m: 2.0,
    };
    SessionInfo {
        hello: Hello {
            protocol: PROTOCOL_VERSION,
            car_id: "test-car".into(),
            camera: CameraSpec {
                width: 16,
                height: 12,
                fx: 10.0,
                fy: 10.0,
                cx: 8.0,
                cy: 6.0,
                height_m: 0.1,
                pitch_rad: 0.2,
                max_pan_rad: None,
                distortion: None,
            },
            mission: MissionSpec {
                formula: "<> g1".into(),
                regions: BTreeMap::from([("g1".to_string(), area)]),
                area,
                cell_m: None,
            },
            vehicle: None,
        },
        source: "test".into(),
        session_id: Some("s1".into()),
        models_version: Some("m1".into()),
        session_settings: None,
        started_unix_ns: 1_700_000_000_000_000_000,
        part: 0,
    }
}

/// A 16 x 12 PNG whose pixels depend on `i`.
fn png(i: u64) -> Vec<u8> {
    let img = image::RgbImage::from_fn(16, 12, |x, y| image::Rgb([x as u8 * 9, y as u8, i as u8]));
    let mut out = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
        .unwrap();
    out
}

fn map() -> OccupancyGrid {
    OccupancyGrid::from_json(
        r##"{"width":3,"height":2,"resolution_m":0.05,"origin_m":[0.025,0.025],"rows":["..#","?.."]}"##,
    )
    .unwrap()
}

fn command(seq: u64) -> Command {
    Command {
        seq,
        steering_rad: 0.1 * seq as f64,
        speed_m_s: 0.25,
        stop: false,
        reason: Reason::Tracking,
        goals_reached: vec![],
        next_goal: Some("g1".into()),
        plan_version: 1,
        frames_dropped: 0,
        server_ms: 12.5,
        captured_ms: Some(seq),
        camera_pan_rad: None,
        map: None,
        pose_estimate: None,
        pose_quality: None,
    }
}

/// Writes `n` frames to `path` with `options`; the file lengths after each frame.
fn record(path: &Path, n: u64, options: RecordOptions) -> (Vec<u64>, Vec<PathBuf>) {
    let mut r = Recorder::create(path, session(), options).unwrap();
    let mask: Vec<bool> = (0..16 * 12).map(|i| i >= 16 * 6).collect();
    let grid = map();
    let plan = [[0.1, 0.1], [0.5, 0.2], [1.0, 1.0]];
    let mut lengths = Vec::new();
    for i in 1..=n {
        let image = png(i);
        let c = command(i);
        r.write_frame(&FrameRecord {
            header: FrameHeader {
                seq: i,
                pose: Pose {
                    x_m: 0.1 * i as f64,
                    y_m: 0.2,
                    yaw_rad: 0.3,
                },
                captured_ms: Some(i),
                camera_pan_rad: None,
                pose_source: None,
            },
            stamp_ns: 1_700_000_000_000_000_000 + i * 250_000_000,
            image: &image,
            mask: Some(MaskView {
                width: 16,
                height: 12,
                floor: &mask,
            }),
            map: Some(&grid),
            plan_m: Some(&plan),
            command: Some(&c),
            true_pose: None,
        })
        .unwrap();
        lengths.push(std::fs::metadata(r.files().last().unwrap()).unwrap().len());
    }
    let summary = r.finish().unwrap();
    assert_eq!(summary.frames, n);
    (lengths, summary.files)
}

#[test]
fn the_official_reader_finds_every_topic_once_per_frame_with_its_schema() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rec.mcap");
    record(&path, 5, RecordOptions::default());
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    let stats = summary.stats.as_ref().expect("statistics");
    let mut per_topic = BTreeMap::new();
    for (id, channel) in &summary.channels {
        let schema = channel.schema.as_ref().expect("a schema");
        let want = topics::TOPICS
            .iter()
            .find(|t| t.0 == channel.topic)
            .unwrap_or_else(|| panic!("unexpected topic {}", channel.topic));
        assert_eq!(schema.name, want.1, "{}", channel.topic);
        assert_eq!(channel.message_encoding, want.2, "{}", channel.topic);
        let schema_encoding = if want.2 == "json" {
            "jsonschema"
        } else {
            "protobuf"
        };
        assert_eq!(schema.encoding, schema_encoding);
        per_topic.insert(channel.topic.clone(), stats.channel_message_counts[id]);
    }
    // Every topic but the session's once a frame, and no true pose (none was given).
    for &(t, _, _) in &topics::TOPICS[1..topics::TOPICS.len() - 1] {
        assert_eq!(per_topic.get(t), Some(&5), "{t}: {per_topic:?}");
    }
    assert_eq!(per_topic.get(topics::SESSION), Some(&1));
    assert_eq!(
        per_topic.get(topics::TRUE_POSE),
        None,
        "no true pose was given"
    );
    // Every message of every frame is read back as written.
    let rec = read_files(&[path]).unwrap();
    assert!(rec.cut_off.is_empty());
    assert_eq!(rec.session, session());
    assert_eq!(rec.frames.len(), 5);
    for (i, f) in rec.frames.iter().enumerate() {
        let seq = i as u64 + 1;
        assert_eq!(f.header.seq, seq);
        assert_eq!(f.image, png(seq));
        assert_eq!(f.command.as_ref(), Some(&command(seq)));
        let mask = image::load_from_memory(f.mask_png.as_ref().unwrap())
            .unwrap()
            .to_luma8();
        assert_eq!((mask.get_pixel(0, 5)[0], mask.get_pixel(0, 6)[0]), (0, 255));
    }
    assert_eq!(rec.last_map().unwrap().unwrap(), map());
}

#[test]
fn a_file_cut_off_mid_chunk_yields_every_complete_frame() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rec.mcap");
    let (lengths, _) = record(&path, 6, RecordOptions::default());
    let bytes = std::fs::read(&path).unwrap();
    assert!(
        bytes.len() as u64 > lengths[5],
        "the summary follows the last frame"
    );
    let cut_path = dir.path().join("cut.mcap");
    // Cuts in the middle of frame 4's chunk, a byte into frame 3's, ten bytes into frame 6's.
    for (cut, whole) in [
        ((lengths[2] + lengths[3]) / 2, 3),
        (lengths[1] + 1, 2),
        (lengths[4] + 10, 5),
    ] {
        std::fs::write(&cut_path, &bytes[..cut as usize]).unwrap();
        let rec = read_files(std::slice::from_ref(&cut_path)).unwrap();
        assert_eq!(rec.frames.len(), whole, "cut at {cut}");
        assert_eq!(rec.cut_off.len(), 1, "the cut is reported");
        for (i, f) in rec.frames.iter().enumerate() {
            assert_eq!(f.image, png(i as u64 + 1));
            assert!(f.command.is_some() && f.mask_png.is_some());
        }
    }
}

#[test]
fn past_its_size_bound_a_recording_rotates_to_complete_files() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rec.mcap");
    // Each frame's messages are larger than 1 KiB: one frame a file.
    let options = RecordOptions {
        max_file_bytes: 1024,
        ..RecordOptions::default()
    };
    let (_, files) = record(&path, 3, options);
    let names: Vec<String> = files
        .iter()
        .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["rec.mcap", "rec-001.mcap", "rec-002.mcap"]);
    for (part, f) in files.iter().enumerate() {
        let bytes = std::fs::read(f).unwrap();
        assert!(mcap::Summary::read(&bytes).unwrap().is_some(), "{names:?}");
        let one = read_files(std::slice::from_ref(f)).unwrap();
        assert_eq!(one.session.part, part as u32);
        assert_eq!(one.frames.len(), 1);
    }
    let all = read_files(&files).unwrap();
    let seqs: Vec<u64> = all.frames.iter().map(|f| f.header.seq).collect();
    assert_eq!(seqs, [1, 2, 3]);
}

/// A simulated drive's true pose is read back as written (position and heading).
#[test]
fn the_true_pose_is_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rec.mcap");
    let mut r = Recorder::create(&path, session(), RecordOptions::default()).unwrap();
    let image = png(1);
    let truth = Pose {
        x_m: 1.25,
        y_m: -0.5,
        yaw_rad: -2.5,
    };
    for (seq, true_pose) in [(1, Some(truth)), (2, None)] {
        r.write_frame(&FrameRecord {
            header: FrameHeader {
                seq,
                pose: truth,
                captured_ms: Some(seq),
                camera_pan_rad: None,
                pose_source: None,
            },
            stamp_ns: 1_700_000_000_000_000_000 + seq,
            image: &image,
            mask: None,
            map: None,
            plan_m: None,
            command: None,
            true_pose,
        })
        .unwrap();
    }
    r.finish().unwrap();
    let rec = read_files(&[path]).unwrap();
    let got = rec.frames[0].true_pose.expect("the true pose");
    assert!((got.x_m - 1.25).abs() < 1e-12 && (got.y_m + 0.5).abs() < 1e-12);
    assert!((got.yaw_rad + 2.5).abs() < 1e-9, "{got:?}");
    assert_eq!(rec.frames[1].true_pose, None);
}

#[test]
fn a_dropped_recorder_still_writes_its_summary() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rec.mcap");
    let r = Recorder::create(&path, session(), RecordOptions::default()).unwrap();
    drop(r);
    let bytes = std::fs::read(&path).unwrap();
    assert!(mcap::Summary::read(&bytes).unwrap().is_some());
    assert_eq!(read_files(&[path]).unwrap().frames.len(), 0);
}

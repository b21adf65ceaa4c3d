//! `groundnav serve --record DIR` end to end: a simulated car drives against the served
//! binary, the server stops on SIGTERM (gracefully), and `groundnav replay` of the session's
//! file reproduces every command the server sent (also with the plane cue and the room
//! learner on, given to both).

use assert_cmd::Command;
use std::io::{BufRead, BufReader, Read};
use std::path::PathBuf;
use std::process::Stdio;

/// Frames of the drive: a few, so the test is quick.
const FRAMES: u64 = 8;

fn groundnav() -> Command {
    Command::cargo_bin("groundnav").unwrap()
}

#[test]
fn replay_of_a_served_recording_reproduces_its_commands() {
    serve_record_and_replay(&[], FRAMES);
}

/// With `--plane-cue --learn-room` on the server and on the replay, every command and mask
/// is reproduced: the replay runs the plane cue against the frame before and learns the room
/// as the stream did (the learner, 10 frames behind, first learns at the 11th frame, so the
/// drive is longer).
#[test]
fn replay_with_the_plane_cue_and_room_learning_reproduces_their_commands() {
    serve_record_and_replay(&["--plane-cue", "--learn-room"], 14);
}

/// Serves with `flags`, drives up to `frames` frames of room 2 against it, and replays the
/// recording with the same `flags`: every answered command identical, every mask the same.
fn serve_record_and_replay(flags: &[&str], frames: u64) {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let bin = assert_cmd::cargo::cargo_bin("groundnav");
    let mut serve = std::process::Command::new(&bin)
        .args(["serve", "--bind", "127.0.0.1:0"])
        .args(flags)
        .arg("--record")
        .arg(&rec)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // "groundnav listening on http://127.0.0.1:PORT" names the port it bound; the log lines
    // (on stdout too) are read on to the end, so the pipe never fills.
    let mut stdout = BufReader::new(serve.stdout.take().unwrap());
    let mut line = String::new();
    let addr = loop {
        line.clear();
        assert!(
            stdout.read_line(&mut line).unwrap() > 0,
            "serve ended early"
        );
        if let Some(a) = line.trim().strip_prefix("groundnav listening on http://") {
            break a.to_string();
        }
    };
    let log = std::thread::spawn(move || {
        let mut rest = String::new();
        let _ = stdout.read_to_string(&mut rest);
        rest
    });
    let drive = groundnav()
        .args(["sim", "drive", "--room", "2", "--json"])
        .args(["--max-frames", &frames.to_string()])
        .args(["--server", &format!("ws://{addr}/v1/stream")])
        .arg("--out")
        .arg(dir.path().join("drive"))
        .output()
        .unwrap();
    assert!(
        drive.status.success(),
        "{}",
        String::from_utf8_lossy(&drive.stderr)
    );
    let killed = std::process::Command::new("kill")
        .args(["-TERM", &serve.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    assert!(serve.wait().unwrap().success(), "serve stops cleanly");
    let log = log.join().unwrap();
    assert!(log.contains("recording finished"), "{log}");

    let files: Vec<PathBuf> = std::fs::read_dir(&rec)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    let recording = groundnav_record::read_files(&files).unwrap();
    assert!(recording.cut_off.is_empty(), "finished with its summary");
    assert_eq!(recording.session.source, "serve");
    let answered = recording.frames.len() as u64;
    assert!((1..=frames).contains(&answered), "{answered} frames");

    let run = groundnav()
        .arg("replay")
        .arg(&files[0])
        .args(flags)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{out}{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(
        out.contains(&format!("commands {answered} of {answered} identical")),
        "{out}"
    );
}

//! `groundnav serve`'s session-limit, admin-token and log flags: what the startup line says,
//! `--log-format json`, `RUST_LOG` filtering, and bad values refused before serving.

use std::io::BufRead;
use std::process::{Command, Stdio};

/// The variables these tests set; removed first so the caller's environment cannot leak in.
const VARS: [&str; 5] = [
    "RUST_LOG",
    "GROUNDNAV_MAX_SESSIONS",
    "GROUNDNAV_SESSION_IDLE_TIMEOUT_S",
    "GROUNDNAV_ADMIN_TOKEN",
    "GROUNDNAV_LOG_FORMAT",
];

fn serve(args: &[&str], env: &[(&str, &str)]) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_groundnav"));
    cmd.args(["serve", "--bind", "127.0.0.1:0"]).args(args);
    for v in VARS {
        cmd.env_remove(v);
    }
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd
}

/// The first line the server prints on stdout; the server is killed once it has.
fn first_line(args: &[&str], env: &[(&str, &str)]) -> String {
    let mut child = serve(args, env)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    child.kill().unwrap();
    child.wait().unwrap();
    line
}

#[test]
fn the_startup_line_shows_the_session_limits_and_never_the_admin_token() {
    let line = first_line(&[], &[]);
    assert!(line.contains("max_sessions=16"), "{line}");
    assert!(line.contains("session_idle_timeout_s=30"), "{line}");
    assert!(line.contains("admin_token=false"), "{line}");
    let line = first_line(
        &["--max-sessions", "3", "--admin-token", "very-secret-admin"],
        &[("GROUNDNAV_SESSION_IDLE_TIMEOUT_S", "2.5")],
    );
    assert!(line.contains("max_sessions=3"), "{line}");
    assert!(line.contains("session_idle_timeout_s=2.5"), "{line}");
    assert!(line.contains("admin_token=true"), "{line}");
    assert!(!line.contains("very-secret-admin"), "{line}");
    let line = first_line(&[], &[("GROUNDNAV_MAX_SESSIONS", "5")]);
    assert!(line.contains("max_sessions=5"), "{line}");
}

#[test]
fn json_logs_are_one_object_per_line() {
    for (args, env) in [
        (vec!["--log-format", "json"], vec![]),
        (vec![], vec![("GROUNDNAV_LOG_FORMAT", "json")]),
    ] {
        let line = first_line(&args, &env);
        let v: serde_json::Value =
            serde_json::from_str(&line).unwrap_or_else(|e| panic!("not JSON ({e}): {line}"));
        assert_eq!(v["level"], "INFO", "{line}");
        assert_eq!(v["fields"]["message"], "groundnav serving", "{line}");
        assert_eq!(v["fields"]["max_sessions"], 16, "{line}");
    }
}

#[test]
fn rust_log_filters_the_log() {
    // At warn, the info startup line is filtered out: the first line is the plain banner.
    let line = first_line(&[], &[("RUST_LOG", "warn")]);
    assert!(line.starts_with("groundnav listening on http://"), "{line}");
    // An invalid filter falls back to info.
    let line = first_line(&[], &[("RUST_LOG", "=][=")]);
    assert!(line.contains("groundnav serving"), "{line}");
}

#[test]
fn bad_session_limits_are_refused_before_serving() {
    for (flag, value, says) in [
        ("--max-sessions", "0", "--max-sessions must be"),
        (
            "--session-idle-timeout-s",
            "0",
            "--session-idle-timeout-s must be",
        ),
        (
            "--session-idle-timeout-s",
            "-1",
            "--session-idle-timeout-s must be",
        ),
        (
            "--session-idle-timeout-s",
            "nan",
            "--session-idle-timeout-s must be",
        ),
        ("--log-format", "xml", "invalid value 'xml'"),
    ] {
        let out = serve(&[&format!("{flag}={value}")], &[]).output().unwrap();
        assert!(!out.status.success(), "{flag}={value}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(says), "{flag}={value}: {err}");
    }
}

//! `serve --record DIR`: each stream session to its own MCAP file in `DIR`, with the topics
//! and schemas of `sim drive --record` ([`groundnav_record`]), rotated past
//! [`RecordConfig::max_file_bytes`], and the whole of `DIR` kept under
//! [`RecordConfig::max_total_bytes`] by removing the oldest finished recordings first.
//!
//! A session's file is `DIR/YYYYMMDDTHHMMSSZ-CAR-SESSION.mcap` (UTC at the session's start;
//! the car id reduced to letters, digits, `-` and `_`), its rotated parts `...-001.mcap`,
//! `...-002.mcap` beside it. Files still being written are never removed, so `DIR` can exceed
//! the total bound by what the open sessions hold.

use groundnav_record::{Message, RecordError, RecordOptions, Recorder, SessionInfo};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// The default bound of one file, bytes (1 GiB, as `sim drive --record-max-mib`).
pub const DEFAULT_MAX_FILE_BYTES: u64 = groundnav_record::writer::DEFAULT_MAX_FILE_BYTES;
/// The default bound of the whole directory, bytes (10 GiB).
pub const DEFAULT_MAX_TOTAL_BYTES: u64 = 10 << 30;
/// The directory's size is checked (and the oldest files removed) every this many frames a
/// session writes, besides every time a file is opened.
pub const PRUNE_EVERY_FRAMES: u64 = 50;

/// Where and how sessions are recorded.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordConfig {
    /// The directory (created when missing).
    pub dir: PathBuf,
    /// One file's bound, bytes of messages (default [`DEFAULT_MAX_FILE_BYTES`]).
    pub max_file_bytes: u64,
    /// The directory's bound, bytes of `.mcap` files (default [`DEFAULT_MAX_TOTAL_BYTES`]).
    pub max_total_bytes: u64,
}

impl RecordConfig {
    /// Recording to `dir` with the default bounds.
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        Self {
            dir: dir.into(),
            max_file_bytes: DEFAULT_MAX_FILE_BYTES,
            max_total_bytes: DEFAULT_MAX_TOTAL_BYTES,
        }
    }
}

/// The server's recordings: the directory, its bound, and the files being written.
#[derive(Debug)]
pub struct Recordings {
    config: RecordConfig,
    open: Arc<Mutex<BTreeSet<PathBuf>>>,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl Recordings {
    /// Recordings per `config`.
    pub fn new(config: RecordConfig) -> Self {
        Self {
            config,
            open: Arc::default(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &RecordConfig {
        &self.config
    }

    /// The file of `session` (not created yet: [`SessionFile::create`] does, on the outlet's
    /// thread).
    pub fn session_file(&self, session: &SessionInfo) -> SessionFile {
        let name = format!(
            "{}-{}-{}.mcap",
            utc_stamp(session.started_unix_ns / 1_000_000_000),
            file_safe(&session.hello.car_id),
            file_safe(session.session_id.as_deref().unwrap_or("session")),
        );
        SessionFile {
            path: self.config.dir.join(name),
            session: session.clone(),
            config: self.config.clone(),
            open: self.open.clone(),
            recorder: None,
            frames: 0,
        }
    }

    /// Removes the oldest finished `.mcap` files of the directory until its `.mcap` files
    /// total at most the bound (open files count but are kept); returns the files removed.
    pub fn prune(&self) -> Vec<PathBuf> {
        prune(&self.config, &lock(&self.open))
    }
}

/// One session's recording, written on its outlet's thread.
#[derive(Debug)]
pub struct SessionFile {
    path: PathBuf,
    session: SessionInfo,
    config: RecordConfig,
    open: Arc<Mutex<BTreeSet<PathBuf>>>,
    recorder: Option<Recorder>,
    frames: u64,
}

impl SessionFile {
    /// The first file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Creates the directory and the first file (the session message in it), then keeps the
    /// directory under its bound.
    pub fn create(&mut self) -> Result<(), RecordError> {
        let io = |path: &Path| {
            let path = path.display().to_string();
            move |source| RecordError::Io { path, source }
        };
        std::fs::create_dir_all(&self.config.dir).map_err(io(&self.config.dir))?;
        let options = RecordOptions {
            max_file_bytes: self.config.max_file_bytes,
            ..RecordOptions::default()
        };
        let recorder = Recorder::create(&self.path, self.session.clone(), options)?;
        lock(&self.open).extend(recorder.files().last().cloned());
        self.recorder = Some(recorder);
        self.prune();
        tracing::info!(file = %self.path.display(), "recording the session");
        Ok(())
    }

    /// Writes one frame's messages; on rotation the finished file is released to the bound.
    pub fn write(&mut self, messages: &[Message], ns: u64, seq: u64) -> Result<(), RecordError> {
        let Some(recorder) = self.recorder.as_mut() else {
            return Ok(());
        };
        let parts = recorder.files().len();
        recorder.write_encoded(messages, ns, seq)?;
        self.frames += 1;
        if recorder.files().len() != parts {
            let mut open = lock(&self.open);
            for f in recorder.files() {
                open.remove(f);
            }
            open.extend(recorder.files().last().cloned());
            drop(open);
            self.prune();
        } else if self.frames.is_multiple_of(PRUNE_EVERY_FRAMES) {
            self.prune();
        }
        Ok(())
    }

    /// Finishes the file (its summary and footer) and releases it to the bound.
    pub fn finish(mut self) -> Result<(), RecordError> {
        let Some(recorder) = self.recorder.take() else {
            return Ok(());
        };
        let files = recorder.files().to_vec();
        let done = recorder.finish();
        let mut open = lock(&self.open);
        for f in &files {
            open.remove(f);
        }
        drop(open);
        let summary = done?;
        tracing::info!(file = %self.path.display(), frames = summary.frames, files = summary.files.len(), "recording finished");
        Ok(())
    }

    fn prune(&self) {
        for f in prune(&self.config, &lock(&self.open)) {
            tracing::info!(file = %f.display(), "recording removed: the directory is over its bound");
        }
    }
}

impl Drop for SessionFile {
    fn drop(&mut self) {
        if let Some(r) = self.recorder.take() {
            let files = r.files().to_vec();
            drop(r);
            let mut open = lock(&self.open);
            for f in &files {
                open.remove(f);
            }
        }
    }
}

/// Removes the oldest closed `.mcap` files of `config.dir` (by modification time, then name)
/// until the `.mcap` files total at most `config.max_total_bytes`; `open` files are kept.
fn prune(config: &RecordConfig, open: &BTreeSet<PathBuf>) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(&config.dir) else {
        return Vec::new();
    };
    let mut files: Vec<(std::time::SystemTime, PathBuf, u64)> = entries
        .filter_map(|e| e.ok())
        .filter(|e| e.path().extension().is_some_and(|x| x == "mcap"))
        .filter_map(|e| {
            let meta = e.metadata().ok().filter(|m| m.is_file())?;
            Some((meta.modified().ok()?, e.path(), meta.len()))
        })
        .collect();
    let mut total: u64 = files.iter().map(|f| f.2).sum();
    files.sort();
    let mut removed = Vec::new();
    for (_, path, len) in files {
        if total <= config.max_total_bytes {
            break;
        }
        if open.contains(&path) {
            continue;
        }
        if std::fs::remove_file(&path).is_ok() {
            total -= len;
            removed.push(path);
        }
    }
    removed
}

/// `text` reduced to letters, digits, `-` and `_` (others become `_`), at most 64 of them.
pub(crate) fn file_safe(text: &str) -> String {
    let s: String = text
        .chars()
        .take(64)
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() { "car".into() } else { s }
}

/// `YYYYMMDDTHHMMSSZ` of `unix_s` seconds since the epoch (UTC; proleptic Gregorian).
fn utc_stamp(unix_s: u64) -> String {
    let days = (unix_s / 86_400) as i64;
    let secs = unix_s % 86_400;
    // Howard Hinnant's days-to-civil.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z",
        secs / 3600,
        secs / 60 % 60,
        secs % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_stamps_of_known_instants() {
        assert_eq!(utc_stamp(0), "19700101T000000Z");
        // 2000-02-29 12:34:56 UTC (a leap day of a century leap year).
        assert_eq!(utc_stamp(951_827_696), "20000229T123456Z");
        // 2026-12-25 01:42:24 UTC.
        assert_eq!(utc_stamp(1_798_162_944), "20261225T014224Z");
    }

    #[test]
    fn file_names_keep_only_safe_characters() {
        assert_eq!(file_safe("car 1/../x"), "car_1____x");
        assert_eq!(file_safe(""), "car");
    }

    /// Four closed files of 100 bytes and one open one under a 250-byte bound: the oldest
    /// closed ones go until 250 or less remain, the open one stays although it is the oldest;
    /// files that are not `.mcap` are neither counted nor removed.
    #[test]
    fn prune_removes_the_oldest_closed_files_first() {
        let dir = tempfile::tempdir().unwrap();
        let mut paths = Vec::new();
        for i in 0..5 {
            let p = dir.path().join(format!("f{i}.mcap"));
            // Written in order: their times do not decrease, and ties go by name.
            std::fs::write(&p, [0u8; 100]).unwrap();
            paths.push(p);
        }
        std::fs::write(dir.path().join("notes.txt"), [0u8; 1000]).unwrap();
        let config = RecordConfig {
            dir: dir.path().to_path_buf(),
            max_file_bytes: 1000,
            max_total_bytes: 250,
        };
        let open = BTreeSet::from([paths[0].clone()]);
        let removed = prune(&config, &open);
        assert_eq!(
            removed,
            vec![paths[1].clone(), paths[2].clone(), paths[3].clone()]
        );
        assert!(paths[0].exists() && paths[4].exists());
        assert!(dir.path().join("notes.txt").exists());
    }
}

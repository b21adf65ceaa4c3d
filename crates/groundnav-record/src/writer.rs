//! [`Recorder`]: a session written to MCAP, one chunk per frame, rotated to a new file when
//! the current one reaches its size bound, finished with a summary on a clean stop.

use crate::frame::{FrameRecord, SessionInfo};
use crate::messages::{FrameEncoder, Message, session_message};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

pub use crate::messages::{PATH_MAX_POSES, PATH_STEP_M};
/// The default bound of one file, bytes (1 GiB).
pub const DEFAULT_MAX_FILE_BYTES: u64 = 1 << 30;

/// Why a recording could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be created or written.
    #[error("recording {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The MCAP writer failed.
    #[error("recording {path}: {message}")]
    Mcap {
        /// The file.
        path: String,
        /// What failed.
        message: String,
    },
    /// A message could not be encoded.
    #[error("recording: encoding {topic}: {message}")]
    Encode {
        /// The topic.
        topic: &'static str,
        /// What failed.
        message: String,
    },
}

/// How a recording is written. [`RecordOptions::default`] gives the defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordOptions {
    /// A file is closed (with its summary) and the next one opened when the bytes of the
    /// messages written to it reach this (uncompressed, so the file stays below it; default
    /// [`DEFAULT_MAX_FILE_BYTES`]). At least one frame goes into every file.
    pub max_file_bytes: u64,
    /// Compress chunks with zstd (default true). JPEG frames do not shrink; maps and paths do.
    pub compress: bool,
}

impl Default for RecordOptions {
    fn default() -> Self {
        Self {
            max_file_bytes: DEFAULT_MAX_FILE_BYTES,
            compress: true,
        }
    }
}

/// What a finished recording wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordSummary {
    /// The files, in order.
    pub files: Vec<PathBuf>,
    /// Frames written.
    pub frames: u64,
}

/// The file of part `part` of the recording `base`: `base` itself for part 0, then
/// `STEM-001.EXT`, `STEM-002.EXT`, ... beside it.
pub fn part_path(base: &Path, part: u32) -> PathBuf {
    if part == 0 {
        return base.to_path_buf();
    }
    let stem = base.file_stem().and_then(|s| s.to_str()).unwrap_or("rec");
    let ext = base.extension().and_then(|s| s.to_str()).unwrap_or("mcap");
    base.with_file_name(format!("{stem}-{part:03}.{ext}"))
}

/// One open file.
struct Part {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    channels: BTreeMap<&'static str, u16>,
    bytes: u64,
    frames: u64,
}

/// Writes one session to MCAP (see the crate documentation for the topics). Dropping it
/// finishes the current file as [`Recorder::finish`] does, ignoring errors.
pub struct Recorder {
    base: PathBuf,
    options: RecordOptions,
    session: SessionInfo,
    part: Option<Part>,
    parts: u32,
    files: Vec<PathBuf>,
    frames: u64,
    encoder: FrameEncoder,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("base", &self.base)
            .field("files", &self.files)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

fn mcap_err(path: &Path) -> impl Fn(mcap::McapError) -> RecordError + '_ {
    move |e| RecordError::Mcap {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

impl Recorder {
    /// A recorder writing `session` and its frames to `path` (and, past the size bound, to
    /// [`part_path`]s beside it). The first file is created now.
    pub fn create(
        path: &Path,
        session: SessionInfo,
        options: RecordOptions,
    ) -> Result<Self, RecordError> {
        let mut r = Recorder {
            base: path.to_path_buf(),
            options,
            session,
            part: None,
            parts: 0,
            files: Vec::new(),
            frames: 0,
            encoder: FrameEncoder::new(),
        };
        r.open_part()?;
        Ok(r)
    }

    /// The files written so far, in order (the last one open).
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    /// Frames written so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    fn open_part(&mut self) -> Result<(), RecordError> {
        let path = part_path(&self.base, self.parts);
        let file = File::create(&path).map_err(|source| RecordError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let compression = if self.options.compress {
            Some(mcap::Compression::Zstd)
        } else {
            None
        };
        let writer = mcap::WriteOptions::new()
            .profile("")
            .library(concat!("groundnav-record ", env!("CARGO_PKG_VERSION")))
            .compression(compression)
            .compression_threads(0)
            // Chunks are closed by hand after every frame (flush), never by size.
            .chunk_size(None)
            .create(BufWriter::new(file))
            .map_err(mcap_err(&path))?;
        self.session.part = self.parts;
        self.parts += 1;
        self.files.push(path.clone());
        let mut part = Part {
            path,
            writer,
            channels: BTreeMap::new(),
            bytes: 0,
            frames: 0,
        };
        part.write(
            &session_message(&self.session)?,
            self.session.started_unix_ns,
            0,
        )?;
        // The session in a chunk of its own: a file cut off at any later point still has it.
        part.writer.flush().map_err(mcap_err(&part.path))?;
        self.part = Some(part);
        Ok(())
    }

    /// Writes one frame's messages as one chunk, flushed to the file before it returns (a
    /// crash loses at most the frame being written). Opens the next file first when the
    /// current one is full.
    pub fn write_frame(&mut self, f: &FrameRecord<'_>) -> Result<(), RecordError> {
        let messages = self.encoder.encode(f, &self.session)?;
        self.write_encoded(&messages, f.stamp_ns, f.header.seq)
    }

    /// Writes one frame's messages already encoded (by a [`FrameEncoder`] of the caller's,
    /// which then keeps the path) as [`write_frame`](Self::write_frame) does, logged at `ns`
    /// with sequence `seq`.
    pub fn write_encoded(
        &mut self,
        messages: &[Message],
        ns: u64,
        seq: u64,
    ) -> Result<(), RecordError> {
        if self
            .part
            .as_ref()
            .is_none_or(|p| p.frames > 0 && p.bytes >= self.options.max_file_bytes)
        {
            self.finish_part()?;
            self.open_part()?;
        }
        let Some(part) = self.part.as_mut() else {
            return Ok(());
        };
        part.frame(messages, ns, seq)?;
        self.frames += 1;
        Ok(())
    }

    /// The session this recording holds.
    pub fn session(&self) -> &SessionInfo {
        &self.session
    }

    fn finish_part(&mut self) -> Result<(), RecordError> {
        if let Some(mut p) = self.part.take() {
            p.writer.finish().map_err(mcap_err(&p.path))?;
        }
        Ok(())
    }

    /// Finishes the current file (its last chunk, the summary, the footer).
    pub fn finish(mut self) -> Result<RecordSummary, RecordError> {
        self.finish_part()?;
        Ok(RecordSummary {
            files: self.files.clone(),
            frames: self.frames,
        })
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        let _ = self.finish_part();
    }
}

impl Part {
    fn channel(&mut self, m: &Message) -> Result<u16, RecordError> {
        if let Some(&id) = self.channels.get(m.topic) {
            return Ok(id);
        }
        let w = &mut self.writer;
        let schema_id = w
            .add_schema(&m.schema.name, &m.schema.encoding, &m.schema.data)
            .map_err(mcap_err(&self.path))?;
        let id = w
            .add_channel(schema_id, m.topic, m.encoding, &BTreeMap::new())
            .map_err(mcap_err(&self.path))?;
        self.channels.insert(m.topic, id);
        Ok(id)
    }

    fn write(&mut self, m: &Message, ns: u64, seq: u64) -> Result<(), RecordError> {
        let header = mcap::records::MessageHeader {
            channel_id: self.channel(m)?,
            sequence: seq as u32,
            log_time: ns,
            publish_time: ns,
        };
        self.bytes += m.data.len() as u64;
        self.writer
            .write_to_known_channel(&header, &m.data)
            .map_err(mcap_err(&self.path))
    }

    /// Every message of one frame, then the chunk closed and flushed.
    fn frame(&mut self, messages: &[Message], ns: u64, seq: u64) -> Result<(), RecordError> {
        for m in messages {
            self.write(m, ns, seq)?;
        }
        self.writer.flush().map_err(mcap_err(&self.path))?;
        self.frames += 1;
        Ok(())
    }
}

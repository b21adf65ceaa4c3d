//! [`Recorder`]: a session written to MCAP, one chunk per frame, rotated to a new file when
//! the current one reaches its size bound, finished with a summary on a clean stop.

use crate::encode;
use crate::frame::{FrameRecord, SessionInfo, image_format};
use crate::json_schema;
use crate::topics;
use foxglove::Encode;
use groundnav_protocol::{Command, Pose};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Most poses the `/path` topic carries; past it every other pose is dropped (the whole
/// path stays, at half the density).
pub const PATH_MAX_POSES: usize = 400;
/// A pose joins the path when the car moved at least this far from the last one, metres.
pub const PATH_STEP_M: f64 = 0.02;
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
    path: Vec<Pose>,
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
            path: Vec::new(),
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
        let session = serde_json::to_vec(&self.session).map_err(|e| RecordError::Encode {
            topic: topics::SESSION,
            message: e.to_string(),
        })?;
        part.write_json(topics::SESSION, &session, self.session.started_unix_ns, 0)?;
        // The session in a chunk of its own: a file cut off at any later point still has it.
        part.writer.flush().map_err(mcap_err(&part.path))?;
        self.part = Some(part);
        Ok(())
    }

    /// Writes one frame's messages as one chunk, flushed to the file before it returns (a
    /// crash loses at most the frame being written). Opens the next file first when the
    /// current one is full.
    pub fn write_frame(&mut self, f: &FrameRecord<'_>) -> Result<(), RecordError> {
        if self
            .part
            .as_ref()
            .is_none_or(|p| p.frames > 0 && p.bytes >= self.options.max_file_bytes)
        {
            self.finish_part()?;
            self.open_part()?;
        }
        let pose = f.header.pose;
        if self
            .path
            .last()
            .is_none_or(|l| (l.x_m - pose.x_m).hypot(l.y_m - pose.y_m) >= PATH_STEP_M)
        {
            self.path.push(pose);
            if self.path.len() > PATH_MAX_POSES {
                let kept: Vec<Pose> = self.path.iter().step_by(2).copied().collect();
                self.path = kept;
            }
        }
        let Some(part) = self.part.as_mut() else {
            return Ok(());
        };
        part.frame(f, &self.session, &self.path)?;
        self.frames += 1;
        Ok(())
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
    fn channel(
        &mut self,
        topic: &'static str,
        schema: (&str, &str, &[u8]),
        encoding: &str,
    ) -> Result<u16, RecordError> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let (name, schema_encoding, data) = schema;
        let w = &mut self.writer;
        let schema_id = w
            .add_schema(name, schema_encoding, data)
            .map_err(mcap_err(&self.path))?;
        let id = w
            .add_channel(schema_id, topic, encoding, &BTreeMap::new())
            .map_err(mcap_err(&self.path))?;
        self.channels.insert(topic, id);
        Ok(id)
    }

    fn write(&mut self, id: u16, data: &[u8], ns: u64, seq: u64) -> Result<(), RecordError> {
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: seq as u32,
            log_time: ns,
            publish_time: ns,
        };
        self.bytes += data.len() as u64;
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(mcap_err(&self.path))
    }

    fn write_json(
        &mut self,
        topic: &'static str,
        data: &[u8],
        ns: u64,
        seq: u64,
    ) -> Result<(), RecordError> {
        let schema = match topic {
            topics::SESSION => ("groundnav.Session", json_schema::SESSION),
            topics::CAR_FRAME => ("groundnav.FrameHeader", json_schema::FRAME_HEADER),
            _ => ("groundnav.Command", json_schema::COMMAND),
        };
        let id = self.channel(topic, (schema.0, "jsonschema", schema.1.as_bytes()), "json")?;
        self.write(id, data, ns, seq)
    }

    fn write_proto<T: Encode>(
        &mut self,
        topic: &'static str,
        msg: &T,
        ns: u64,
        seq: u64,
    ) -> Result<(), RecordError> {
        let encode_err = |message: String| RecordError::Encode { topic, message };
        let schema = T::get_schema().ok_or_else(|| encode_err("no schema".into()))?;
        let id = self.channel(
            topic,
            (&schema.name, &schema.encoding, &schema.data),
            &T::get_message_encoding(),
        )?;
        let mut buf = Vec::with_capacity(msg.encoded_len().unwrap_or(256));
        msg.encode(&mut buf)
            .map_err(|e| encode_err(e.to_string()))?;
        self.write(id, &buf, ns, seq)
    }

    /// Every message of one frame, then the chunk closed and flushed.
    fn frame(
        &mut self,
        f: &FrameRecord<'_>,
        session: &SessionInfo,
        path: &[Pose],
    ) -> Result<(), RecordError> {
        let (ns, seq) = (f.stamp_ns, f.header.seq);
        let json = |topic: &'static str, v: Result<Vec<u8>, serde_json::Error>| {
            v.map_err(|e| RecordError::Encode {
                topic,
                message: e.to_string(),
            })
        };
        let header = json(topics::CAR_FRAME, serde_json::to_vec(&f.header))?;
        self.write_json(topics::CAR_FRAME, &header, ns, seq)?;
        let image = encode::compressed_image(f.image.to_vec(), image_format(f.image), ns);
        self.write_proto(topics::CAMERA_IMAGE, &image, ns, seq)?;
        let camera = &session.hello.camera;
        let (w, h) = image_size(f.image).unwrap_or((camera.width, camera.height));
        let calibration = encode::calibration(camera, w, h, ns);
        self.write_proto(topics::CAMERA_CALIBRATION, &calibration, ns, seq)?;
        if let Some(mask) = &f.mask {
            let png = encode::mask_png(mask).map_err(|e| RecordError::Encode {
                topic: topics::FLOOR_MASK,
                message: e.to_string(),
            })?;
            let msg = encode::compressed_image(png, "png", ns);
            self.write_proto(topics::FLOOR_MASK, &msg, ns, seq)?;
        }
        if let Some(map) = f.map {
            self.write_proto(topics::MAP, &encode::grid(map, ns), ns, seq)?;
        }
        let pose = &f.header.pose;
        let msg = encode::pose_in_frame(pose, topics::FRAME_ODOM, ns);
        self.write_proto(topics::POSE, &msg, ns, seq)?;
        let pan = f.header.camera_pan_rad.unwrap_or(0.0);
        let tf = encode::transforms(pose, camera, pan, ns);
        self.write_proto(topics::TF, &tf, ns, seq)?;
        let trail = encode::poses_in_frame(path.iter().copied(), topics::FRAME_ODOM, ns);
        self.write_proto(topics::PATH, &trail, ns, seq)?;
        if let Some(plan) = f.plan_m {
            let msg = encode::poses_in_frame(encode::plan_poses(plan), topics::FRAME_MAP, ns);
            self.write_proto(topics::PLAN, &msg, ns, seq)?;
        }
        if let Some(c) = f.command {
            let c = Command {
                map: None,
                ..c.clone()
            };
            let bytes = json(topics::COMMAND, serde_json::to_vec(&c))?;
            self.write_json(topics::COMMAND, &bytes, ns, seq)?;
        }
        if let Some(t) = &f.true_pose {
            let msg = encode::pose_in_frame(t, topics::FRAME_MAP, ns);
            self.write_proto(topics::TRUE_POSE, &msg, ns, seq)?;
        }
        self.writer.flush().map_err(mcap_err(&self.path))?;
        self.frames += 1;
        Ok(())
    }
}

/// The pixel size of a JPEG or PNG from its header, without decoding it.
fn image_size(bytes: &[u8]) -> Option<(u32, u32)> {
    image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .ok()?
        .into_dimensions()
        .ok()
}

//! [`Pipeline`]: what the server's `/v1/stream` route does with a frame, in process and in
//! order: decode (the server's default limits), segment with the models in service, then the
//! navigation [`Session`] step with the frame's pose and camera pan. The session is made from
//! the hello as the server makes it (default hello limits), so the same frames in the same
//! order give the same commands.

use groundnav_core::image_io::{DecodeLimits, decode};
use groundnav_depth::floor_geometry::FloorMask;
use groundnav_nav::{Answer, HelloLimits, Session, SessionConfig};
use groundnav_protocol::{FrameHeader, Hello};
use groundnav_server::models::LoadedModels;
use groundnav_server::{ModelSource, ModelStore};
use std::sync::Arc;

/// Why the pipeline could not be made or could not process a frame.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The models would not load.
    #[error("models: {0}")]
    Models(String),
    /// The hello was refused (as the server would refuse it).
    #[error("hello: {0}")]
    Hello(String),
    /// A frame could not be processed (the server answers `bad_frame` or `segment_failed`).
    #[error("frame {seq}: {message}")]
    Frame {
        /// The frame's seq.
        seq: u64,
        /// What failed.
        message: String,
    },
}

/// One frame through the pipeline.
#[derive(Debug, Clone)]
pub struct Step {
    /// The mask's columns.
    pub width: u32,
    /// The mask's rows.
    pub height: u32,
    /// The floor mask, row-major, true = floor.
    pub floor: Vec<bool>,
    /// The session's answer.
    pub answer: Answer,
}

/// A session with its models, fed one frame at a time.
pub struct Pipeline {
    models: Arc<LoadedModels>,
    session: Session,
    limits: DecodeLimits,
}

impl std::fmt::Debug for Pipeline {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pipeline")
            .field("models_version", &self.models_version())
            .field("session", &self.session)
            .finish_non_exhaustive()
    }
}

/// The models of `source`, loaded and checked as the server loads them.
pub fn load_models(source: ModelSource) -> Result<Arc<LoadedModels>, PipelineError> {
    ModelStore::load(source)
        .map(|s| s.current())
        .map_err(|e| PipelineError::Models(e.to_string()))
}

/// The models embedded in the binary (the server's default).
pub fn embedded_models() -> ModelSource {
    ModelSource::Embedded(groundnav_segment::DEFAULT_MODELS_JSON)
}

impl Pipeline {
    /// A session for `hello` with `config`, segmenting with `models`.
    pub fn new(
        hello: &Hello,
        config: SessionConfig,
        models: Arc<LoadedModels>,
    ) -> Result<Self, PipelineError> {
        let limits = DecodeLimits::default();
        let hello_limits = HelloLimits {
            max_image_side: limits.max_width.max(limits.max_height),
            ..HelloLimits::default()
        };
        let setup = groundnav_nav::validate_hello(hello, &hello_limits)
            .map_err(|e| PipelineError::Hello(e.to_string()))?;
        let session =
            Session::new(setup, config).map_err(|e| PipelineError::Hello(e.to_string()))?;
        Ok(Self {
            models,
            session,
            limits,
        })
    }

    /// The content hash of the models in use (the server's `models_version`).
    pub fn models_version(&self) -> &str {
        &self.models.info().version
    }

    /// The session.
    pub fn session(&self) -> &Session {
        &self.session
    }

    /// Decodes and segments `image`, then steps the session with `header`'s pose and pan.
    pub fn step(&mut self, header: &FrameHeader, image: &[u8]) -> Result<Step, PipelineError> {
        let fail = |message: String| PipelineError::Frame {
            seq: header.seq,
            message,
        };
        let rgb = decode(image, &self.limits)
            .map_err(|e| fail(format!("image: {e}")))?
            .to_rgb8();
        let seg = self
            .models
            .with_segmenter(|s| s.segment(&rgb))
            .map_err(fail)?
            .map_err(|e| fail(e.to_string()))?;
        let (w, h) = (seg.width as usize, seg.height as usize);
        let mask = FloorMask::from_fn(w, h, |x, y| seg.mask[y * w + x]);
        let declared = *self.session.camera();
        let camera = if (declared.width, declared.height) == (seg.width, seg.height) {
            declared
        } else {
            declared.scaled_to(seg.width, seg.height)
        };
        let pan = header.camera_pan_rad.unwrap_or(0.0);
        let answer = self.session.step_looking(&header.pose, pan, &mask, &camera);
        Ok(Step {
            width: seg.width,
            height: seg.height,
            floor: seg.mask,
            answer,
        })
    }
}

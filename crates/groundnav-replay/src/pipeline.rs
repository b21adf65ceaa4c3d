//! [`Pipeline`]: what the server's `/v1/stream` route does with a frame, in process and in
//! order: decode (the server's default limits), segment with the models in service, then the
//! navigation [`Session`] step with the frame's pose and camera pan; the very functions the
//! server calls ([`groundnav_pipeline::perceive`], [`groundnav_pipeline::Perceived::step`]). The session is made from
//! the hello as the server makes it (default hello limits), so the same frames in the same
//! order give the same commands.

use groundnav_core::image_io::DecodeLimits;
use groundnav_nav::{Answer, Session, SessionConfig};
use groundnav_pipeline::models::LoadedModels;
use groundnav_pipeline::{ModelSource, ModelStore, hello_limits, perceive};
use groundnav_protocol::{FrameHeader, Hello};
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
    /// The session's own pose estimate, when it made one (frames whose pose came from
    /// `commands` or `none`).
    pub pose_fix: Option<groundnav_nav::pose_estimate::PoseFix>,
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
        let setup = groundnav_nav::validate_hello(hello, &hello_limits(&limits))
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
        let seen =
            perceive(&self.models, &self.limits, image).map_err(|e| PipelineError::Frame {
                seq: header.seq,
                message: e.to_string(),
            })?;
        let stepped = seen.step(&mut self.session, header);
        let seg = seen.seg;
        Ok(Step {
            width: seg.width,
            height: seg.height,
            floor: seg.mask,
            answer: stepped.answer,
            pose_fix: stepped.fix,
        })
    }
}

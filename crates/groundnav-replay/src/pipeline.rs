//! [`Pipeline`]: what the server's `/v1/stream` route does with a frame, in process and in
//! order: decode (the server's default limits), segment with the models in service, then the
//! navigation [`Session`] step with the frame's pose and camera pan; the very functions the
//! server calls ([`groundnav_pipeline::perceive_with`], [`groundnav_pipeline::Perceived::step`],
//! and with [`Pipeline::with_cues`] the plane cue and the room learner as `serve --plane-cue`
//! and `serve --learn-room` run them). The session is made from
//! the hello as the server makes it (default hello limits), so the same frames in the same
//! order give the same commands.

use groundnav_core::image_io::DecodeLimits;
use groundnav_nav::{Answer, Session, SessionConfig};
use groundnav_pipeline::models::LoadedModels;
use groundnav_pipeline::{
    ModelSource, ModelStore, PlaneContext, PlaneMemory, RoomLearner, RoomLearning, hello_limits,
    perceive_with,
};
use groundnav_protocol::{FrameHeader, Hello};
use std::sync::{Arc, Mutex};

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
    /// The previous frame for the plane cue, when it is on (`serve --plane-cue`).
    plane: Option<Mutex<PlaneMemory>>,
    /// The room learner (`serve --learn-room`; off by default).
    room: RoomLearner,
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
            plane: None,
            room: RoomLearner::new(RoomLearning::default()),
        })
    }

    /// The same pipeline with the stream's optional cues, as the server was started with
    /// them: the plane cue against the frame before (`plane_cue`, `serve --plane-cue`) and
    /// the room learner (`room`, `serve --learn-room`).
    pub fn with_cues(mut self, plane_cue: bool, room: RoomLearning) -> Self {
        self.plane = plane_cue.then(|| Mutex::new(PlaneMemory::default()));
        self.room = RoomLearner::new(room);
        self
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
        let plane = self.plane.as_ref().map(|memory| PlaneContext {
            memory,
            header,
            camera: *self.session.camera(),
            mount: *self.session.mount(),
        });
        let prior = self.room.prior();
        let seen = perceive_with(&self.models, &self.limits, image, plane, prior.as_ref())
            .map_err(|e| PipelineError::Frame {
                seq: header.seq,
                message: e.to_string(),
            })?;
        let stepped = seen.step(&mut self.session, header);
        seen.teach_room(&mut self.room, &self.session, header, &stepped);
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

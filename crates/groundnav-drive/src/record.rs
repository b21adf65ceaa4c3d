//! `sim drive --record FILE`: the drive written to MCAP ([`groundnav_record`]), one frame per
//! answered frame.
//!
//! The source hands every frame it renders to the [`Tap`] (image, odometry pose, camera pan,
//! true pose), the actuator every command it observes; a command is matched to its frame by
//! the `captured_ms` it echoes (the source makes them strictly increasing). A recording
//! thread then writes the frame with the server's command. The server does not send its
//! floor mask or plan (and its map only every few frames), so the thread runs a *shadow*
//! [`Pipeline`] beside it: the same hello, session settings and models, fed the same frames
//! in the same order, whose mask, map and plan are recorded. Its answers are checked against
//! the server's: [`RecordOutcome::shadow_differing`] counts frames where they differ (0 when
//! the pipeline is deterministic). The drive itself never waits for the recording.

use groundnav_nav::SessionConfig;
use groundnav_protocol::{Command, FrameHeader, Hello, Pose, PoseSource, Reason};
use groundnav_record::{
    FrameRecord, MaskView, RecordOptions, RecordSummary, Recorder, SessionInfo,
};
use groundnav_replay::Pipeline;
use groundnav_replay::compare::{answer_command, same_command};
use groundnav_server::models::LoadedModels;
use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc;
use std::thread::JoinHandle;

/// Frames kept waiting for their command; older ones are dropped unrecorded (the server
/// never answered them).
const PENDING_MAX: usize = 8;

/// Where and how a drive is recorded.
#[derive(Debug, Clone)]
pub struct RecordSettings {
    /// The first file; rotated parts go beside it.
    pub path: PathBuf,
    /// Size bound and compression.
    pub options: RecordOptions,
}

/// What the recording of a drive wrote.
#[derive(Debug, Clone)]
pub struct RecordOutcome {
    /// The files and the frames written.
    pub summary: RecordSummary,
    /// Frames whose shadow answer differed from the server's command.
    pub shadow_differing: u64,
    /// The first such frame's seq.
    pub first_shadow_differing: Option<u64>,
}

/// A frame handed out, waiting for its command.
struct Pending {
    captured_ms: u64,
    image: Vec<u8>,
    pose: Pose,
    pan: Option<f64>,
    truth: Pose,
    t_s: f64,
}

/// A frame with its command, for the recording thread.
struct Job {
    header: FrameHeader,
    image: Vec<u8>,
    truth: Pose,
    t_s: f64,
    command: Command,
}

/// The drive's side of the recording: frames and commands in, jobs to the thread out.
pub struct Tap {
    /// What every recorded frame header says its pose came from (the drive's `--odometry`).
    pose_source: Option<PoseSource>,
    pending: VecDeque<Pending>,
    jobs: Option<mpsc::Sender<Job>>,
    worker: Option<JoinHandle<Result<RecordOutcome, String>>>,
}

impl Tap {
    /// Creates the recording's first file and starts its thread, with a shadow session for
    /// `hello` run with `config` and `models`. Frame times count from `started_unix_ns` in
    /// simulated seconds; every frame header carries `pose_source`, as the drive sent it.
    pub fn start(
        settings: &RecordSettings,
        hello: &Hello,
        config: &SessionConfig,
        models: Arc<LoadedModels>,
        started_unix_ns: u64,
        pose_source: Option<PoseSource>,
    ) -> Result<Self, String> {
        let mut pipeline =
            Pipeline::new(hello, config.clone(), models).map_err(|e| e.to_string())?;
        let session = SessionInfo {
            hello: hello.clone(),
            source: "sim drive".into(),
            session_id: None,
            models_version: Some(pipeline.models_version().to_string()),
            session_settings: Some(format!("{config:?}")),
            started_unix_ns,
            part: 0,
        };
        let mut recorder = Recorder::create(&settings.path, session, settings.options.clone())
            .map_err(|e| e.to_string())?;
        let (tx, rx) = mpsc::channel::<Job>();
        let worker = std::thread::Builder::new()
            .name("groundnav-record".into())
            .spawn(move || {
                let mut differing = (0u64, None);
                for job in rx {
                    let stamp_ns = started_unix_ns + (job.t_s * 1e9).round() as u64;
                    write_job(&mut recorder, &mut pipeline, &job, stamp_ns, &mut differing)?;
                }
                let summary = recorder.finish().map_err(|e| e.to_string())?;
                Ok(RecordOutcome {
                    summary,
                    shadow_differing: differing.0,
                    first_shadow_differing: differing.1,
                })
            })
            .map_err(|e| format!("recording thread: {e}"))?;
        Ok(Tap {
            pose_source,
            pending: VecDeque::new(),
            jobs: Some(tx),
            worker: Some(worker),
        })
    }

    /// A frame the source handed out (`captured_ms` unique and increasing).
    pub(crate) fn frame(
        &mut self,
        captured_ms: u64,
        image: &[u8],
        pose: Pose,
        pan: Option<f64>,
        truth: Pose,
        t_s: f64,
    ) {
        if self.pending.len() >= PENDING_MAX {
            self.pending.pop_front();
        }
        self.pending.push_back(Pending {
            captured_ms,
            image: image.to_vec(),
            pose,
            pan,
            truth,
            t_s,
        });
    }

    /// A command the session accepted: its frame goes to the recording thread.
    pub(crate) fn command(&mut self, c: &Command) {
        let Some(at) = c
            .captured_ms
            .and_then(|ms| self.pending.iter().position(|p| p.captured_ms == ms))
        else {
            return;
        };
        // Frames before it were never answered.
        self.pending.drain(..at);
        let Some(p) = self.pending.pop_front() else {
            return;
        };
        let job = Job {
            header: FrameHeader {
                seq: c.seq,
                pose: p.pose,
                captured_ms: Some(p.captured_ms),
                camera_pan_rad: p.pan,
                pose_source: self.pose_source,
            },
            image: p.image,
            truth: p.truth,
            t_s: p.t_s,
            command: c.clone(),
        };
        if let Some(tx) = &self.jobs {
            // A send fails only when the thread ended on an error, which finish reports.
            let _ = tx.send(job);
        }
    }

    /// Waits for the thread to write every frame and finish the file.
    pub fn finish(mut self) -> Result<RecordOutcome, String> {
        self.jobs = None;
        match self.worker.take() {
            Some(w) => w
                .join()
                .unwrap_or_else(|_| Err("the recording thread panicked".into())),
            None => Err("the recording was already finished".into()),
        }
    }
}

/// Steps the shadow (unless the server did not look at the frame) and writes the frame.
fn write_job(
    recorder: &mut Recorder,
    pipeline: &mut Pipeline,
    job: &Job,
    stamp_ns: u64,
    differing: &mut (u64, Option<u64>),
) -> Result<(), String> {
    let step = (job.command.reason != Reason::Overloaded)
        .then(|| pipeline.step(&job.header, &job.image).ok())
        .flatten();
    let c = &job.command;
    let same = step
        .as_ref()
        .is_some_and(|s| same_command(&answer_command(&s.answer, c.seq), c, 0.0));
    if !same && c.reason != Reason::Overloaded {
        differing.0 += 1;
        differing.1.get_or_insert(c.seq);
    }
    let map = step.as_ref().map(|_| pipeline.session().map_grid());
    let plan = step.as_ref().map(|_| pipeline.session().plan_path_m());
    let mask = step.as_ref().map(|s| MaskView {
        width: s.width,
        height: s.height,
        floor: &s.floor,
    });
    recorder
        .write_frame(&FrameRecord {
            header: job.header,
            stamp_ns,
            image: &job.image,
            mask,
            map: map.as_ref(),
            plan_m: plan.as_deref(),
            command: Some(c),
            true_pose: Some(job.truth),
        })
        .map_err(|e| e.to_string())
}

//! The segmentation models the server keeps loaded, and their reload.
//!
//! A [`ModelStore`] holds the current [`LoadedModels`] behind an `Arc`. A request takes a snapshot
//! of the `Arc` when it starts and keeps it to the end, so a reload (SIGHUP or
//! `POST /v1/models/reload`) swaps the models for new requests without failing or changing the
//! ones in flight. Reloading validates the new file first: a broken file leaves the old models in
//! service and is reported as an error.

use groundnav_segment::{Models, PipelineParams, Segmenter};
use serde::Serialize;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, RwLock};
use std::time::{SystemTime, UNIX_EPOCH};

/// Where the models come from.
#[derive(Debug, Clone)]
pub enum ModelSource {
    /// JSON text compiled into the binary.
    Embedded(&'static str),
    /// A model file, re-read on every reload.
    File(PathBuf),
}

impl ModelSource {
    fn read(&self) -> Result<String, ModelLoadError> {
        match self {
            ModelSource::Embedded(text) => Ok((*text).to_string()),
            ModelSource::File(path) => {
                std::fs::read_to_string(path).map_err(|e| ModelLoadError::Read {
                    path: path.display().to_string(),
                    reason: e.to_string(),
                })
            }
        }
    }

    fn describe(&self) -> String {
        match self {
            ModelSource::Embedded(_) => "embedded".into(),
            ModelSource::File(path) => path.display().to_string(),
        }
    }
}

/// Why models could not be loaded.
#[derive(Debug, Clone, thiserror::Error)]
pub enum ModelLoadError {
    /// The file could not be read.
    #[error("cannot read the model file {path}: {reason}")]
    Read {
        /// The file.
        path: String,
        /// The system's reason.
        reason: String,
    },
    /// The text is not a valid model file.
    #[error("invalid models from {source_name}: {reason}")]
    Invalid {
        /// Where the text came from.
        source_name: String,
        /// What is wrong.
        reason: String,
    },
}

/// What `GET /v1/models` reports about the loaded models.
#[derive(Debug, Clone, Serialize)]
pub struct ModelInfo {
    /// Short content hash of the model file (16 hex digits): changes whenever the models do.
    pub version: String,
    /// `embedded` or the model file's path.
    pub source: String,
    /// When these models were loaded, seconds since the Unix epoch.
    pub loaded_at_unix_s: u64,
    /// Model file layout version.
    pub format_version: u32,
    /// Datasets the models were trained on.
    pub datasets: Vec<String>,
    /// Training images / scenes.
    pub images: usize,
    /// Cross-validated accuracy of the calibrated SVM.
    pub cv_accuracy: f64,
    /// Cross-validated log-loss of the calibrated SVM.
    pub cv_log_loss: f64,
    /// KDE bandwidth, normalised image units.
    pub kde_bandwidth: f64,
    /// Program that trained the models.
    pub created_by: String,
}

/// One generation of loaded models, with a small pool of segmenters (each keeps reusable
/// buffers) so concurrent requests do not rebuild them.
pub struct LoadedModels {
    models: Models,
    params: PipelineParams,
    info: ModelInfo,
    spares: Mutex<Vec<Segmenter>>,
}

impl std::fmt::Debug for LoadedModels {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoadedModels")
            .field("info", &self.info)
            .finish_non_exhaustive()
    }
}

impl LoadedModels {
    /// Parses and validates model JSON.
    pub fn parse(text: &str, source: &ModelSource) -> Result<Self, ModelLoadError> {
        let models = Models::from_json(text).map_err(|e| ModelLoadError::Invalid {
            source_name: source.describe(),
            reason: e.to_string(),
        })?;
        let params = PipelineParams::default();
        // Building one segmenter checks the parameters against the models once, up front.
        let first = Segmenter::new(models.clone(), params.clone()).map_err(|e| {
            ModelLoadError::Invalid {
                source_name: source.describe(),
                reason: e.to_string(),
            }
        })?;
        let m = &models.metadata;
        let info = ModelInfo {
            version: content_hash(text),
            source: source.describe(),
            loaded_at_unix_s: SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0),
            format_version: models.format_version,
            datasets: m.datasets.clone(),
            images: m.images,
            cv_accuracy: m.cv_accuracy,
            cv_log_loss: m.cv_log_loss,
            kde_bandwidth: m.kde_bandwidth,
            created_by: m.created_by.clone(),
        };
        Ok(Self {
            models,
            params,
            info,
            spares: Mutex::new(vec![first]),
        })
    }

    /// Facts about these models.
    pub fn info(&self) -> &ModelInfo {
        &self.info
    }

    /// The models.
    pub fn models(&self) -> &Models {
        &self.models
    }

    /// Runs `job` with a segmenter of these models (taken from the spares or built), and puts
    /// it back afterwards. Call it on a CPU worker, not on the async runtime.
    pub fn with_segmenter<T>(&self, job: impl FnOnce(&mut Segmenter) -> T) -> Result<T, String> {
        let spare = self.spares.lock().ok().and_then(|mut s| s.pop());
        let mut segmenter = match spare {
            Some(s) => s,
            None => Segmenter::new(self.models.clone(), self.params.clone())
                .map_err(|e| e.to_string())?,
        };
        let out = job(&mut segmenter);
        if let Ok(mut spares) = self.spares.lock() {
            spares.push(segmenter);
        }
        Ok(out)
    }
}

/// 64-bit FNV-1a of the text, as 16 hex digits.
fn content_hash(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// The models in service and where to reload them from.
#[derive(Debug)]
pub struct ModelStore {
    source: ModelSource,
    current: RwLock<Arc<LoadedModels>>,
}

impl ModelStore {
    /// Loads the models once; fails if they are invalid.
    pub fn load(source: ModelSource) -> Result<Self, ModelLoadError> {
        let text = source.read()?;
        let loaded = LoadedModels::parse(&text, &source)?;
        Ok(Self {
            source,
            current: RwLock::new(Arc::new(loaded)),
        })
    }

    /// The models new requests use. Keep the `Arc` for the whole request.
    pub fn current(&self) -> Arc<LoadedModels> {
        match self.current.read() {
            Ok(guard) => guard.clone(),
            Err(poisoned) => poisoned.into_inner().clone(),
        }
    }

    /// Re-reads the source and swaps the models in; on any error the old models stay.
    /// Returns the new models' facts.
    pub fn reload(&self) -> Result<ModelInfo, ModelLoadError> {
        let text = self.source.read()?;
        let loaded = Arc::new(LoadedModels::parse(&text, &self.source)?);
        let info = loaded.info().clone();
        match self.current.write() {
            Ok(mut guard) => *guard = loaded,
            Err(poisoned) => *poisoned.into_inner() = loaded,
        }
        Ok(info)
    }
}

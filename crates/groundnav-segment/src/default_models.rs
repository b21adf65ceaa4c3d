//! The default models (trained on simulator scenes; `models/README.md` says how), embedded in
//! the crate so that every binary serves them without a file beside it.

use crate::models::Models;

/// The default models' JSON: `models/segment-models.json` at the workspace root.
pub const DEFAULT_MODELS_JSON: &str = include_str!("../../../models/segment-models.json");

/// The default models, parsed.
pub fn default_models() -> crate::Result<Models> {
    Models::from_json(DEFAULT_MODELS_JSON)
}

//! `diagnose/models/crack/MANIFEST.json`, written by
//! `tools/segment/train_crack_model.py`: how to feed the crack models, the
//! threshold of each (chosen on its own training images), and the fixed
//! cross-validation folds of the CrackForest training images.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::{Error, Result};

/// The crack models in the source tree.
pub const MODEL_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/models/crack");
/// The model trained on every training image, the one `--backend onnx` runs.
pub const FINAL_MODEL: &str = "all.onnx";
/// What makes the models when they are missing.
pub(super) const MAKE: &str = "it is committed with the source, or made by \
    `python tools/segment/train_crack_model.py` (see its header)";

/// Pixel scaling before the model: `(value · scale − mean) / std` per channel.
#[derive(Clone, Debug, Deserialize, PartialEq)]
pub struct Normalisation {
    pub scale: f32,
    pub mean: [f32; 3],
    pub std: [f32; 3],
}

/// The model's input tensor.
#[derive(Clone, Debug, Deserialize, PartialEq)]
pub struct InputSpec {
    pub name: String,
    /// Height and width must be multiples of this (the net's pooling depth).
    pub size_multiple: usize,
}

/// The model's output tensor (a probability per pixel).
#[derive(Clone, Debug, Deserialize, PartialEq)]
pub struct OutputSpec {
    pub name: String,
}

/// One model file.
#[derive(Clone, Debug, Deserialize, PartialEq)]
pub struct ModelEntry {
    /// Probability at or over which a pixel is crack.
    pub threshold: f32,
    pub trained_on_folds: Vec<usize>,
    /// The fold this model never saw (none for the final model).
    #[serde(default)]
    pub held_out_fold: Option<usize>,
    /// The training script's own F1 on that fold, for reference.
    #[serde(default)]
    pub held_out_f1: Option<f64>,
    pub sha256: String,
}

/// The manifest of a folder of crack models.
#[derive(Clone, Debug, Deserialize, PartialEq)]
pub struct CrackManifest {
    pub normalisation: Normalisation,
    pub input: InputSpec,
    pub output: OutputSpec,
    /// Fold number → image names (stems) of that fold.
    pub folds: BTreeMap<String, Vec<String>>,
    /// File name → entry.
    pub models: BTreeMap<String, ModelEntry>,
    #[serde(skip)]
    pub dir: PathBuf,
}

impl CrackManifest {
    /// The manifest in `TWINVAULT_CRACK_MODEL_DIR`, else in the source tree's [`MODEL_DIR`].
    pub fn builtin() -> Result<Self> {
        let dir = std::env::var_os("TWINVAULT_CRACK_MODEL_DIR")
            .map_or_else(|| PathBuf::from(MODEL_DIR), PathBuf::from);
        Self::read(&dir)
    }

    /// The manifest of `dir`.
    pub fn read(dir: &Path) -> Result<Self> {
        let path = dir.join("MANIFEST.json");
        let text = std::fs::read_to_string(&path)
            .map_err(|e| super::onnx::backend_error(format!("{}: {e}; {MAKE}", path.display())))?;
        let mut manifest: CrackManifest = serde_json::from_str(&text)
            .map_err(|e| Error::invalid(path.display().to_string(), "json", e.to_string()))?;
        manifest.dir = dir.to_path_buf();
        Ok(manifest)
    }

    /// The entry of model `file`.
    pub fn model(&self, file: &str) -> Result<&ModelEntry> {
        self.models.get(file).ok_or_else(|| {
            super::onnx::backend_error(format!(
                "{} lists no model {file}; {MAKE}",
                self.dir.join("MANIFEST.json").display()
            ))
        })
    }

    /// The model file that held out fold `k`.
    pub fn fold_model(&self, k: usize) -> Option<&str> {
        self.models
            .iter()
            .find(|(_, m)| m.held_out_fold == Some(k))
            .map(|(f, _)| f.as_str())
    }

    /// The fold numbers, ascending.
    pub fn fold_numbers(&self) -> Vec<usize> {
        let mut k: Vec<usize> = self.folds.keys().filter_map(|s| s.parse().ok()).collect();
        k.sort_unstable();
        k
    }

    /// The image names of fold `k` (empty if there is no such fold).
    pub fn fold_images(&self, k: usize) -> &[String] {
        self.folds.get(&k.to_string()).map_or(&[], Vec::as_slice)
    }
}

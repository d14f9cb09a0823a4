//! The ONNX backend: a compact U-Net trained on CrackForest by
//! `tools/segment/train_crack_model.py` (files and manifest in
//! `diagnose/models/crack`), run through ONNX Runtime. Cracks are the pixels whose
//! probability reaches the threshold the script chose on the model's training
//! images; spalls come from the classical cues of [`super::spall`], since the
//! model has never seen one.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use image::RgbImage;
use ort::session::Session;
use ort::value::Tensor;

use super::manifest::{CrackManifest, FINAL_MODEL, MAKE, Normalisation};
use super::{ClassMasks, Segmenter, spall};
use crate::onnx_runtime::environment;
use crate::{Error, Result};

/// What this backend's errors are reported as.
const BACKEND: &str = "onnx segmentation (crack U-Net on ONNX Runtime)";

pub(super) fn backend_error(reason: impl Into<String>) -> Error {
    crate::onnx_runtime::backend_error(BACKEND, reason)
}

/// A crack model ready to segment images.
pub struct OnnxSegmenter {
    // ONNX Runtime's run takes `&mut`; the lock lets one segmenter serve many threads.
    session: Mutex<Session>,
    model: PathBuf,
    threshold: f32,
    normalisation: Normalisation,
    input: String,
    output: String,
    multiple: usize,
    pub spall: spall::SpallParams,
    /// Skip the spall cues (for crack-only data such as CrackForest).
    pub cracks_only: bool,
}

impl std::fmt::Debug for OnnxSegmenter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnnxSegmenter")
            .field("model", &self.model)
            .field("threshold", &self.threshold)
            .finish()
    }
}

impl OnnxSegmenter {
    /// The final model ([`FINAL_MODEL`]) of the built-in manifest.
    pub fn builtin() -> Result<Self> {
        Self::load(&CrackManifest::builtin()?, FINAL_MODEL)
    }

    /// Model `file` of `manifest`'s folder, with the threshold the manifest gives it.
    pub fn load(manifest: &CrackManifest, file: &str) -> Result<Self> {
        let entry = manifest.model(file)?;
        let model = manifest.dir.join(file);
        if !model.is_file() {
            return Err(backend_error(format!(
                "{} is missing; {MAKE}",
                model.display()
            )));
        }
        let env = environment(BACKEND)?;
        let session = Session::builder(env)
            .and_then(|mut b| b.commit_from_file(&model))
            .map_err(|e| backend_error(format!("{}: {e}", model.display())))?;
        Ok(OnnxSegmenter {
            session: Mutex::new(session),
            model,
            threshold: entry.threshold,
            normalisation: manifest.normalisation.clone(),
            input: manifest.input.name.clone(),
            output: manifest.output.name.clone(),
            multiple: manifest.input.size_multiple.max(1),
            spall: spall::SpallParams::default(),
            cracks_only: false,
        })
    }

    /// The model file.
    pub fn model_path(&self) -> &Path {
        &self.model
    }

    /// Probability at or over which a pixel is crack.
    pub fn threshold(&self) -> f32 {
        self.threshold
    }

    /// The model's crack probability per pixel, rows first. The image is padded
    /// by edge replication to the model's size multiple, and the padding cut off.
    pub fn probabilities(&self, image: &RgbImage) -> Result<Vec<f32>> {
        let (w, h) = (image.width() as usize, image.height() as usize);
        if w == 0 || h == 0 {
            return Ok(Vec::new());
        }
        let (pw, ph) = (
            w.div_ceil(self.multiple) * self.multiple,
            h.div_ceil(self.multiple) * self.multiple,
        );
        let tensor = Tensor::from_array(([1, 3, ph, pw], self.planes(image, pw, ph)))
            .map_err(|e| backend_error(format!("input {}: {e}", self.input)))?;
        let mut session = self
            .session
            .lock()
            .map_err(|_| backend_error("a previous run panicked"))?;
        let outputs = session
            .run(vec![(self.input.clone(), tensor)])
            .map_err(|e| backend_error(format!("running {}: {e}", self.model.display())))?;
        let (shape, prob) = outputs[self.output.as_str()]
            .try_extract_tensor::<f32>()
            .map_err(|e| backend_error(format!("output {}: {e}", self.output)))?;
        if prob.len() != pw * ph {
            return Err(backend_error(format!(
                "output {} has shape {shape:?}, expected [1, 1, {ph}, {pw}]",
                self.output
            )));
        }
        Ok((0..h)
            .flat_map(|y| prob[y * pw..y * pw + w].iter().copied())
            .collect())
    }

    /// The normalised channel planes of `image`, edge-padded to `pw × ph`.
    fn planes(&self, image: &RgbImage, pw: usize, ph: usize) -> Vec<f32> {
        let (w, h) = (image.width() as usize, image.height() as usize);
        let n = &self.normalisation;
        let raw = image.as_raw();
        let mut planes = vec![0.0f32; 3 * pw * ph];
        for c in 0..3 {
            let (scale, shift) = (n.scale / n.std[c], -n.mean[c] / n.std[c]);
            for y in 0..ph {
                let row = y.min(h - 1) * w;
                for x in 0..pw {
                    let v = raw[3 * (row + x.min(w - 1)) + c];
                    planes[(c * ph + y) * pw + x] = f32::from(v) * scale + shift;
                }
            }
        }
        planes
    }

    /// The crack mask alone, as booleans rows first.
    pub fn cracks(&self, image: &RgbImage) -> Result<Vec<bool>> {
        let t = self.threshold;
        Ok(self.probabilities(image)?.iter().map(|&p| p >= t).collect())
    }
}

impl Segmenter for OnnxSegmenter {
    fn name(&self) -> &'static str {
        "onnx"
    }

    fn segment_classes(&self, image: &RgbImage) -> Result<ClassMasks> {
        Ok(spall::with_spalls(
            image,
            &self.cracks(image)?,
            &self.spall,
            self.cracks_only,
        ))
    }
}

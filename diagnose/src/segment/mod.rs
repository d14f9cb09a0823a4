//! Defect segmentation behind one trait. Masks are 8-bit, 255 = defect. Two
//! backends: the dependency-free classical filters, and a crack U-Net trained on
//! CrackForest run through ONNX Runtime (spalls from the classical cues).

mod classical;
pub mod eval;
mod manifest;
mod onnx;
pub mod ridge;
pub mod spall;
mod tips;

use std::path::{Path, PathBuf};

use image::RgbImage;

pub use classical::{ClassicalSegmenter, CrackParams, hysteresis};
pub use manifest::{
    CrackManifest, FINAL_MODEL, InputSpec, MODEL_DIR, ModelEntry, Normalisation, OutputSpec,
};
pub use onnx::OnnxSegmenter;
pub use spall::SpallParams;

use crate::raster::Mask;
use crate::{Error, Result};

/// One mask per defect class the backend separates.
#[derive(Clone, Debug, PartialEq)]
pub struct ClassMasks {
    pub crack: Mask,
    pub spalling: Mask,
}

impl ClassMasks {
    /// Every class together: 255 where any class is.
    pub fn union(&self) -> Mask {
        let mut out = self.crack.clone();
        for (o, s) in out.pixels_mut().zip(self.spalling.pixels()) {
            o[0] = o[0].max(s[0]);
        }
        out
    }
}

/// A defect segmenter.
pub trait Segmenter: Send + Sync + std::fmt::Debug {
    /// The backend's name, as `--backend` spells it.
    fn name(&self) -> &'static str;
    /// A mask per class.
    fn segment_classes(&self, image: &RgbImage) -> Result<ClassMasks>;
    /// Every defect in one mask, 255 = defect.
    fn segment(&self, image: &RgbImage) -> Result<Mask> {
        Ok(self.segment_classes(image)?.union())
    }
}

/// The backends `--backend` names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    Classical,
    Onnx,
}

impl Backend {
    /// The name `--backend` and `--segmenter` spell it with.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Classical => "classical",
            Backend::Onnx => "onnx",
        }
    }
}

impl std::str::FromStr for Backend {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "classical" => Ok(Backend::Classical),
            "onnx" => Ok(Backend::Onnx),
            other => Err(Error::invalid(
                "--backend",
                "value",
                format!("{other:?} is not a backend (expected classical or onnx)"),
            )),
        }
    }
}

/// The segmenter of `backend`.
pub fn segmenter(backend: Backend) -> Result<Box<dyn Segmenter>> {
    match backend {
        Backend::Classical => Ok(Box::new(ClassicalSegmenter::default())),
        Backend::Onnx => Ok(Box::new(OnnxSegmenter::builtin()?)),
    }
}

/// Reads an image as 8-bit RGB.
pub fn read_rgb(path: &Path) -> Result<RgbImage> {
    let img = image::open(path).map_err(|e| Error::Image {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    Ok(img.to_rgb8())
}

/// Image files of `dir` (png, jpg, jpeg, tif, tiff), sorted by name.
pub fn image_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    let mut files = Vec::new();
    for entry in entries {
        let path = entry.map_err(|e| Error::io(dir, e))?.path();
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
        if matches!(
            ext.to_ascii_lowercase().as_str(),
            "png" | "jpg" | "jpeg" | "tif" | "tiff"
        ) {
            files.push(path);
        }
    }
    files.sort();
    Ok(files)
}

/// The mask file name of an image: its basename with the extension replaced by `.png`.
pub fn mask_name(image: &Path) -> String {
    let stem = image.file_stem().and_then(|s| s.to_str()).unwrap_or("mask");
    format!("{stem}.png")
}

/// Segments every image of `images` into `out` (created), one PNG mask per image
/// named after it, in name order, calling `progress(done, total)` after each;
/// returns the masks written.
pub fn segment_dir(
    seg: &dyn Segmenter,
    images: &Path,
    out: &Path,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<Vec<PathBuf>> {
    let files = image_files(images)?;
    if files.is_empty() {
        return Err(Error::invalid(
            images.display().to_string(),
            "images",
            "holds no png, jpg or tiff image",
        ));
    }
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let mut written = Vec::with_capacity(files.len());
    for file in &files {
        let mask = seg.segment(&read_rgb(file)?)?;
        let dest = out.join(mask_name(file));
        mask.save(&dest).map_err(|e| Error::Image {
            path: dest.clone(),
            reason: e.to_string(),
        })?;
        written.push(dest);
        progress(written.len(), files.len());
    }
    Ok(written)
}

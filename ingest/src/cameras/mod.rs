//! Camera models of an epoch: nerfstudio / instant-ngp / Blender `transforms.json`
//! and COLMAP text models, read into one form with poses in the internal (OpenCV)
//! convention of `twinvault_schema::camera`.

pub mod colmap;
pub mod transforms;

use std::path::{Path, PathBuf};

use twinvault_schema::camera::Matrix4;
use twinvault_schema::record::Intrinsics;

use crate::{IngestError, Result};

/// One image of an epoch and the camera that took it.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraFrame {
    /// Where the image file is.
    pub image_path: PathBuf,
    /// The basename of the image, as outputs name their per-frame files.
    pub file_name: String,
    /// Width and height 0, or focal lengths 0, when they follow from the image
    /// (the Blender form gives a field of view and no size).
    pub intrinsics: Intrinsics,
    /// Horizontal and vertical field of view in radians, when given that way.
    pub angle_x: Option<f64>,
    pub angle_y: Option<f64>,
    /// Camera-to-world, OpenCV axes: the prior when a prior file exists.
    pub pose: Matrix4,
    /// The pose of the main file when a separate prior was given (survey-grade
    /// or ground truth; what localization is scored against).
    pub reference_pose: Option<Matrix4>,
    /// Where the frame was described, for messages: `file` and `frames[3]`.
    pub described_in: PathBuf,
    pub field: String,
}

/// All frames of an epoch, in input order.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraSet {
    /// `transforms.json` or `colmap-text`.
    pub format: &'static str,
    pub frames: Vec<CameraFrame>,
    /// Sparse points of the model, if it has them (COLMAP `points3D.txt`).
    pub points: Option<twinvault_schema::PointCloud>,
}

impl CameraFrame {
    /// Fills in what the image size decides and checks it against what was given.
    pub fn complete(&mut self, width: u32, height: u32) -> Result<()> {
        let k = &mut self.intrinsics;
        let given = (k.width, k.height);
        if given != (0, 0) && given != (width, height) {
            return Err(IngestError::invalid(
                &self.image_path,
                "image size",
                format!(
                    "{width}×{height} disagrees with the intrinsics w={}, h={} of {} {}",
                    given.0,
                    given.1,
                    self.described_in.display(),
                    self.field
                ),
            ));
        }
        k.width = width;
        k.height = height;
        let focal = |angle: f64, size: u32| 0.5 * size as f64 / (0.5 * angle).tan();
        if k.fx == 0.0 {
            k.fx = self.angle_x.map_or(0.0, |a| focal(a, width));
        }
        if k.fy == 0.0 {
            k.fy = self.angle_y.map_or(k.fx, |a| focal(a, height));
        }
        if k.cx == 0.0 && k.cy == 0.0 {
            k.cx = width as f64 / 2.0;
            k.cy = height as f64 / 2.0;
        }
        if !(k.fx.is_finite() && k.fx > 0.0 && k.fy.is_finite() && k.fy > 0.0) {
            return Err(IngestError::invalid(
                &self.described_in,
                format!("{} focal length", self.field),
                format!("fx={}, fy={}: give fl_x/fl_y or camera_angle_x", k.fx, k.fy),
            ));
        }
        Ok(())
    }
}

/// Reads the camera model at `path`: a `transforms*.json` file, a folder holding
/// `transforms.json`, or a COLMAP text folder (`cameras.txt`, `images.txt`).
pub fn read_camera_set(path: &Path) -> Result<CameraSet> {
    if path.is_file() {
        return transforms::read(path);
    }
    if !path.is_dir() {
        return Err(IngestError::invalid(path, "path", "no such file or folder"));
    }
    let json = path.join("transforms.json");
    if json.is_file() {
        return transforms::read(&json);
    }
    for candidate in [
        path.to_path_buf(),
        path.join("sparse/0"),
        path.join("sparse"),
    ] {
        if candidate.join("cameras.txt").is_file() && candidate.join("images.txt").is_file() {
            return colmap::read(&candidate);
        }
    }
    Err(IngestError::invalid(
        path,
        "path",
        "holds neither transforms.json nor a COLMAP text model (cameras.txt, images.txt)",
    ))
}

//! Writers of one epoch's files: `transforms.json` in the nerfstudio layout and
//! OpenGL camera axes, 8-bit sRGB and 16-bit instance PNGs, `.npy` depth, and
//! pretty JSON. Each returns the number of bytes it wrote, for the summary.

use std::path::Path;

use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder};
use serde::Serialize;
use twinvault_schema::camera::{Matrix4, opencv_to_opengl};

use super::camera::{Camera, Intrinsics};
use super::npy::npy_f32;
use super::render::Frame;
use crate::{IngestError, Result};

pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<u64> {
    std::fs::write(path, bytes).map_err(|e| IngestError::io(path, e))?;
    Ok(bytes.len() as u64)
}

pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<u64> {
    let mut bytes = serde_json::to_vec_pretty(value)
        .map_err(|e| IngestError::invalid(path, "json", e.to_string()))?;
    bytes.push(b'\n');
    write_bytes(path, &bytes)
}

fn write_png(path: &Path, data: &[u8], w: u32, h: u32, color: ExtendedColorType) -> Result<u64> {
    let mut bytes = Vec::new();
    // Fixed settings so the same pixels always give the same file.
    PngEncoder::new_with_quality(&mut bytes, CompressionType::Fast, FilterType::Adaptive)
        .write_image(data, w, h, color)
        .map_err(|e| IngestError::invalid(path, "png", e.to_string()))?;
    write_bytes(path, &bytes)
}

pub fn write_rgb(path: &Path, rgb: &[u8], w: u32, h: u32) -> Result<u64> {
    write_png(path, rgb, w, h, ExtendedColorType::Rgb8)
}

pub fn write_gray8(path: &Path, px: &[u8], w: u32, h: u32) -> Result<u64> {
    write_png(path, px, w, h, ExtendedColorType::L8)
}

/// A 16-bit grayscale PNG (the encoder takes native-endian samples).
pub fn write_gray16(path: &Path, px: &[u16], w: u32, h: u32) -> Result<u64> {
    let bytes: Vec<u8> = px.iter().flat_map(|v| v.to_ne_bytes()).collect();
    write_png(path, &bytes, w, h, ExtendedColorType::L16)
}

pub fn write_depth(path: &Path, depth: &[f32], w: u32, h: u32) -> Result<u64> {
    write_bytes(path, &npy_f32(depth, h as usize, w as usize))
}

/// A rendered frame's four files under epoch folder `dir`: the image and its
/// depth, change and instance ground truth, all named after frame `name`.
pub fn write_frame(dir: &Path, name: &str, f: &Frame, w: u32, h: u32) -> Result<u64> {
    let gt = dir.join("gt");
    let png = format!("{name}.png");
    Ok(write_rgb(&dir.join("images").join(&png), &f.rgb, w, h)?
        + write_depth(
            &gt.join("depth").join(format!("{name}.npy")),
            &f.depth,
            w,
            h,
        )?
        + write_gray8(&gt.join("change").join(&png), &f.change, w, h)?
        + write_gray16(&gt.join("instances").join(&png), &f.instance, w, h)?)
}

#[derive(Serialize)]
struct FrameJson<'a> {
    file_path: &'a str,
    transform_matrix: Matrix4,
    /// A frame whose camera is not the shared one (a close-up) carries its own.
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    camera: Option<FrameCamera>,
}

/// Pinhole intrinsics as nerfstudio names them.
#[derive(Serialize)]
struct FrameCamera {
    fl_x: f64,
    fl_y: f64,
    cx: f64,
    cy: f64,
    w: u32,
    h: u32,
}

impl From<&Intrinsics> for FrameCamera {
    fn from(k: &Intrinsics) -> Self {
        Self {
            fl_x: k.fx,
            fl_y: k.fy,
            cx: k.cx,
            cy: k.cy,
            w: k.w,
            h: k.h,
        }
    }
}

#[derive(Serialize)]
struct TransformsJson<'a> {
    camera_model: &'static str,
    #[serde(flatten)]
    camera: FrameCamera,
    k1: f64,
    k2: f64,
    p1: f64,
    p2: f64,
    frames: Vec<FrameJson<'a>>,
}

/// `transforms.json` for `cameras` (OpenCV poses, converted to OpenGL here),
/// frame `i` named `file_paths[i]` and taken with `intrs[i]`: the first is the
/// shared camera, and a frame whose camera differs names its own.
pub fn write_transforms(
    path: &Path,
    intrs: &[Intrinsics],
    cameras: &[Camera],
    file_paths: &[String],
) -> Result<u64> {
    let Some(&k) = intrs.first() else {
        return Err(IngestError::invalid(path, "frames", "there are none"));
    };
    let frames = (cameras.iter().zip(file_paths).zip(intrs))
        .map(|((c, f), own)| FrameJson {
            file_path: f,
            transform_matrix: opencv_to_opengl(&c.c2w()),
            camera: (*own != k).then(|| FrameCamera::from(own)),
        })
        .collect();
    let t = TransformsJson {
        camera_model: "OPENCV",
        camera: FrameCamera::from(&k),
        k1: 0.0,
        k2: 0.0,
        p1: 0.0,
        p2: 0.0,
        frames,
    };
    write_json(path, &t)
}

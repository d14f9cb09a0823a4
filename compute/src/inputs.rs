//! Conversions from stored forms into what the algorithms compute on: encoded
//! image bytes into float images, stored intrinsics and poses into cameras.

use twinvault_schema::camera::Matrix4;
use twinvault_schema::record::Intrinsics;

use crate::field::PinholeCamera;
use crate::freq::ImageF32;

/// Decodes PNG/JPEG/TIFF bytes into an RGB float image in [0, 1] (sRGB values
/// kept as they are: the field reproduces what the camera recorded).
pub fn decode_rgb(bytes: &[u8]) -> Result<ImageF32, String> {
    let img = image::load_from_memory(bytes)
        .map_err(|e| e.to_string())?
        .to_rgb8();
    let (w, h) = img.dimensions();
    let data = img
        .into_raw()
        .into_iter()
        .map(|v| f32::from(v) / 255.0)
        .collect();
    Ok(ImageF32 {
        width: w as usize,
        height: h as usize,
        channels: 3,
        data,
    })
}

/// Encodes an RGB float image as PNG bytes.
pub fn encode_png(img: &ImageF32) -> Result<Vec<u8>, String> {
    let bytes: Vec<u8> = img
        .data
        .iter()
        .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
        .collect();
    let buf = image::RgbImage::from_raw(img.width as u32, img.height as u32, bytes)
        .ok_or("image data does not match its size")?;
    let mut out = std::io::Cursor::new(Vec::new());
    buf.write_to(&mut out, image::ImageFormat::Png)
        .map_err(|e| e.to_string())?;
    Ok(out.into_inner())
}

/// A mask as an 8-bit grey PNG: 255 where set, 0 elsewhere.
pub fn encode_mask_png(mask: &[bool], width: usize, height: usize) -> Result<Vec<u8>, String> {
    let bytes: Vec<u8> = mask.iter().map(|&m| if m { 255 } else { 0 }).collect();
    let buf = image::GrayImage::from_raw(width as u32, height as u32, bytes)
        .ok_or("mask does not match its size")?;
    let mut out = std::io::Cursor::new(Vec::new());
    buf.write_to(&mut out, image::ImageFormat::Png)
        .map_err(|e| e.to_string())?;
    Ok(out.into_inner())
}

/// The stored intrinsics of a pinhole camera: the inverse of [`camera`].
pub fn intrinsics_of(c: &PinholeCamera) -> Intrinsics {
    Intrinsics {
        width: c.width as u32,
        height: c.height as u32,
        fx: c.fx,
        fy: c.fy,
        cx: c.cx,
        cy: c.cy,
        ..Intrinsics::default()
    }
}

/// The camera of stored intrinsics and an OpenCV camera-to-world pose; refuses
/// lens distortion (rays are traced through an ideal pinhole).
pub fn camera(k: &Intrinsics, c2w: &Matrix4) -> Result<PinholeCamera, String> {
    if [k.k1, k.k2, k.p1, k.p2].iter().any(|d| d.abs() > 1e-9) {
        return Err("lens distortion is not supported: undistort the images first".into());
    }
    if k.width == 0 || k.height == 0 || !(k.fx > 0.0 && k.fy > 0.0) {
        return Err(format!(
            "intrinsics {}x{} fx {} fy {} are incomplete",
            k.width, k.height, k.fx, k.fy
        ));
    }
    Ok(PinholeCamera {
        fx: k.fx,
        fy: k.fy,
        cx: k.cx,
        cy: k.cy,
        width: k.width as usize,
        height: k.height as usize,
        c2w: *c2w,
    })
}

//! Novel views of a stored version: its field read back from the bricks and
//! rendered from given cameras, with depth as 16-bit millimetre PNGs.

use twinvault_schema::ObjectId;
use twinvault_store::Store;

use super::stored::read_field;
use crate::field::{PinholeCamera, TrainedField};
use crate::reconstruct::{RenderedView, render_view};
use crate::{ComputeError, Result};

/// Depth is written where a ray gathered at least this much opacity; 0 elsewhere.
pub const DEPTH_MIN_OPACITY: f32 = 0.5;

/// The trained field of `asset`'s version `rev` (a branch, tag or hash).
pub fn load_version_field(
    store: &Store,
    asset: &str,
    rev: &str,
) -> Result<(ObjectId, TrainedField)> {
    let id = store.resolve(asset, rev)?;
    let version = store.version(&id)?;
    let tree = ObjectId::from_ref(version.field.as_ref())?.ok_or_else(|| {
        ComputeError::invalid(
            format!("version {} of {asset:?}", id.short()),
            "has no field",
        )
    })?;
    Ok((id, read_field(store.objects(), &tree)?))
}

/// Renders `asset`'s version `rev` from each camera, in order.
pub fn render_version(
    store: &Store,
    asset: &str,
    rev: &str,
    cameras: &[PinholeCamera],
) -> Result<(ObjectId, Vec<RenderedView>)> {
    let (id, field) = load_version_field(store, asset, rev)?;
    Ok((id, cameras.iter().map(|c| render_view(&field, c)).collect()))
}

/// Depth along each ray in millimetres as a 16-bit grey PNG (0 = no surface,
/// 65535 = at or past 65.535 m).
pub fn depth_png_mm(view: &RenderedView) -> Result<Vec<u8>> {
    let (w, h) = (view.image.width as u32, view.image.height as u32);
    let mm: Vec<u16> = view
        .depth
        .iter()
        .zip(&view.opacity)
        .map(|(&d, &a)| {
            if a >= DEPTH_MIN_OPACITY && d.is_finite() {
                (d * 1000.0).round().clamp(0.0, 65535.0) as u16
            } else {
                0
            }
        })
        .collect();
    let img = image::ImageBuffer::<image::Luma<u16>, _>::from_raw(w, h, mm)
        .ok_or_else(|| ComputeError::invalid("depth", "size does not match the image"))?;
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)
        .map_err(|e| ComputeError::invalid("depth PNG", e.to_string()))?;
    Ok(out.into_inner())
}

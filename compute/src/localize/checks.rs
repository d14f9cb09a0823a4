//! Input checks of the localizer: image and camera sizes, the configuration,
//! and what the render closure returns.

use super::spatial::Plane;
use super::{LocalizeConfig, LocalizeError, ReferenceView};
use crate::field::PinholeCamera;
use crate::freq::ImageF32;

pub fn luminance_plane(image: &ImageF32) -> Result<Plane, LocalizeError> {
    let (w, h) = (image.width, image.height);
    if image.channels == 0 || image.data.len() != w * h * image.channels {
        return Err(LocalizeError::BadInput(format!(
            "image data holds {} values, not {w}×{h}×{}",
            image.data.len(),
            image.channels
        )));
    }
    Plane::new(w, h, image.luminance())
        .ok_or_else(|| LocalizeError::BadInput("luminance size".into()))
}

pub fn checked_render(
    render: &(dyn Fn(&PinholeCamera) -> ReferenceView + Sync),
    camera: &PinholeCamera,
) -> Result<ReferenceView, LocalizeError> {
    let view = render(camera);
    let (w, h) = (camera.width, camera.height);
    if view.image.width != w || view.image.height != h || view.coords.len() != w * h {
        return Err(LocalizeError::BadInput(format!(
            "render gave a {}×{} image and {} coordinates for a {w}×{h} camera",
            view.image.width,
            view.image.height,
            view.coords.len()
        )));
    }
    Ok(view)
}

pub fn validate(
    image: &ImageF32,
    prior: &PinholeCamera,
    cfg: &LocalizeConfig,
) -> Result<(), LocalizeError> {
    let bad = |what: String| Err(LocalizeError::BadInput(what));
    if image.width != prior.width || image.height != prior.height {
        return bad(format!(
            "image is {}×{}, the prior camera {}×{}",
            image.width, image.height, prior.width, prior.height
        ));
    }
    if cfg.levels == 0 || cfg.levels > 8 || (image.width.min(image.height) >> (cfg.levels - 1)) < 4
    {
        return bad(format!(
            "{} levels for a {}×{} image",
            cfg.levels, image.width, image.height
        ));
    }
    if cfg.patch < 2 || cfg.stride == 0 || cfg.stride > cfg.patch {
        return bad(format!("patch {} with stride {}", cfg.patch, cfg.stride));
    }
    if cfg.lattice_step == 0
        || cfg.patch_radius == 0
        || cfg.outer_iterations == 0
        || cfg.min_matches < 4
    {
        return bad(
            "lattice step, patch radius, outer iterations must be positive, min matches ≥ 4".into(),
        );
    }
    let positive = [
        cfg.search_radius_px,
        cfg.refine_search_radius_px,
        cfg.inlier_threshold_px,
        cfg.huber_delta_px,
        cfg.huber_delta_m,
        cfg.max_rms_px,
    ];
    if positive.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return bad("radii, thresholds and Huber deltas must be positive".into());
    }
    if !(prior.fx > 0.0 && prior.fy > 0.0) {
        return bad(format!("focal lengths {} {}", prior.fx, prior.fy));
    }
    Ok(())
}

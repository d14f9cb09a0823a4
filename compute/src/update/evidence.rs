//! What a new epoch says changed (seed equation 15's two sides): X_ref from
//! the parent twin rendered at each camera, X̂ from the new epoch's own
//! plane-sweep matches in a band around the twin's surface, and the change map
//! of equations 16–17 and the CRF between them.

use crate::change::{ChangeConfig, ChangeMap, detect};
use crate::field::{PinholeCamera, Ray, TrainView, TrainedField, point};
use crate::reconstruct::{RenderedView, render_view};
use crate::stereo::{StereoConfig, StereoDepth, StereoView, cross_check, plane_sweep};

/// How the new epoch's evidence is gathered.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EvidenceConfig {
    pub stereo: StereoConfig,
    /// The sweep looks this far in front of and behind the twin's surface, metres.
    pub sweep_band_m: f32,
    /// A pixel has a twin surface where the render's opacity reaches this.
    pub min_opacity: f32,
    pub change: ChangeConfig,
}

impl Default for EvidenceConfig {
    fn default() -> Self {
        Self {
            // The band sweep around the twin keeps the fronto-parallel planes and
            // no uniqueness test: the update's figures were measured with them.
            stereo: StereoConfig {
                world_axis_planes: false,
                uniqueness_margin: 0.0,
                ..StereoConfig::default()
            },
            sweep_band_m: 0.4,
            min_opacity: 0.5,
            change: ChangeConfig::default(),
        }
    }
}

/// One image's two sides of equation 15 and its change map.
#[derive(Clone, Debug)]
pub struct ViewEvidence {
    /// The parent twin from this camera.
    pub rendered: RenderedView,
    /// Row-major X_ref: the twin's surface point per pixel.
    pub x_ref: Vec<Option<[f32; 3]>>,
    /// The new epoch's matches (lattice pixels that passed the cross-check).
    pub matches: Vec<StereoDepth>,
    /// Row-major X̂ at the matched pixels.
    pub x_hat: Vec<Option<[f32; 3]>>,
    pub change: ChangeMap,
}

/// Matches every view against the others around the twin's surface and
/// compares; `views` carry the processed luminance the matcher uses.
pub fn gather_evidence(
    parent: &TrainedField,
    views: &[TrainView],
    config: &EvidenceConfig,
) -> Vec<ViewEvidence> {
    let rendered: Vec<RenderedView> = views
        .iter()
        .map(|v| render_view(parent, &v.camera))
        .collect();
    let surface: Vec<Vec<Option<f32>>> = rendered
        .iter()
        .map(|r| {
            r.depth
                .iter()
                .zip(&r.opacity)
                .map(|(&d, &a)| (a >= config.min_opacity && d.is_finite()).then_some(d))
                .collect()
        })
        .collect();
    let stereo: Vec<StereoView<'_>> = views
        .iter()
        .map(|v| StereoView {
            camera: &v.camera,
            luma: &v.aux,
        })
        .collect();
    let band = config.sweep_band_m;
    let raw: Vec<Vec<StereoDepth>> = (0..views.len())
        .map(|r| {
            let near = parent.settings.near;
            let range =
                |pixel: usize, _: &Ray| surface[r][pixel].map(|d| ((d - band).max(near), d + band));
            plane_sweep(&stereo, r, &range, &config.stereo)
        })
        .collect();
    let cameras: Vec<PinholeCamera> = views.iter().map(|v| v.camera).collect();
    let matches = cross_check(
        &cameras,
        &raw,
        config.stereo.lattice,
        config.stereo.cross_check,
    );
    views
        .iter()
        .zip(rendered)
        .zip(surface)
        .zip(matches)
        .map(|(((v, rendered), surface), matches)| {
            let cam = &v.camera;
            let at =
                |pixel: usize, t: f32| point(&cam.ray(pixel % cam.width, pixel / cam.width), t);
            let x_ref: Vec<Option<[f32; 3]>> = surface
                .iter()
                .enumerate()
                .map(|(p, d)| d.map(|d| at(p, d)))
                .collect();
            let mut x_hat = vec![None; x_ref.len()];
            for m in &matches {
                x_hat[m.pixel] = Some(at(m.pixel, m.distance));
            }
            let change = detect(
                &x_hat,
                &x_ref,
                &v.rgb,
                cam.width,
                cam.height,
                &config.change,
            );
            ViewEvidence {
                rendered,
                x_ref,
                matches,
                x_hat,
                change,
            }
        })
        .collect()
}

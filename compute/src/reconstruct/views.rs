//! Views of a trained field from any camera: colour, depth and opacity per
//! pixel, or the geometry alone where the colours come from elsewhere.

use rayon::prelude::*;

use crate::field::{
    PinholeCamera, RayScratch, RenderSettings, TrainedField, march_ray, render_ray, visible_matter,
};
use crate::freq::ImageF32;

/// A rendered view: RGB image, depth (metres along the ray) and opacity.
#[derive(Clone, Debug)]
pub struct RenderedView {
    pub image: ImageF32,
    /// The expected depth: smooth across part-opaque pixels, what matching is built on.
    pub depth: Vec<f32>,
    /// The median depth ([`RayScratch::median_depth`]): on the surface where
    /// the expectation is pulled toward the box exit; X̂ is read from it.
    pub median_depth: Vec<f32>,
    pub opacity: Vec<f32>,
}

/// One rendered pixel: colour, [expected, median] depth, opacity.
type RenderedPixel = ([f32; 3], [f32; 2], f32);

/// A render steps over empty blocks only where less than this share of the
/// blocks holds matter.
const SKIP_BELOW_OCCUPIED: f64 = 0.8;

/// Renders the trained field from `camera`, rows in parallel, stepping over
/// blocks with no light-stopping matter where there are enough of them.
pub fn render_view(trained: &TrainedField, camera: &PinholeCamera) -> RenderedView {
    render_with::<true>(trained, camera, &trained.settings)
}

/// [`render_view`] without the colours (the image is black), marched as
/// `settings` say: depth, median depth and opacity, about a tenth sooner at
/// the same settings, for a view whose colours come from a photograph
/// ([`render_colours`] fills in the rest).
pub fn render_geometry(
    trained: &TrainedField,
    camera: &PinholeCamera,
    settings: &RenderSettings,
) -> RenderedView {
    render_with::<false>(trained, camera, settings)
}

/// Renders the colour of the pixels `wanted` flags (row-major) into `view`,
/// a render of `trained` from `camera` marched as `settings` say.
pub fn render_colours(
    trained: &TrainedField,
    camera: &PinholeCamera,
    settings: &RenderSettings,
    view: &mut RenderedView,
    wanted: &[bool],
) {
    let pixels: Vec<usize> = (0..wanted.len()).filter(|&p| wanted[p]).collect();
    let colours: Vec<[f32; 3]> = pixels
        .par_iter()
        .map_init(RayScratch::default, |scratch, &p| {
            let ray = camera.ray(p % camera.width, p / camera.width);
            let o = render_ray(
                &trained.field,
                &trained.background,
                None,
                &ray,
                settings,
                0.5,
                scratch,
            );
            o.rgb
        })
        .collect();
    for (p, rgb) in pixels.into_iter().zip(colours) {
        view.image.data[p * 3..p * 3 + 3].copy_from_slice(&rgb.map(|c| c.clamp(0.0, 1.0)));
    }
}

fn render_with<const COLOUR: bool>(
    trained: &TrainedField,
    camera: &PinholeCamera,
    settings: &RenderSettings,
) -> RenderedView {
    let (w, h) = (camera.width, camera.height);
    let matter = visible_matter(&trained.field, settings);
    // Looking a sample's block up costs about what skipping saves where few
    // are empty (+15–20 % on the synthetic bridge's twin, fog in every block).
    let skip = (matter.fraction() < SKIP_BELOW_OCCUPIED).then_some(&matter);
    let rows: Vec<Vec<RenderedPixel>> = (0..h)
        .into_par_iter()
        .map(|j| {
            let mut scratch = RayScratch::default();
            (0..w)
                .map(|i| {
                    let ray = camera.ray(i, j);
                    let o = march_ray::<COLOUR>(
                        &trained.field,
                        &trained.background,
                        skip,
                        &ray,
                        settings,
                        0.5,
                        &mut scratch,
                    );
                    (o.rgb, [o.depth, scratch.median_depth()], o.opacity)
                })
                .collect()
        })
        .collect();
    let mut image = ImageF32::filled(w, h, 3, 0.0);
    let mut depth = Vec::with_capacity(w * h);
    let mut median_depth = Vec::with_capacity(w * h);
    let mut opacity = Vec::with_capacity(w * h);
    for (k, (rgb, [d, m], a)) in rows.into_iter().flatten().enumerate() {
        image.data[k * 3..k * 3 + 3].copy_from_slice(&rgb.map(|c| c.clamp(0.0, 1.0)));
        depth.push(d);
        median_depth.push(m);
        opacity.push(a);
    }
    RenderedView {
        image,
        depth,
        median_depth,
        opacity,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::{Background, CHANNELS, DENSITY, VoxelField};
    use crate::jobs::registration::{REFERENCE_STEP_VOXELS, photographed_twin_view};
    use crate::localize::{PhotographChoice, ReferenceView};
    use crate::reconstruct::InputView;

    /// A 3 m × 2 m box of varied fog and colour in front of a camera at the origin.
    fn foggy_twin() -> TrainedField {
        let mut field = VoxelField::empty([30, 20, 12], [-1.5, -1.0, 3.0], 0.1, 0.01);
        for (i, v) in field.grid.data.iter_mut().enumerate() {
            let voxel = i / CHANNELS;
            *v = if i % CHANNELS == DENSITY {
                ((voxel * 7919 % 101) as f32 / 101.0 - 0.6) * 8.0
            } else {
                ((i * 31 % 23) as f32 / 23.0 - 0.5) * 3.0
            };
        }
        TrainedField {
            field,
            background: Background::new(8, 4),
            settings: RenderSettings {
                step: 0.05,
                near: 0.0,
                min_transmittance: 1e-3,
            },
            final_mse: 0.0,
            plane_points: 0,
            line_points: 0,
            occupied_fraction: 1.0,
        }
    }

    fn camera_at(x: f64) -> PinholeCamera {
        let mut c2w = [[0.0; 4]; 4];
        (0..4).for_each(|k| c2w[k][k] = 1.0);
        c2w[0][3] = x;
        PinholeCamera {
            fx: 40.0,
            fy: 40.0,
            cx: 24.0,
            cy: 18.0,
            width: 48,
            height: 36,
            c2w,
        }
    }

    #[test]
    fn the_geometry_alone_is_the_full_renders_and_its_colours_fill_in() {
        let twin = foggy_twin();
        let camera = camera_at(0.0);
        let full = render_view(&twin, &camera);
        let mut geometry = render_geometry(&twin, &camera, &twin.settings);
        assert_eq!(geometry.depth, full.depth);
        assert_eq!(geometry.median_depth, full.median_depth);
        assert_eq!(geometry.opacity, full.opacity);
        assert!(geometry.image.data.iter().all(|&c| c == 0.0));
        let wanted: Vec<bool> = (0..48 * 36).map(|p| p % 3 == 0).collect();
        render_colours(&twin, &camera, &twin.settings, &mut geometry, &wanted);
        for (p, want) in wanted.iter().enumerate() {
            let (a, b) = (
                &geometry.image.data[p * 3..p * 3 + 3],
                &full.image.data[p * 3..p * 3 + 3],
            );
            if *want {
                assert_eq!(a, b, "pixel {p}");
            } else {
                assert_eq!(a, [0.0; 3], "pixel {p}");
            }
        }
    }

    #[test]
    fn a_photographed_view_marches_colours_only_where_the_photograph_does_not_reach() {
        let twin = foggy_twin();
        let (camera, station) = (camera_at(0.0), camera_at(0.3));
        // The station's photograph: a ramp, so every reached pixel's colour is its own.
        let mut image = ImageF32::filled(48, 36, 3, 0.0);
        for (i, v) in image.data.iter_mut().enumerate() {
            *v = (i % 97) as f32 / 97.0;
        }
        let photographs = [InputView {
            camera: station,
            image,
        }];
        let view = photographed_twin_view(
            &twin,
            &photographs,
            &PhotographChoice::default(),
            &camera,
            0.5,
        );
        let photo = crate::localize::Photograph {
            camera: &photographs[0].camera,
            image: &photographs[0].image,
        };
        // The same twin marched at the reference's coarser step.
        let mut coarse = twin.clone();
        coarse.settings.step = twin.field.voxel_size() * REFERENCE_STEP_VOXELS;
        let coarse_view = render_view(&coarse, &camera);
        let unreached = photo.unreached(&camera, &coarse_view.depth);
        let expected = ReferenceView::through_photograph(
            &camera,
            coarse_view,
            photo,
            0.5,
            PhotographChoice::default().edge_margin_px,
        );
        assert!(unreached.iter().any(|u| *u) && unreached.iter().any(|u| !*u));
        assert_eq!(view, expected);
    }
}

//! The reference view from the twin's own renderer: world points from the
//! radiance field's depth along each pixel's ray, where the field is opaque.

use super::ReferenceView;
use crate::field::PinholeCamera;
use crate::reconstruct::RenderedView;

impl ReferenceView {
    /// `rendered` (from [`crate::reconstruct::render_view`] at `camera`) with a world
    /// point `origin + depth · dir` for every pixel whose opacity reaches
    /// `min_opacity`. The field's depth is an expectation that gives the
    /// background's share `1 − opacity` the ray's exit distance, so only
    /// near-opaque pixels (0.9 or more) lie on the surface within a voxel or so.
    pub fn from_rendered(camera: &PinholeCamera, rendered: RenderedView, min_opacity: f32) -> Self {
        let w = camera.width;
        let points = |depths: &[f32]| -> Vec<Option<[f32; 3]>> {
            depths
                .iter()
                .zip(&rendered.opacity)
                .enumerate()
                .map(|(p, (&depth, &opacity))| {
                    (opacity >= min_opacity && depth.is_finite() && depth > 0.0).then(|| {
                        let ray = camera.ray(p % w, p / w);
                        std::array::from_fn(|k| ray.origin[k] + depth * ray.dir[k])
                    })
                })
                .collect()
        };
        let coords = points(&rendered.depth);
        let surface = Some(points(&rendered.median_depth));
        Self {
            camera: *camera,
            image: rendered.image,
            coords,
            surface,
            colour_depth: Some(rendered.depth),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::freq::ImageF32;

    #[test]
    fn depth_along_the_ray_becomes_the_world_point_where_opaque() {
        let mut c2w = [[0.0; 4]; 4];
        (0..4).for_each(|k| c2w[k][k] = 1.0);
        c2w[0][3] = 0.5;
        let camera = PinholeCamera {
            fx: 40.0,
            fy: 40.0,
            cx: 16.0,
            cy: 12.0,
            width: 32,
            height: 24,
            c2w,
        };
        // A wall at z = 5: the ray through each pixel reaches it after 5 / dir_z.
        let depth: Vec<f32> = (0..32 * 24)
            .map(|p| 5.0 / camera.ray(p % 32, p / 32).dir[2])
            .collect();
        let mut opacity = vec![1.0f32; 32 * 24];
        opacity[3] = 0.4;
        let rendered = RenderedView {
            image: ImageF32::filled(32, 24, 3, 0.5),
            median_depth: depth.iter().map(|d| d + 0.1).collect(),
            depth,
            opacity,
        };
        let view = ReferenceView::from_rendered(&camera, rendered, 0.9);
        assert_eq!(view.coords[3], None);
        let p = view.coords[7 * 32 + 20].expect("opaque pixel");
        let expected = [
            0.5 + 5.0 * (20.5 - 16.0) / 40.0,
            5.0 * (7.5 - 12.0) / 40.0,
            5.0,
        ];
        for k in 0..3 {
            assert!(
                (f64::from(p[k]) - expected[k]).abs() < 1e-4,
                "{p:?} vs {expected:?}"
            );
        }
        // X̂ is read from the median depth, 10 cm farther along the same ray.
        let surface = view.surface.as_ref().expect("a field's render has both");
        assert_eq!(surface[3], None);
        let q = surface[7 * 32 + 20].expect("opaque pixel");
        let apart = (0..3).map(|k| (q[k] - p[k]).powi(2)).sum::<f32>().sqrt();
        assert!((apart - 0.1).abs() < 1e-4, "{apart}");
    }

    /// A textured slab of voxels at z = 5 m, the kind of twin `render_view` draws.
    fn slab_field() -> crate::field::TrainedField {
        use crate::field::{
            Background, CHANNELS, DENSITY, RenderSettings, TrainedField, VoxelField,
        };
        let voxel = 0.05;
        let mut field = VoxelField::empty([96, 72, 8], [-2.4, -1.8, 4.8], voxel, 0.01);
        for z in 0..8 {
            for y in 0..72 {
                for x in 0..96 {
                    let (wx, wy) = (
                        -2.4 + (x as f64 + 0.5) * voxel,
                        -1.8 + (y as f64 + 0.5) * voxel,
                    );
                    let waves = [
                        (7.1, 2.3, 0.2),
                        (-3.7, 9.4, 1.3),
                        (13.3, -11.2, 2.1),
                        (1.9, 17.9, 0.4),
                    ];
                    let grey: f64 = 0.5
                        + waves
                            .iter()
                            .map(|(a, b, p)| 0.1 * (a * wx + b * wy + p).sin())
                            .sum::<f64>();
                    let raw_colour = (grey / (1.0 - grey)).ln() as f32;
                    let o = field.voxel_index(x, y, z) * CHANNELS;
                    field.grid.data[o + DENSITY] = if z >= 4 { 40.0 } else { -40.0 };
                    field.grid.data[o + 1..o + CHANNELS].fill(raw_colour);
                }
            }
        }
        TrainedField {
            field,
            background: Background::new(8, 4),
            settings: RenderSettings {
                step: 0.5 * voxel as f32,
                near: 0.0,
                min_transmittance: 1e-3,
            },
            final_mse: 0.0,
            plane_points: 0,
            line_points: 0,
            occupied_fraction: 1.0,
        }
    }

    #[test]
    fn localizes_against_a_radiance_field_through_render_view() {
        use crate::localize::{LocalizeConfig, localize};
        use crate::reconstruct::render_view;
        let trained = slab_field();
        let render =
            |c: &PinholeCamera| ReferenceView::from_rendered(c, render_view(&trained, c), 0.9);
        let mut c2w = [[0.0; 4]; 4];
        (0..4).for_each(|k| c2w[k][k] = 1.0);
        let truth = PinholeCamera {
            fx: 190.0,
            fy: 190.0,
            cx: 80.0,
            cy: 60.0,
            width: 160,
            height: 120,
            c2w,
        };
        let mut prior = truth;
        prior.c2w[0][3] += 0.08;
        prior.c2w[1][3] -= 0.05;
        let image = render(&truth).image;
        let cfg = LocalizeConfig {
            levels: 3,
            ..LocalizeConfig::default()
        };
        let found = localize(&image, &prior, &render, &cfg).expect("localizes");
        let c = found.camera.centre();
        let error = (c[0].powi(2) + c[1].powi(2) + c[2].powi(2)).sqrt();
        println!(
            "radiance field: {:.1} mm off, {} of {} matches",
            error * 1e3,
            found.inliers,
            found.matches
        );
        assert!(error < 0.01, "{c:?}");
    }
}

//! The initial twin from a few posed views (seed §3.1): images enhanced in the
//! frequency domain, rays drawn by saliency, the field trained with geometric
//! priors, and its surface extracted. Each contribution can be switched off
//! for the ablations of Table 1.

use std::sync::atomic::AtomicBool;

use rayon::prelude::*;
use twinvault_schema::Mesh;

use crate::field::{
    DENSITY, PinholeCamera, Ray, TrainConfig, TrainError, TrainProgress, TrainView, TrainedField,
    VoxelField, ray_aabb,
};
use crate::freq::{EnhanceConfig, ImageF32, SaliencyConfig, enhance, histogram_equalize, saliency};
use crate::mesh::{keep_seen_triangles, marching_cubes};
use crate::stereo::planar::{PlanarConfig, densify};
use crate::stereo::{StereoConfig, StereoDepth, StereoView, box_blur, cross_check, plane_sweep};

mod views;

pub use views::{RenderedView, render_colours, render_geometry, render_view};

/// Which of the seed's contributions run, and their parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct ReconstructOptions {
    /// Equations 1–3 on; off: histogram equalisation instead (`--no-freq`).
    pub frequency_enhancement: bool,
    /// Equation-4 saliency sampling on; off: every pixel equally likely (`--uniform-sampling`).
    pub saliency_sampling: bool,
    /// L_plane and L_line on (`--no-geo` sets both weights to zero).
    pub geometric_priors: bool,
    pub enhance: EnhanceConfig,
    pub saliency: SaliencyConfig,
    /// Plane-sweep stereo depths between the views anchor the geometry.
    pub stereo_depth: bool,
    /// Match on the enhanced luminance rather than the photographs' own:
    /// off by default, since the enhancement's gains lift sensor noise with
    /// the weak texture (full-size bridge, 5 views: median depth error of the
    /// cross-checked matches inside the box 8.2 % enhanced, 4.3 % raw).
    pub stereo_on_enhanced: bool,
    pub stereo: StereoConfig,
    /// Uniform segments whose matches agree on one plane take its depth
    /// between those matches, and the fills are cross-checked like matches.
    pub planar_fill: bool,
    pub planar: PlanarConfig,
    pub train: TrainConfig,
    /// Opacity over one voxel at which the surface is extracted.
    pub surface_alpha: f32,
    /// Drop the triangles no input view sees within this many metres of its
    /// rendered depth (`None` keeps them all).
    pub cull_unseen_m: Option<f32>,
}

impl Default for ReconstructOptions {
    fn default() -> Self {
        Self {
            frequency_enhancement: true,
            saliency_sampling: true,
            geometric_priors: true,
            enhance: EnhanceConfig::default(),
            saliency: SaliencyConfig::default(),
            stereo_depth: true,
            stereo_on_enhanced: false,
            stereo: StereoConfig::default(),
            planar_fill: true,
            planar: PlanarConfig::default(),
            train: TrainConfig::default(),
            surface_alpha: 0.5,
            cull_unseen_m: Some(0.3),
        }
    }
}

impl ReconstructOptions {
    /// Scales every stage's iterations by `f`; a scaled stage keeps at least
    /// one. The error is the reason; the caller names the setting.
    pub fn scale_iterations(&mut self, f: f64) -> Result<(), String> {
        if !(f.is_finite() && f > 0.0) {
            return Err(format!("{f} is not a positive number"));
        }
        for stage in [&mut self.train.coarse, &mut self.train.fine] {
            stage.iterations = ((stage.iterations as f64 * f).round() as usize).max(1);
        }
        Ok(())
    }

    /// Every stage draws `rays` rays a batch.
    pub fn set_rays_per_batch(&mut self, rays: usize) -> Result<(), String> {
        if rays == 0 {
            return Err("must be at least 1".into());
        }
        for stage in [&mut self.train.coarse, &mut self.train.fine] {
            stage.rays_per_batch = rays;
        }
        Ok(())
    }
}

/// `x0,y0,z0,x1,y1,z1` as a box, each minimum below its maximum. The error is
/// the reason; the caller names the setting.
pub fn parse_bounds(v: &[f64]) -> Result<[[f64; 3]; 2], String> {
    let &[x0, y0, z0, x1, y1, z1] = v else {
        return Err(format!(
            "{} values given, 6 expected (x0,y0,z0,x1,y1,z1)",
            v.len()
        ));
    };
    let b = [[x0, y0, z0], [x1, y1, z1]];
    if (0..3).any(|k| !(b[0][k].is_finite() && b[1][k].is_finite() && b[1][k] > b[0][k])) {
        return Err(format!(
            "{v:?} is not x0,y0,z0,x1,y1,z1 with each minimum below its maximum"
        ));
    }
    Ok(b)
}

/// One input image and its camera (RGB, values in [0, 1]).
#[derive(Clone, Debug)]
pub struct InputView {
    pub camera: PinholeCamera,
    pub image: ImageF32,
}

/// The trained field and its surface.
#[derive(Debug)]
pub struct Reconstruction {
    pub trained: TrainedField,
    pub mesh: Mesh,
    /// The stereo depths each input view trained with: (pixel, distance along
    /// its ray, metres).
    pub stereo_depths: Vec<Vec<(usize, f32)>>,
}

/// Turns input images into training views: the auxiliary luminance and the
/// sampling weights follow the options.
pub fn prepare_views(inputs: &[InputView], options: &ReconstructOptions) -> Vec<TrainView> {
    let mut views: Vec<TrainView> = inputs
        .iter()
        .map(|v| {
            let rgb: Vec<[f32; 3]> = v
                .image
                .data
                .chunks_exact(v.image.channels)
                .map(|p| {
                    if p.len() >= 3 {
                        [p[0], p[1], p[2]]
                    } else {
                        [p[0]; 3]
                    }
                })
                .collect();
            let processed = if options.frequency_enhancement {
                enhance(&v.image, &options.enhance)
            } else {
                histogram_equalize(&v.image)
            };
            let sampling = if options.saliency_sampling {
                saliency(&processed, &options.saliency)
            } else {
                vec![1.0; rgb.len()]
            };
            TrainView {
                camera: v.camera,
                rgb,
                aux: processed.luminance(),
                sampling,
                depth_prior: Vec::new(),
            }
        })
        .collect();
    if options.stereo_depth {
        let lumas: Vec<Vec<f32>> = if options.stereo_on_enhanced {
            views.iter().map(|v| v.aux.clone()).collect()
        } else {
            inputs.iter().map(|v| v.image.luminance()).collect()
        };
        let r = options.stereo.blur_radius;
        let lumas: Vec<Vec<f32>> = views
            .iter()
            .zip(lumas)
            .map(|(v, l)| box_blur(&l, v.camera.width, v.camera.height, r))
            .collect();
        let planar = options.planar_fill.then_some(&options.planar);
        add_stereo_depths(
            &mut views,
            &lumas,
            &options.stereo,
            planar,
            &options.train.bounds,
        );
    }
    views
}

/// Plane-sweeps every view against the others on `lumas` (one per view),
/// keeps the cross-checked matches and, with `planar`, fills their planes.
fn add_stereo_depths(
    views: &mut [TrainView],
    lumas: &[Vec<f32>],
    config: &StereoConfig,
    planar: Option<&PlanarConfig>,
    bounds: &[[f64; 3]; 2],
) {
    let range = |_: usize, ray: &Ray| ray_box(bounds, ray);
    let depths: Vec<Vec<StereoDepth>> = {
        let stereo: Vec<StereoView<'_>> = views
            .iter()
            .zip(lumas)
            .map(|(v, luma)| StereoView {
                camera: &v.camera,
                luma,
            })
            .collect();
        let raw: Vec<_> = (0..views.len())
            .map(|r| plane_sweep(&stereo, r, &range, config))
            .collect();
        let cameras: Vec<PinholeCamera> = views.iter().map(|v| v.camera).collect();
        let checked = cross_check(&cameras, &raw, config.lattice, config.cross_check);
        match planar {
            None => checked,
            Some(p) => {
                let filled: Vec<Vec<StereoDepth>> = (0..views.len())
                    .into_par_iter()
                    .map(|r| {
                        densify(
                            &cameras[r],
                            &lumas[r],
                            &checked[r],
                            config.lattice,
                            &range,
                            p,
                        )
                    })
                    .collect();
                cross_check(&cameras, &filled, config.lattice, config.cross_check)
            }
        }
    };
    for (v, d) in views.iter_mut().zip(depths) {
        v.depth_prior = d.into_iter().map(|m| (m.pixel, m.distance)).collect();
    }
}

/// Where a ray enters and leaves the reconstruction bounds.
fn ray_box(bounds: &[[f64; 3]; 2], ray: &Ray) -> Option<(f32, f32)> {
    ray_aabb(
        bounds[0].map(|v| v as f32),
        bounds[1].map(|v| v as f32),
        ray,
    )
}

/// Trains the field and extracts its surface; `cancel` stops training (see
/// [`crate::field::train`]).
pub fn reconstruct(
    inputs: &[InputView],
    options: &ReconstructOptions,
    cancel: Option<&AtomicBool>,
    progress: &mut dyn FnMut(TrainProgress),
) -> Result<Reconstruction, TrainError> {
    let views = prepare_views(inputs, options);
    let mut config = options.train.clone();
    if !options.geometric_priors {
        config.gamma_plane = 0.0;
        config.gamma_line = 0.0;
    }
    let trained = crate::field::train(&views, &config, cancel, progress)?;
    let mut mesh = surface(&trained.field, options.surface_alpha);
    if let Some(tolerance) = options.cull_unseen_m {
        let rendered: Vec<(PinholeCamera, Vec<f32>)> = views
            .iter()
            .map(|v| (v.camera, render_view(&trained, &v.camera).depth))
            .collect();
        let seen: Vec<(PinholeCamera, &[f32])> =
            rendered.iter().map(|(c, d)| (*c, d.as_slice())).collect();
        mesh = keep_seen_triangles(&mesh, &seen, tolerance);
    }
    let stereo_depths = views.into_iter().map(|v| v.depth_prior).collect();
    Ok(Reconstruction {
        trained,
        mesh,
        stereo_depths,
    })
}

/// The isosurface where one voxel's opacity reaches `alpha`.
pub fn surface(field: &VoxelField, alpha: f32) -> Mesh {
    let sigma = -(1.0 - alpha).ln() / field.voxel_size();
    // softplus(raw + shift) = σ  ⇔  raw = ln(e^σ − 1) − shift.
    let level = sigma.exp_m1().ln() - field.density_shift;
    marching_cubes(&field.grid, DENSITY, level)
}

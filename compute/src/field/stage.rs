//! One stage of coarse-to-fine training: batches of rays drawn from the
//! sampling distribution, rendered and back-propagated on every thread, pixel
//! patches rendered for the depth-smoothness term, the regularisers added,
//! and a sparse Adam step.

use std::sync::atomic::{AtomicBool, Ordering};

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::background::Background;
use super::camera::{PinholeCamera, camera_between};
use super::grad::{GradBuf, SparseAdam};
use super::grid::VoxelField;
use super::occupancy::Occupancy;
use super::priors::{GeometryPriors, add_line_loss, add_plane_loss};
use super::regularize::{ActivatedDensity, add_colour_total_variation, add_total_variation};
use super::render::{RayGradient, RayOutput, RayScratch, RenderSettings, backward_ray, render_ray};
use super::smooth::patch_smoothness;
use super::train::{StageConfig, TrainConfig, TrainError, TrainProgress, TrainView, settings_for};
use crate::freq::RaySampler;

/// A pixel patch whose rendered depth is smoothed: from a training view
/// (`view`) or from a virtual camera between two.
struct SmoothPatch {
    camera: PinholeCamera,
    view: Option<usize>,
    /// Top-left pixel.
    corner: (usize, usize),
    /// Stratified jitter of the patch's samples.
    offset: f32,
    weight: f32,
}

pub(super) struct Stage<'a> {
    pub views: &'a [TrainView],
    pub sampler: &'a RaySampler,
    pub offsets: &'a [usize],
    pub config: &'a TrainConfig,
    /// (global pixel, stereo distance) of every matched pixel.
    pub depth_rays: &'a [(usize, f32)],
    /// Set by another thread to stop training before its next iteration.
    pub cancel: Option<&'a AtomicBool>,
    /// Per voxel: whether it may change. `Some` freezes every other voxel and
    /// the background (the local update of seed equation 18).
    pub trainable: Option<&'a [bool]>,
}

impl Stage<'_> {
    #[allow(clippy::too_many_arguments)]
    pub fn run(
        &mut self,
        name: &'static str,
        stage: &StageConfig,
        field: &mut VoxelField,
        background: &mut Background,
        occupancy: Option<&Occupancy>,
        priors: Option<&GeometryPriors>,
        rng: &mut ChaCha8Rng,
        progress: &mut dyn FnMut(TrainProgress),
    ) -> Result<f32, TrainError> {
        let settings = settings_for(field, self.config);
        let threads = rayon::current_num_threads().max(1);
        let cells = background.width * background.height;
        let mut bufs: Vec<GradBuf> = (0..threads)
            .map(|_| GradBuf::new(field.grid.voxel_count(), cells))
            .collect();
        let mut adam = SparseAdam::new(
            field.grid.data.len(),
            background.data.len(),
            stage.lr_density,
            stage.lr_colour,
        );
        let mut mse = 0.0;
        let k = self.config.patch_size;
        let patches_fit = self
            .views
            .iter()
            .all(|v| v.camera.width.min(v.camera.height) >= k);
        let smoothing =
            self.config.patch_smoothness > 0.0 && self.config.patches_per_batch > 0 && patches_fit;
        let weight = self.config.patch_smoothness / self.config.patches_per_batch.max(1) as f32;
        // Virtual cameras lie between two training views that look the same way.
        let partners = partner_views(self.views);
        let with_partners: Vec<usize> = (0..self.views.len())
            .filter(|&v| !partners[v].is_empty())
            .collect();
        let virtual_smoothing = self.config.virtual_patch_smoothness > 0.0
            && self.config.virtual_patches_per_batch > 0
            && !with_partners.is_empty()
            && patches_fit;
        let virtual_weight = self.config.virtual_patch_smoothness
            / self.config.virtual_patches_per_batch.max(1) as f32;
        let mut density = (self.config.tv_density > 0.0).then(|| ActivatedDensity::new(field));
        for it in 0..stage.iterations {
            if self.cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
                return Err(TrainError::Cancelled);
            }
            // Draws happen on one thread so the batch is the same for any thread count.
            let mut batch: Vec<(usize, f32, Option<f32>)> = (0..stage.rays_per_batch)
                .map(|_| (self.sampler.sample(rng), rng.gen_range(0.0..1.0), None))
                .collect();
            if !self.depth_rays.is_empty() {
                for _ in 0..self.config.depth_rays_per_batch {
                    let (pixel, t) = self.depth_rays[rng.gen_range(0..self.depth_rays.len())];
                    batch.push((pixel, rng.gen_range(0.0..1.0), Some(t)));
                }
            }
            let chunk = batch.len().div_ceil(threads);
            let scale = 1.0 / batch.len() as f32;
            let (field_ref, bg_ref) = (&*field, &*background);
            let errors: Vec<f32> = bufs
                .par_iter_mut()
                .zip(batch.par_chunks(chunk))
                .map(|(buf, rays)| {
                    let mut scratch = RayScratch::default();
                    let mut err = 0.0;
                    for &(pixel, offset, depth) in rays {
                        let (v, p) = self.locate(pixel);
                        let view = &self.views[v];
                        let ray = view
                            .camera
                            .ray(p % view.camera.width, p / view.camera.width);
                        let out = render_ray(
                            field_ref,
                            bg_ref,
                            occupancy,
                            &ray,
                            &settings,
                            offset,
                            &mut scratch,
                        );
                        let (g, e) = self.ray_gradient(&out, view, p, scale, depth);
                        err += e;
                        backward_ray(field_ref, &settings, &scratch, &g, buf);
                    }
                    err
                })
                .collect();
            // The training views' patches, then the virtual cameras'.
            let mut patches: Vec<SmoothPatch> = Vec::new();
            let corner = |c: &PinholeCamera, rng: &mut ChaCha8Rng| {
                (
                    rng.gen_range(0..=c.width - k),
                    rng.gen_range(0..=c.height - k),
                )
            };
            if smoothing {
                for _ in 0..self.config.patches_per_batch {
                    let v = rng.gen_range(0..self.views.len());
                    let c = self.views[v].camera;
                    let xy = corner(&c, rng);
                    patches.push(SmoothPatch {
                        camera: c,
                        view: Some(v),
                        corner: xy,
                        offset: rng.gen_range(0.0..1.0),
                        weight,
                    });
                }
            }
            if virtual_smoothing {
                for _ in 0..self.config.virtual_patches_per_batch {
                    let a = with_partners[rng.gen_range(0..with_partners.len())];
                    let b = partners[a][rng.gen_range(0..partners[a].len())];
                    let u = rng.gen_range(0.0..1.0);
                    let c = camera_between(&self.views[a].camera, &self.views[b].camera, u);
                    let xy = corner(&c, rng);
                    patches.push(SmoothPatch {
                        camera: c,
                        view: None,
                        corner: xy,
                        offset: rng.gen_range(0.0..1.0),
                        weight: virtual_weight,
                    });
                }
            }
            if !patches.is_empty() {
                let chunk = patches.len().div_ceil(threads);
                bufs.par_iter_mut()
                    .zip(patches.par_chunks(chunk))
                    .for_each(|(buf, ps)| {
                        let mut scratches: Vec<RayScratch> =
                            (0..k * k).map(|_| RayScratch::default()).collect();
                        for patch in ps {
                            self.patch_step(
                                (field_ref, bg_ref, occupancy, &settings),
                                patch,
                                scale,
                                &mut scratches,
                                buf,
                            );
                        }
                    });
            }
            // Deterministic merge order: buffer 0 absorbs the others in turn.
            let (first, rest) = bufs.split_first_mut().expect("at least one buffer");
            for b in rest {
                first.absorb(b);
            }
            if let Some(density) = &density {
                add_total_variation(field, density, first, self.config.tv_density);
            }
            add_colour_total_variation(field, first, self.config.tv_colour);
            if let Some(priors) = priors {
                add_plane_loss(field, &priors.plane, self.config.gamma_plane, first);
                add_line_loss(
                    field,
                    background,
                    &priors.line,
                    &settings,
                    self.config.gamma_line,
                    first,
                );
            }
            if let Some(keep) = self.trainable {
                first.retain_voxels(keep);
            }
            if self.trainable.is_some() || self.config.background_fixed {
                first.background.fill(0.0);
            }
            adam.step(field, &mut background.data, first);
            if let Some(density) = &mut density {
                density.refresh(field, first.touched());
            }
            first.clear();
            mse = errors.iter().sum::<f32>() / (3 * batch.len()) as f32;
            if it % 25 == 0 || it + 1 == stage.iterations {
                progress(TrainProgress {
                    stage: name,
                    iteration: it + 1,
                    iterations: stage.iterations,
                    mse,
                });
            }
        }
        Ok(mse)
    }

    /// The loss gradient of one rendered training ray and its squared RGB error:
    /// photometric, auxiliary, the per-sample regularisers, and the stereo
    /// depth and free space in front of it when the ray has one.
    fn ray_gradient(
        &self,
        out: &RayOutput,
        view: &TrainView,
        p: usize,
        scale: f32,
        depth: Option<f32>,
    ) -> (RayGradient, f32) {
        let c = self.config;
        let mut g = RayGradient {
            sparsity: c.gamma_sparse * scale,
            near_penalty: c.near_penalty * scale,
            near_penalty_reach: c.near_penalty_reach,
            distortion: c.gamma_distortion * scale,
            ..RayGradient::default()
        };
        let mut err = 0.0;
        for ((gc, o), t) in g.rgb.iter_mut().zip(out.rgb).zip(view.rgb[p]) {
            let d = o - t;
            err += d * d;
            *gc = 2.0 * d * scale;
        }
        g.aux = 2.0 * c.aux_weight * (out.aux - view.aux[p]) * scale;
        if let Some(t) = depth {
            g.depth = 2.0 * c.depth_weight * (out.depth - t) * scale;
            g.front = c.free_space_weight * scale;
            g.front_cutoff = t - c.front_margin;
            g.surface = c.surface_weight * scale;
            g.surface_t = t;
            g.surface_sigma = c.surface_sigma;
        }
        // The gradient of carve · opacity².
        g.opacity = 2.0 * carve_weight(c, view.rgb[p]) * out.opacity * scale;
        (g, err)
    }

    /// Renders one patch (one of `scratches` per pixel) and adds its depth
    /// smoothness to `buf`. A training view's patch also adds its rays'
    /// photometric gradients and finds its edges in the image; a virtual
    /// camera's finds them in the rendered luminance.
    fn patch_step(
        &self,
        (field, background, occupancy, settings): (
            &VoxelField,
            &Background,
            Option<&Occupancy>,
            &RenderSettings,
        ),
        patch: &SmoothPatch,
        scale: f32,
        scratches: &mut [RayScratch],
        buf: &mut GradBuf,
    ) {
        let (cam, (x0, y0), offset) = (&patch.camera, patch.corner, patch.offset);
        let view = patch.view.map(|v| &self.views[v]);
        let k = self.config.patch_size;
        let mut rays = Vec::with_capacity(k * k);
        let (mut inv, mut luma) = (Vec::with_capacity(k * k), Vec::with_capacity(k * k));
        for (n, scratch) in scratches.iter_mut().enumerate() {
            let (x, y) = (x0 + n % k, y0 + n / k);
            let p = y * cam.width + x;
            let ray = cam.ray(x, y);
            let out = render_ray(
                field, background, occupancy, &ray, settings, offset, scratch,
            );
            let cos = cam.depth_cosine(&ray) as f32;
            inv.push(1.0 / (out.depth * cos).max(1e-3));
            let g = match view {
                Some(view) => {
                    luma.push(view.aux[p]);
                    self.ray_gradient(&out, view, p, scale, None).0
                }
                None => {
                    luma.push(out.aux);
                    RayGradient::default()
                }
            };
            rays.push((g, cos));
        }
        let (_, d_inv) =
            patch_smoothness(&inv, &luma, k, patch.weight, self.config.patch_edge_sigma);
        for (n, scratch) in scratches.iter().enumerate() {
            let (mut g, cos) = rays[n];
            // s = 1/(t·cos), so ∂s/∂t = −cos·s².
            g.depth += d_inv[n] * -cos * inv[n] * inv[n];
            backward_ray(field, settings, scratch, &g, buf);
        }
    }

    /// (view, pixel within the view) of a global pixel index.
    fn locate(&self, pixel: usize) -> (usize, usize) {
        let v = self.offsets.partition_point(|&o| o <= pixel) - 1;
        (v, pixel - self.offsets[v])
    }
}

/// The weight of opacity² on a ray whose pixel is `rgb`: the carving weight
/// where the background is fixed and the pixel is its colour, else 0.
pub(super) fn carve_weight(config: &TrainConfig, rgb: [f32; 3]) -> f32 {
    let shows_background = config.background_fixed
        && config.background_init.is_some_and(|bg| {
            rgb.iter()
                .zip(bg)
                .all(|(v, b)| (v - b).abs() <= config.background_match)
        });
    if shows_background {
        config.background_carve
    } else {
        0.0
    }
}

/// For each view, the other views that look the same way (forward axes
/// within 60°): virtual cameras go between those, along a route, while
/// between views from opposite sides of an object they would stand in it
/// and face nowhere.
pub(super) fn partner_views(views: &[TrainView]) -> Vec<Vec<usize>> {
    let forward: Vec<[f64; 3]> = views.iter().map(|v| v.camera.forward()).collect();
    let cos = |a: [f64; 3], b: [f64; 3]| (0..3).map(|k| a[k] * b[k]).sum::<f64>();
    (0..views.len())
        .map(|a| {
            (0..views.len())
                .filter(|&b| b != a && cos(forward[a], forward[b]) >= 0.5)
                .collect()
        })
        .collect()
}

//! One stage of coarse-to-fine training: batches of rays drawn from the
//! sampling distribution, rendered and back-propagated on every thread, pixel
//! patches rendered for the depth-smoothness term, the regularisers added,
//! and a sparse Adam step.

use std::sync::atomic::{AtomicBool, Ordering};

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::background::Background;
use super::grad::{GradBuf, SparseAdam};
use super::grid::VoxelField;
use super::occupancy::Occupancy;
use super::priors::{GeometryPriors, add_line_loss, add_plane_loss};
use super::regularize::add_total_variation;
use super::render::{RayGradient, RayOutput, RayScratch, RenderSettings, backward_ray, render_ray};
use super::smooth::patch_smoothness;
use super::train::{StageConfig, TrainConfig, TrainError, TrainProgress, TrainView, settings_for};
use crate::freq::RaySampler;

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
        let smoothing = self.config.patch_smoothness > 0.0
            && self.config.patches_per_batch > 0
            && self
                .views
                .iter()
                .all(|v| v.camera.width.min(v.camera.height) >= self.config.patch_size);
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
            if smoothing {
                let patches: Vec<(usize, usize, usize, f32)> = (0..self.config.patches_per_batch)
                    .map(|_| {
                        let v = rng.gen_range(0..self.views.len());
                        let c = &self.views[v].camera;
                        let k = self.config.patch_size;
                        (
                            v,
                            rng.gen_range(0..=c.width - k),
                            rng.gen_range(0..=c.height - k),
                            rng.gen_range(0.0..1.0),
                        )
                    })
                    .collect();
                let chunk = patches.len().div_ceil(threads);
                bufs.par_iter_mut()
                    .zip(patches.par_chunks(chunk))
                    .for_each(|(buf, ps)| {
                        let k = self.config.patch_size;
                        let mut scratches: Vec<RayScratch> =
                            (0..k * k).map(|_| RayScratch::default()).collect();
                        for &(v, x0, y0, offset) in ps {
                            self.patch_step(
                                field_ref,
                                bg_ref,
                                occupancy,
                                &settings,
                                (v, x0, y0),
                                offset,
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
            add_total_variation(field, first, self.config.tv_density);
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
        }
        // The gradient of carve · opacity².
        g.opacity = 2.0 * carve_weight(c, view.rgb[p]) * out.opacity * scale;
        (g, err)
    }

    /// Renders one `patch_size²` pixel patch of view `v` from `(x0, y0)`
    /// (one of `scratches` per pixel), and adds its rays' photometric
    /// gradients and the patch's depth smoothness to `buf`.
    #[allow(clippy::too_many_arguments)]
    fn patch_step(
        &self,
        field: &VoxelField,
        background: &Background,
        occupancy: Option<&Occupancy>,
        settings: &RenderSettings,
        (v, x0, y0): (usize, usize, usize),
        offset: f32,
        scale: f32,
        scratches: &mut [RayScratch],
        buf: &mut GradBuf,
    ) {
        let k = self.config.patch_size;
        let view = &self.views[v];
        let cam = &view.camera;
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
            luma.push(view.aux[p]);
            rays.push((self.ray_gradient(&out, view, p, scale, None).0, cos));
        }
        let weight = self.config.patch_smoothness / self.config.patches_per_batch as f32;
        let (_, d_inv) = patch_smoothness(&inv, &luma, k, weight, self.config.patch_edge_sigma);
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

//! One stage of coarse-to-fine training: batches of rays drawn from the
//! sampling distribution, rendered and back-propagated on every thread, the
//! regularisers added, and a sparse Adam step.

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
use super::render::{RayGradient, RayScratch, backward_ray, render_ray};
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
        fine: Option<(&Occupancy, &GeometryPriors)>,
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
        let sparsity = self.config.gamma_sparse;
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
            let occupancy = fine.map(|f| f.0);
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
                        let target = view.rgb[p];
                        let mut g = RayGradient {
                            sparsity: sparsity * scale,
                            near_penalty: self.config.near_penalty * scale,
                            near_penalty_reach: self.config.near_penalty_reach,
                            distortion: self.config.gamma_distortion * scale,
                            ..RayGradient::default()
                        };
                        for ((gc, o), t) in g.rgb.iter_mut().zip(out.rgb).zip(target) {
                            let d = o - t;
                            err += d * d;
                            *gc = 2.0 * d * scale;
                        }
                        let da = out.aux - view.aux[p];
                        g.aux = 2.0 * self.config.aux_weight * da * scale;
                        if let Some(t) = depth {
                            g.depth = 2.0 * self.config.depth_weight * (out.depth - t) * scale;
                            g.front = self.config.free_space_weight * scale;
                            g.front_cutoff = t - self.config.front_margin;
                        }
                        backward_ray(field_ref, &settings, &scratch, &g, buf);
                    }
                    err
                })
                .collect();
            // Deterministic merge order: buffer 0 absorbs the others in turn.
            let (first, rest) = bufs.split_first_mut().expect("at least one buffer");
            for b in rest {
                first.absorb(b);
            }
            add_total_variation(field, first, self.config.tv_density);
            if let Some((_, priors)) = fine {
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

    /// (view, pixel within the view) of a global pixel index.
    fn locate(&self, pixel: usize) -> (usize, usize) {
        let v = self.offsets.partition_point(|&o| o <= pixel) - 1;
        (v, pixel - self.offsets[v])
    }
}

//! Re-fitting one region of a trained field to new images (seed equation 18):
//! only the given rays are drawn, every voxel outside the trainable region and
//! the background stay frozen, and total variation (λ_smooth‖∇M‖²) keeps what
//! changes smooth.

use std::sync::atomic::AtomicBool;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::occupancy::Occupancy;
use super::priors::GeometryPriors;
use super::train::{
    RayPool, StageConfig, TrainConfig, TrainError, TrainProgress, TrainView, TrainedField,
    check_inputs,
};

/// The local fit's schedule and weights.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefineConfig {
    /// Voxel size is the parent's; only iterations, batch and rates are read.
    pub stage: StageConfig,
    /// λ_smooth of equation 18: total variation of the density that changes.
    pub lambda_smooth: f32,
    /// Rays with a depth from the new epoch's own matching, added to every batch.
    pub depth_rays_per_batch: usize,
    pub depth_weight: f32,
    pub seed: u64,
}

impl Default for RefineConfig {
    fn default() -> Self {
        Self {
            stage: StageConfig {
                voxel_size: 0.1,
                iterations: 150,
                rays_per_batch: 2048,
                lr_density: 0.05,
                lr_colour: 0.05,
            },
            lambda_smooth: 1e-6,
            depth_rays_per_batch: 512,
            depth_weight: 0.05,
            seed: 0,
        }
    }
}

/// `parent` re-fitted on `views` (whose sampling weights say which rays are in
/// the window) with only the voxels flagged in `trainable` free to change.
pub fn refine_region(
    parent: &TrainedField,
    views: &[TrainView],
    trainable: &[bool],
    config: &RefineConfig,
    cancel: Option<&AtomicBool>,
    progress: &mut dyn FnMut(TrainProgress),
) -> Result<TrainedField, TrainError> {
    let field = &parent.field;
    let g = &field.grid;
    let train = local_train_config(parent, config);
    let stage = train.fine;
    check_inputs(views, &train)?;
    if trainable.len() != g.voxel_count() {
        return Err(TrainError::BadView(
            0,
            format!(
                "{} trainable flags for a field of {} voxels",
                trainable.len(),
                g.voxel_count()
            ),
        ));
    }
    let mut occupancy = Occupancy::from_field(field, 4, field.voxel_size(), 1e-4);
    occupancy.include_voxels(g.dims, trainable);
    let pool = RayPool::new(views);
    let mut stage_run = pool.stage(views, &train, cancel, Some(trainable));
    let mut out = parent.clone();
    let priors = GeometryPriors::default();
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let mse = stage_run.run(
        "local",
        &stage,
        &mut out.field,
        &mut out.background,
        Some(&occupancy),
        Some(&priors),
        &mut rng,
        progress,
    )?;
    if out.field.grid.data.iter().any(|v| !v.is_finite()) {
        return Err(TrainError::NonFinite);
    }
    out.final_mse = mse;
    out.plane_points = 0;
    out.line_points = 0;
    out.occupied_fraction = occupancy.fraction();
    Ok(out)
}

/// The training config of a local fit: the parent's grid and near plane,
/// one stage at its voxel size, no geometry priors, and no smoothness
/// patches, which are drawn over whole images (and the virtual views between
/// them), mostly outside the window.
fn local_train_config(parent: &TrainedField, config: &RefineConfig) -> TrainConfig {
    let g = &parent.field.grid;
    let bounds = [
        g.origin,
        [0, 1, 2].map(|k| g.origin[k] + g.dims[k] as f64 * g.voxel_size),
    ];
    let stage = StageConfig {
        voxel_size: g.voxel_size,
        ..config.stage
    };
    TrainConfig {
        bounds,
        fine: stage,
        coarse: stage,
        gamma_plane: 0.0,
        gamma_line: 0.0,
        tv_density: config.lambda_smooth,
        patch_smoothness: 0.0,
        virtual_patch_smoothness: 0.0,
        depth_rays_per_batch: config.depth_rays_per_batch,
        depth_weight: config.depth_weight,
        near: parent.settings.near,
        seed: config.seed,
        ..TrainConfig::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::{Background, RenderSettings, VoxelField};

    #[test]
    fn a_local_fit_keeps_the_parent_grid_and_draws_no_smoothness_patches() {
        let field = VoxelField::empty([4, 5, 6], [1.0, 2.0, 3.0], 0.5, 1e-4);
        let parent = TrainedField {
            field,
            background: Background::new(8, 4),
            settings: RenderSettings {
                step: 0.25,
                near: 0.7,
                min_transmittance: 1e-3,
            },
            final_mse: 0.0,
            plane_points: 0,
            line_points: 0,
            occupied_fraction: 1.0,
        };
        let train = local_train_config(&parent, &RefineConfig::default());
        assert_eq!(train.bounds, [[1.0, 2.0, 3.0], [3.0, 4.5, 6.0]]);
        assert_eq!((train.fine.voxel_size, train.coarse), (0.5, train.fine));
        assert_eq!(train.near, 0.7);
        // Both kinds of patch would mostly fall outside the window.
        assert_eq!(train.patch_smoothness, 0.0);
        assert_eq!(train.virtual_patch_smoothness, 0.0);
        assert_eq!((train.gamma_plane, train.gamma_line), (0.0, 0.0));
    }
}

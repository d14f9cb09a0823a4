//! The voxel radiance field: trilinear density and colour, volume rendering
//! (seed equation 5) with its analytic gradients, and training (equation 8,
//! plus Mip-NeRF 360's distortion loss, which gathers each ray's weight into
//! one surface where sparse views of weak texture otherwise leave fog, and a
//! patch smoothness of rendered depth that carries edges' depths across
//! uniform faces). Only space that two training views see holds matter.

mod background;
mod camera;
mod grad;
mod grid;
mod occupancy;
mod priors;
mod refine;
mod regularize;
mod render;
mod smooth;
mod stage;
mod train;

pub use background::{BG_CHANNELS, Background};
#[cfg(test)]
pub(crate) use camera::facing_y;
pub use camera::{PinholeCamera, Ray};
pub use grad::{ADAM_BETA1, ADAM_BETA2, ADAM_EPSILON, GradBuf, SparseAdam};
pub use grid::{AUX, CHANNELS, Corners, DENSITY, VoxelField, ray_aabb, sigmoid, softplus};
pub use occupancy::Occupancy;
pub use priors::{GeometryPriors, LinePrior, PlanePrior};
pub use refine::{RefineConfig, refine_region};
pub use render::{
    RayGradient, RayOutput, RayScratch, RenderSettings, backward_ray, march_ray, point, render_ray,
    visible_matter,
};
pub use train::{
    StageConfig, TrainConfig, TrainError, TrainProgress, TrainView, TrainedField, settings_for,
    train,
};

#[cfg(test)]
mod tests;

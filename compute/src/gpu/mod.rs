//! The field's rendering and training step on a GPU: WGSL compute shaders on
//! `wgpu` that march rays as `field::render_ray` does, back-propagate as
//! `field::backward_ray` does and step as `field::SparseAdam` does, so the two
//! paths agree to rounding (checked on Mesa's lavapipe in `tests/gpu.rs`).
//!
//! ```no_run
//! use twinvault_compute::field::{Background, RenderSettings, VoxelField};
//! use twinvault_compute::gpu::{AdamConfig, Gpu, GpuTrainer, RayLoss, TrainRay};
//!
//! # fn main() -> twinvault_compute::Result<()> {
//! let field = VoxelField::empty([32, 32, 32], [-1.0; 3], 2.0 / 32.0, 1e-4);
//! let background = Background::new(32, 16);
//! let settings = RenderSettings { step: 1.0 / 32.0, near: 0.2, min_transmittance: 1e-3 };
//! let gpu = Gpu::new()?;
//! let mut trainer = GpuTrainer::new(
//!     &gpu, &field, &background, None, &settings,
//!     RayLoss::photometric(1.0), AdamConfig::new(0.4, 0.08),
//! )?;
//! # let rays: Vec<TrainRay> = Vec::new();
//! let loss = trainer.step(&rays)?;
//! let (trained, background) = trainer.download()?;
//! # Ok(()) }
//! ```

mod device;
mod layout;
mod render;
mod train;

pub use device::Gpu;
pub use render::GpuField;
pub use train::{AdamConfig, BatchLoss, GpuTrainer, Gradients, RayLoss, TrainRay};

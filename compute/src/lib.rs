//! Pure algorithms of the twin pipeline and the jobs that bind them to the store.
//!
//! Algorithms take and return in-memory types and never touch the store:
//! `freq` (frequency-domain enhancement and saliency, seed equations 1–4),
//! `stereo` (plane-sweep depths between posed views, filled across uniform
//! faces), `field` (the voxel radiance field, equations 5–8), `mesh` (marching
//! cubes, and the cull of what no view sees), `metrics`
//! (Chamfer, F1, PSNR) and `reconstruct`, which chains them; `change`
//! (equations 15–17 and a dense CRF) compares a new epoch with the twin;
//! `localize` (equations 9–14) poses a new image against the twin and gives its
//! pixels' scene coordinates; `update` re-fits only the field bricks a change
//! touches (equation 18); `fusion` stitches the re-fitted surface into its
//! parent by screened Poisson, rewriting only the touched mesh tiles. `jobs`
//! load records, call them and commit a version. With the `gpu` feature,
//! `gpu` renders and trains the field with WGSL compute shaders on `wgpu`.
//!
//! ```
//! use twinvault_compute::freq::{EnhanceConfig, ImageF32, enhance};
//! use twinvault_compute::metrics::chamfer;
//!
//! let flat = ImageF32::filled(16, 12, 3, 0.4);
//! assert_eq!(enhance(&flat, &EnhanceConfig::default()), flat);
//! assert_eq!(chamfer(&[[0.0, 0.0, 0.0]], &[[0.0, 0.0, 0.1]]), 0.1);
//! assert_eq!(twinvault_compute::CODE_VERSION, env!("CARGO_PKG_VERSION"));
//! ```

pub mod change;
mod error;
pub mod field;
pub mod freq;
pub mod fusion;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod inputs;
pub mod jobs;
pub mod localize;
pub mod mesh;
pub mod metrics;
pub mod reconstruct;
pub mod stereo;
pub mod update;
mod vec3;

/// Recorded in every job's `code_version`, so a version says what produced it.
pub const CODE_VERSION: &str = env!("CARGO_PKG_VERSION");

pub use error::{ComputeError, Result};

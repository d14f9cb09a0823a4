//! Frequency-domain image enhancement (seed equations 1–3), its histogram-equalisation
//! ablation, and the ray-sampling saliency of equation 4 with its sampler.
//!
//! ```
//! use rand::SeedableRng;
//! use twinvault_compute::freq::{
//!     EnhanceConfig, ImageF32, RaySampler, SaliencyConfig, enhance, saliency,
//! };
//!
//! let img = ImageF32::from_fn_grey(32, 24, |x, y| 0.5 + 0.05 * ((x * y) % 3) as f32);
//! let enhanced = enhance(&img, &EnhanceConfig::default());
//! assert!((enhanced.channel_mean(0) - img.channel_mean(0)).abs() < 1e-4);
//! let sampler = RaySampler::new(&saliency(&enhanced, &SaliencyConfig::default()));
//! let pixel = sampler.sample(&mut rand_chacha::ChaCha8Rng::seed_from_u64(0));
//! assert!(pixel < 32 * 24 && sampler.probability(pixel) > 0.0);
//! ```

mod enhance;
mod equalize;
pub(crate) mod fft2;
mod image;
mod saliency;
mod sampling;
#[cfg(test)]
mod test_images;

pub use enhance::{
    EnhanceConfig, clamp_keeping_mean, enhance, subband_energy, subband_gains, subband_map,
};
pub use equalize::histogram_equalize;
pub use image::{ImageF32, LUMA_WEIGHTS};
pub use saliency::{SaliencyConfig, laplacian_magnitude, local_spectral_variance, saliency};
pub use sampling::RaySampler;

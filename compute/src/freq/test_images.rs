//! Synthetic images for the frequency-module tests.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::image::ImageF32;

/// Uniform noise in `[lo, hi]` on every channel.
pub(crate) fn noise(
    width: usize,
    height: usize,
    channels: usize,
    lo: f32,
    hi: f32,
    seed: u64,
) -> ImageF32 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let data = (0..width * height * channels)
        .map(|_| rng.gen_range(lo..=hi))
        .collect();
    ImageF32 {
        width,
        height,
        channels,
        data,
    }
}

/// A weakly textured concrete-like patch: a smooth illumination ramp, a faint
/// fine-grained pattern and a little noise, all within a narrow grey range.
pub(crate) fn low_contrast_texture(width: usize, height: usize, seed: u64) -> ImageF32 {
    let grain = noise(width, height, 1, -0.01, 0.01, seed);
    ImageF32::from_fn_grey(width, height, |x, y| {
        let ramp = 0.1 * x as f32 / width as f32;
        let fine = 0.01 * ((x as f32 * 1.9).sin() * (y as f32 * 2.3).cos());
        0.45 + ramp + fine + grain.data[y * width + x]
    })
}

/// An RGB image with a bright square on a dark background.
pub(crate) fn square_rgb(width: usize, height: usize) -> ImageF32 {
    let mut img = ImageF32::filled(width, height, 3, 0.2);
    for y in height / 4..3 * height / 4 {
        for x in width / 4..3 * width / 4 {
            let i = img.index(x, y, 0);
            img.data[i..i + 3].copy_from_slice(&[0.9, 0.7, 0.5]);
        }
    }
    img
}

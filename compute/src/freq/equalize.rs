//! Global histogram equalisation of luminance: the ablation's stand-in for the
//! frequency-domain enhancement (`--no-freq`).

use super::image::ImageF32;

/// Luminance histogram bins.
const BINS: usize = 256;

/// Equalises the luminance histogram of `img` and keeps its chroma: every channel
/// of a pixel moves by the same luminance change (so `Cb`/`Cr` stay), then is
/// clamped to `[0, 1]`. A constant image comes back unchanged.
pub fn histogram_equalize(img: &ImageF32) -> ImageF32 {
    let luma = img.luminance();
    let bin = |y: f32| ((y.clamp(0.0, 1.0) * BINS as f32) as usize).min(BINS - 1);
    let mut cdf = [0usize; BINS];
    for &y in &luma {
        cdf[bin(y)] += 1;
    }
    for i in 1..BINS {
        cdf[i] += cdf[i - 1];
    }
    let n = luma.len();
    let cdf_min = cdf.iter().copied().find(|&c| c > 0).unwrap_or(0);
    if n == cdf_min {
        return img.clone();
    }
    // Classic mapping: the darkest occupied bin goes to 0, the brightest to 1.
    let mapped = |y: f32| (cdf[bin(y)] - cdf_min) as f32 / (n - cdf_min) as f32;
    let mut out = img.clone();
    for (px, &y) in out.data.chunks_exact_mut(img.channels.max(1)).zip(&luma) {
        let shift = mapped(y) - y;
        px.iter_mut()
            .for_each(|v| *v = (*v + shift).clamp(0.0, 1.0));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::freq::test_images::{low_contrast_texture, noise};

    #[test]
    fn low_contrast_luminance_is_spread_over_the_full_range_and_flat() {
        let img = low_contrast_texture(64, 48, 5);
        let out = histogram_equalize(&img).luminance();
        let (min, max) = out
            .iter()
            .fold((1f32, 0f32), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        assert!(min < 0.01 && max > 0.99, "range {min}..{max}");
        let below_half = out.iter().filter(|&&v| v < 0.5).count() as f32 / out.len() as f32;
        assert!(
            (below_half - 0.5).abs() < 0.05,
            "share below 0.5: {below_half}"
        );
    }

    #[test]
    fn brightness_order_is_kept() {
        let img = low_contrast_texture(32, 32, 9);
        let (before, after) = (img.luminance(), histogram_equalize(&img).luminance());
        for i in 0..before.len() {
            for j in 0..before.len() {
                if before[i] < before[j] {
                    assert!(after[i] <= after[j], "pixels {i} and {j} swapped order");
                }
            }
        }
    }

    #[test]
    fn chroma_is_kept_where_nothing_clips() {
        let img = noise(30, 20, 3, 0.3, 0.5, 2);
        let out = histogram_equalize(&img);
        let mut checked = 0;
        for (a, b) in img.data.chunks_exact(3).zip(out.data.chunks_exact(3)) {
            if b.iter().all(|&v| v > 0.0 && v < 1.0) {
                assert!(((a[0] - a[1]) - (b[0] - b[1])).abs() < 1e-5);
                assert!(((a[2] - a[1]) - (b[2] - b[1])).abs() < 1e-5);
                checked += 1;
            }
        }
        assert!(checked > 300, "only {checked} unclipped pixels");
    }

    #[test]
    fn constant_image_comes_back_unchanged() {
        let img = ImageF32::filled(8, 8, 3, 0.6);
        assert_eq!(histogram_equalize(&img), img);
    }
}

//! Pixel saliency for frequency-guided ray sampling (seed equation 4): Laplacian
//! edge response plus local-window spectral variance.

use rayon::prelude::*;
use rustfft::num_complex::Complex32;

use super::fft2::Fft2;
use super::image::ImageF32;

/// Parameters of [`saliency`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SaliencyConfig {
    /// `η`: weight of the spectral-variance term against the Laplacian term, both
    /// first scaled to mean 1 over the image.
    pub eta: f32,
    /// Side of the square window whose spectrum's variance is taken, pixels (≥ 2).
    pub window: usize,
    /// Share in `[0, 1]` of a uniform distribution mixed in, so no pixel is never drawn.
    pub floor: f32,
}

impl Default for SaliencyConfig {
    fn default() -> Self {
        Self {
            eta: 1.0,
            window: 8,
            floor: 0.1,
        }
    }
}

/// Per-pixel saliency weights `Q` of `img` (equation 4), mean 1 over the image,
/// each at least `floor`: pixel `i` is drawn with probability `weight[i] / n`.
///
/// `Q = |∇²I| / mean|∇²I| + η · V / mean V`, where `V` is [`local_spectral_variance`]
/// of the luminance; then `(1 − floor) · Q / mean Q + floor`. A featureless image
/// gives uniform weights.
pub fn saliency(img: &ImageF32, config: &SaliencyConfig) -> Vec<f32> {
    let n = img.pixel_count();
    if n == 0 {
        return Vec::new();
    }
    let luma = img.luminance();
    let edges = scaled_to_unit_mean(laplacian_magnitude(&luma, img.width, img.height));
    let spectral = scaled_to_unit_mean(local_spectral_variance(
        &luma,
        img.width,
        img.height,
        config.window,
    ));
    let combined: Vec<f32> = edges
        .iter()
        .zip(&spectral)
        .map(|(&e, &s)| e + config.eta * s)
        .collect();
    let floor = config.floor.clamp(0.0, 1.0);
    let combined = scaled_to_unit_mean(combined);
    if combined.iter().all(|&q| q == 0.0) {
        return vec![1.0; n];
    }
    combined
        .iter()
        .map(|&q| (1.0 - floor) * q + floor)
        .collect()
}

/// `|∇²I|` with the 4-neighbour discrete Laplacian, borders replicated.
pub fn laplacian_magnitude(luma: &[f32], width: usize, height: usize) -> Vec<f32> {
    assert_eq!(luma.len(), width * height, "luminance length");
    let at = |x: usize, y: usize| luma[y * width + x];
    let mut out = Vec::with_capacity(luma.len());
    for y in 0..height {
        let (up, down) = (y.saturating_sub(1), (y + 1).min(height - 1));
        for x in 0..width {
            let (left, right) = (x.saturating_sub(1), (x + 1).min(width - 1));
            let lap = at(left, y) + at(right, y) + at(x, up) + at(x, down) - 4.0 * at(x, y);
            out.push(lap.abs());
        }
    }
    out
}

/// Variance of the AC magnitude spectrum `|F_window|` of the `window` × `window`
/// patch around each pixel (borders replicated).
///
/// For speed the spectra are taken only on a grid of patch centres every
/// `window / 2` pixels (patches overlap by half) and bilinearly interpolated to
/// every pixel in between: about `4 / window²` of the per-pixel cost.
pub fn local_spectral_variance(
    luma: &[f32],
    width: usize,
    height: usize,
    window: usize,
) -> Vec<f32> {
    assert_eq!(luma.len(), width * height, "luminance length");
    assert!(window >= 2, "spectral window of {window} pixels");
    if luma.is_empty() {
        return Vec::new();
    }
    let stride = (window / 2).max(1);
    // Enough centres that the last lies at or beyond the last pixel.
    let (gw, gh) = ((width - 1) / stride + 2, (height - 1) / stride + 2);
    let fft = Fft2::new(window, window);
    let grid: Vec<f32> = (0..gh)
        .into_par_iter()
        .flat_map_iter(|gy| {
            let mut patch = vec![Complex32::default(); window * window];
            let mut scratch = Vec::new();
            let fft = &fft;
            (0..gw)
                .map(move |gx| {
                    let (cx, cy) = (gx * stride, gy * stride);
                    patch_variance(
                        luma,
                        width,
                        height,
                        cx,
                        cy,
                        window,
                        fft,
                        &mut patch,
                        &mut scratch,
                    )
                })
                .collect::<Vec<_>>()
        })
        .collect();
    let mut out = Vec::with_capacity(luma.len());
    for y in 0..height {
        let (gy, ty) = (y / stride, (y % stride) as f32 / stride as f32);
        for x in 0..width {
            let (gx, tx) = (x / stride, (x % stride) as f32 / stride as f32);
            let g = |i: usize, j: usize| grid[j * gw + i];
            let top = g(gx, gy) * (1.0 - tx) + g(gx + 1, gy) * tx;
            let bottom = g(gx, gy + 1) * (1.0 - tx) + g(gx + 1, gy + 1) * tx;
            out.push(top * (1.0 - ty) + bottom * ty);
        }
    }
    out
}

/// Variance of the AC spectrum magnitudes of the patch centred at `(cx, cy)`.
#[allow(clippy::too_many_arguments)] // A hot inner helper; bundling would only add noise.
fn patch_variance(
    luma: &[f32],
    width: usize,
    height: usize,
    cx: usize,
    cy: usize,
    window: usize,
    fft: &Fft2,
    patch: &mut [Complex32],
    scratch: &mut Vec<Complex32>,
) -> f32 {
    let half = window / 2;
    for j in 0..window {
        let y = (cy + j).saturating_sub(half).min(height - 1);
        for i in 0..window {
            let x = (cx + i).saturating_sub(half).min(width - 1);
            patch[j * window + i] = Complex32::new(luma[y * width + x], 0.0);
        }
    }
    fft.forward(patch, scratch);
    let ac = &patch[1..];
    let mean = ac.iter().map(|z| z.norm()).sum::<f32>() / ac.len() as f32;
    ac.iter().map(|z| (z.norm() - mean).powi(2)).sum::<f32>() / ac.len() as f32
}

/// `values / mean(values)`, or all zeros when the mean is zero.
fn scaled_to_unit_mean(mut values: Vec<f32>) -> Vec<f32> {
    let mean = values.iter().map(|&v| f64::from(v)).sum::<f64>() / values.len().max(1) as f64;
    let scale = if mean > 0.0 { (1.0 / mean) as f32 } else { 0.0 };
    values.iter_mut().for_each(|v| *v *= scale);
    values
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::freq::test_images::{noise, square_rgb};

    #[test]
    fn featureless_image_gives_uniform_weights() {
        let weights = saliency(
            &ImageF32::filled(20, 10, 3, 0.4),
            &SaliencyConfig::default(),
        );
        assert!(weights.iter().all(|&w| w == 1.0));
    }

    #[test]
    fn weights_have_unit_mean_and_respect_the_floor() {
        let config = SaliencyConfig {
            floor: 0.2,
            ..SaliencyConfig::default()
        };
        let weights = saliency(&square_rgb(40, 30), &config);
        let mean = weights.iter().map(|&w| f64::from(w)).sum::<f64>() / weights.len() as f64;
        assert!((mean - 1.0).abs() < 1e-4, "mean {mean}");
        assert!(weights.iter().all(|&w| w >= 0.2 - 1e-6));
        assert!(weights.iter().any(|&w| w > 2.0));
    }

    #[test]
    fn edges_outweigh_flat_regions() {
        let (w, h) = (48, 32);
        let weights = saliency(&square_rgb(w, h), &SaliencyConfig::default());
        let at = |x: usize, y: usize| weights[y * w + x];
        // On the square's left edge versus its middle and the far background.
        assert!(at(w / 4, h / 2) > 3.0 * at(w / 2, h / 2));
        assert!(at(w / 4, h / 2) > 3.0 * at(2, 2));
    }

    #[test]
    fn spectral_variance_is_higher_on_texture() {
        let (w, h) = (32, 16);
        let grain = noise(w, h, 1, 0.0, 1.0, 4);
        let luma: Vec<f32> = (0..w * h)
            .map(|i| if i % w < w / 2 { 0.5 } else { grain.data[i] })
            .collect();
        let v = local_spectral_variance(&luma, w, h, 8);
        assert!(
            v[8 * w + 28] > 10.0 * v[8 * w + 3].max(1e-9),
            "{} vs {}",
            v[8 * w + 28],
            v[8 * w + 3]
        );
    }

    #[test]
    fn laplacian_vanishes_on_a_linear_ramp_interior() {
        let (w, h) = (8, 6);
        let luma: Vec<f32> = (0..w * h).map(|i| (i % w) as f32 * 0.1).collect();
        let lap = laplacian_magnitude(&luma, w, h);
        assert!(lap[3 * w + 4] < 1e-6);
        assert!(lap[3 * w] > 0.05, "replicated border breaks linearity");
    }

    #[test]
    fn saliency_is_deterministic() {
        let img = noise(37, 23, 3, 0.0, 1.0, 11);
        assert_eq!(
            saliency(&img, &SaliencyConfig::default()),
            saliency(&img, &SaliencyConfig::default())
        );
    }
}

//! Multi-scale frequency-domain adaptive enhancement (seed equations 1–3): annular
//! sub-band energy shares, gains that favour weak bands, mean illumination kept.

use rayon::prelude::*;
use rustfft::num_complex::Complex32;

use super::fft2::{Fft2, signed_frequency};
use super::image::ImageF32;

/// Parameters of [`enhance`], named as in the seed paper.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnhanceConfig {
    /// `S`: number of annular sub-bands `Ω_s` of equal width in normalised radial
    /// frequency, from DC (0) to the spectrum's corner (1).
    pub subbands: usize,
    /// `λ_base`: the largest gain, given to a band holding no energy; each band's
    /// coefficients are multiplied by `1 + λ_s`.
    pub lambda_base: f32,
    /// `γ`: how fast the gain decays with a band's energy share `E_s`
    /// (`λ_s = λ_base · exp(−E_s / γ)`); smaller values spare strong bands more.
    pub gamma: f32,
}

impl Default for EnhanceConfig {
    fn default() -> Self {
        Self {
            subbands: 4,
            // The seed gives no value. 3 over 0.8 on the quick table's full
            // method: F1@10cm bridge 0.083/0.024/0.136 -> 0.083/0.041/0.142 and
            // tunnel 0.053/0.150/0.279 -> 0.096/0.175/0.293 at 2/3/5 views
            // (8: the tunnel higher still, the bridge at 5 views lower). Not yet
            // confirmed at full size: the 5-view bridge went 0.158 -> 0.154.
            lambda_base: 3.0,
            gamma: 0.25,
        }
    }
}

/// Sub-band of every bin of a `width` × `height` spectrum (row-major), `None` at DC.
/// Normalised radial frequency is `|(u/W, v/H)| / |(½, ½)|`, so bands are annuli.
pub fn subband_map(width: usize, height: usize, subbands: usize) -> Vec<Option<usize>> {
    assert!(subbands > 0, "at least one sub-band");
    let r_max = std::f32::consts::FRAC_1_SQRT_2;
    let mut map = Vec::with_capacity(width * height);
    for v in 0..height {
        let fy = signed_frequency(v, height) / height as f32;
        for u in 0..width {
            let fx = signed_frequency(u, width) / width as f32;
            let r = (fx * fx + fy * fy).sqrt() / r_max;
            let band = ((r * subbands as f32) as usize).min(subbands - 1);
            map.push((u != 0 || v != 0).then_some(band));
        }
    }
    map
}

/// Spectral energy `Σ |F(u,v)|²` of the image's luminance in each sub-band (DC left out).
pub fn subband_energy(img: &ImageF32, subbands: usize) -> Vec<f64> {
    let map = subband_map(img.width, img.height, subbands);
    let spectrum = spectrum_of(&img.luminance(), &Fft2::new(img.width, img.height));
    band_energy(&spectrum, &map, subbands)
}

/// Gains `λ_s = λ_base · exp(−E_s / γ)` (equation 3) from energy shares `E_s`.
pub fn subband_gains(energy_shares: &[f64], config: &EnhanceConfig) -> Vec<f32> {
    let gamma = f64::from(config.gamma.max(f32::MIN_POSITIVE));
    let base = f64::from(config.lambda_base);
    energy_shares
        .iter()
        .map(|&e| (base * (-e / gamma).exp()) as f32)
        .collect()
}

/// Enhances `img` (equations 1–3) and returns an image of the same shape.
///
/// The energy shares `E_s` (equation 2) are taken over the AC energy of the
/// luminance, since DC is illumination and would otherwise swamp every band; DC
/// itself is never boosted. Gains come from the luminance spectrum and the same
/// per-band boost is applied to every channel, so colour balance is kept. Each
/// channel's mean is restored exactly after clamping to `[0, 1]` (see
/// [`clamp_keeping_mean`]). A constant image comes back unchanged.
pub fn enhance(img: &ImageF32, config: &EnhanceConfig) -> ImageF32 {
    if img.pixel_count() == 0 || img.channels == 0 {
        return img.clone();
    }
    let fft = Fft2::new(img.width, img.height);
    let map = subband_map(img.width, img.height, config.subbands);
    let energy = band_energy(&spectrum_of(&img.luminance(), &fft), &map, config.subbands);
    let total: f64 = energy.iter().sum();
    if total <= 0.0 {
        return img.clone();
    }
    let shares: Vec<f64> = energy.iter().map(|e| e / total).collect();
    let gains = subband_gains(&shares, config);
    let boost: Vec<f32> = map
        .iter()
        .map(|b| b.map_or(1.0, |s| 1.0 + gains[s]))
        .collect();

    let channels: Vec<Vec<f32>> = (0..img.channels)
        .into_par_iter()
        .map(|c| {
            let input = img.channel(c);
            let mut spectrum = spectrum_of(&input, &fft);
            spectrum.iter_mut().zip(&boost).for_each(|(f, &g)| *f *= g);
            let mut scratch = Vec::new();
            fft.inverse(&mut spectrum, &mut scratch);
            let boosted: Vec<f32> = spectrum.iter().map(|z| z.re).collect();
            let mean = input.iter().map(|&v| f64::from(v)).sum::<f64>() / input.len() as f64;
            clamp_keeping_mean(&boosted, mean)
        })
        .collect();
    let mut out = img.clone();
    for (c, values) in channels.iter().enumerate() {
        out.set_channel(c, values);
    }
    out
}

/// Clamps `values` to `[0, 1]` after adding the one offset that makes their mean
/// `target` (found by bisection: the clamped mean grows monotonically with the offset).
pub fn clamp_keeping_mean(values: &[f32], target: f64) -> Vec<f32> {
    let current = values.iter().map(|&v| f64::from(v)).sum::<f64>() / values.len().max(1) as f64;
    // Nothing to clamp and the mean already right (DC is never boosted): skip the search.
    if values.iter().all(|v| (0.0..=1.0).contains(v)) && (current - target).abs() < 1e-6 {
        return values.to_vec();
    }
    let clamped_mean = |offset: f64| {
        values
            .iter()
            .map(|&v| (f64::from(v) + offset).clamp(0.0, 1.0))
            .sum::<f64>()
            / values.len().max(1) as f64
    };
    let (min, max) = values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v.into()), hi.max(v.into()))
        });
    let (mut lo, mut hi) = (-max, 1.0 - min);
    for _ in 0..48 {
        let mid = 0.5 * (lo + hi);
        if clamped_mean(mid) < target {
            lo = mid
        } else {
            hi = mid
        }
    }
    let offset = 0.5 * (lo + hi);
    values
        .iter()
        .map(|&v| (f64::from(v) + offset).clamp(0.0, 1.0) as f32)
        .collect()
}

/// Forward spectrum of a real plane.
fn spectrum_of(plane: &[f32], fft: &Fft2) -> Vec<Complex32> {
    let mut buf: Vec<Complex32> = plane.iter().map(|&v| Complex32::new(v, 0.0)).collect();
    fft.forward(&mut buf, &mut Vec::new());
    buf
}

fn band_energy(spectrum: &[Complex32], map: &[Option<usize>], subbands: usize) -> Vec<f64> {
    let mut energy = vec![0.0; subbands];
    for (f, band) in spectrum.iter().zip(map) {
        if let Some(s) = band {
            energy[*s] += f64::from(f.norm_sqr());
        }
    }
    energy
}

#[cfg(test)]
#[path = "enhance_tests.rs"]
mod tests;

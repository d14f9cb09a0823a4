//! The frequency branch (seed equation 9): a patch-wise FFT (16×16 at stride 8 by
//! default) whose magnitude is standardised, phase kept, and the inverse patches
//! overlap-added into an illumination-robust image.

use rayon::prelude::*;
use rustfft::num_complex::Complex32;

use super::spatial::Plane;
use crate::freq::fft2::Fft2;

/// Keeps eq. 9's division finite on a flat patch; in the units of a 0–1 image's
/// spectrum (a 16×16 patch of contrast 0.1 has AC magnitudes near 1).
pub const SPECTRUM_EPSILON: f32 = 1e-5;

/// `A_norm = (A − μ_A) / (σ_A + ε)` over the AC bins of one patch spectrum, in place,
/// phase kept. The DC bin is the patch's mean illumination: it is left out of μ
/// and σ and set to zero, so a global gain and offset leave every bin unchanged.
/// A standardised magnitude below zero is clipped to zero: a magnitude cannot be
/// negative, and the bins below the patch's mean magnitude are its noise floor.
/// Keeping them signed (a phase flip) localized the low-light test image with the
/// frequency branch to 23 mm instead of 3 mm.
pub fn standardise_magnitude(spectrum: &mut [Complex32]) {
    if spectrum.len() < 2 {
        spectrum.iter_mut().for_each(|c| *c = Complex32::default());
        return;
    }
    let ac = &spectrum[1..];
    let n = ac.len() as f64;
    let mean = ac.iter().map(|c| f64::from(c.norm())).sum::<f64>() / n;
    let var = ac
        .iter()
        .map(|c| (f64::from(c.norm()) - mean).powi(2))
        .sum::<f64>()
        / n;
    let (mean, std) = (mean as f32, var.sqrt() as f32);
    spectrum[0] = Complex32::default();
    for c in &mut spectrum[1..] {
        let magnitude = c.norm();
        let standardised = ((magnitude - mean) / (std + SPECTRUM_EPSILON)).max(0.0);
        *c = if magnitude > 0.0 {
            *c * (standardised / magnitude)
        } else {
            Complex32::default()
        };
    }
}

/// The illumination-robust image of `plane`: every `patch`² window at `stride`
/// (starting half outside the plane, so every pixel is covered with full weight;
/// reads outside mirror the border) is windowed by a sine window, standardised by
/// [`standardise_magnitude`], inverted, windowed again and overlap-added, and the
/// sum divided by the summed product of the two windows. The analysis and
/// synthesis windows are both `sin(π n / N)`: their product, the Hann window,
/// sums to one at stride N/2, so the patch grid leaves no pattern of its own
/// (a Hann window on both sides does, and it then dominates the correlation).
pub fn illumination_robust(plane: &Plane, patch: usize, stride: usize) -> Plane {
    let (w, h) = (plane.width, plane.height);
    let fft = Fft2::new(patch, patch);
    let window = sine_window(patch);
    let origins = |len: usize| -> Vec<isize> {
        let first = stride as isize - patch as isize;
        (0..)
            .map(|k| first + (k * stride) as isize)
            .take_while(|&o| o < len as isize)
            .collect()
    };
    let (xs, ys) = (origins(w), origins(h));
    // Each row of patches is transformed in parallel; the overlap-add stays serial
    // in a fixed order, so the result does not depend on the thread count.
    let rows: Vec<Vec<Vec<f32>>> = ys
        .par_iter()
        .map(|&y0| {
            let mut scratch = Vec::new();
            xs.iter()
                .map(|&x0| {
                    let values: Vec<f32> = (0..patch * patch)
                        .map(|k| {
                            mirrored(plane, x0 + (k % patch) as isize, y0 + (k / patch) as isize)
                        })
                        .collect();
                    // The window-weighted mean is removed first: left in, the window's own
                    // spectrum times the mean leaks around DC, and standardising that
                    // leaves a spike at every patch centre, a grid that matches itself.
                    let weight = |k: usize| window[k % patch] * window[k / patch];
                    let total: f32 = (0..patch * patch).map(weight).sum();
                    let mean = values
                        .iter()
                        .enumerate()
                        .map(|(k, v)| v * weight(k))
                        .sum::<f32>()
                        / total.max(1e-12);
                    let mut buf: Vec<Complex32> = values
                        .iter()
                        .enumerate()
                        .map(|(k, v)| Complex32::new((v - mean) * weight(k), 0.0))
                        .collect();
                    fft.forward(&mut buf, &mut scratch);
                    standardise_magnitude(&mut buf);
                    fft.inverse(&mut buf, &mut scratch);
                    buf.iter().map(|c| c.re).collect()
                })
                .collect()
        })
        .collect();
    let mut sum = vec![0.0f32; w * h];
    let mut weight = vec![0.0f32; w * h];
    for (&y0, row) in ys.iter().zip(&rows) {
        for (&x0, values) in xs.iter().zip(row) {
            for (k, &v) in values.iter().enumerate() {
                let (x, y) = (x0 + (k % patch) as isize, y0 + (k / patch) as isize);
                if x < 0 || y < 0 || x >= w as isize || y >= h as isize {
                    continue;
                }
                let wk = window[k % patch] * window[k / patch];
                let i = y as usize * w + x as usize;
                sum[i] += v * wk;
                weight[i] += wk * wk;
            }
        }
    }
    let data = sum
        .iter()
        .zip(&weight)
        .map(|(&s, &wt)| if wt > 1e-6 { s / wt } else { 0.0 })
        .collect();
    Plane {
        width: w,
        height: h,
        data,
    }
}

/// The periodic sine window `sin(π n / N)`, the square root of the Hann window.
fn sine_window(n: usize) -> Vec<f32> {
    (0..n)
        .map(|k| (std::f32::consts::PI * k as f32 / n as f32).sin())
        .collect()
}

/// The value at `(x, y)` with coordinates outside the plane mirrored into it.
fn mirrored(plane: &Plane, x: isize, y: isize) -> f32 {
    let fold = |c: isize, len: usize| -> isize {
        let len = len as isize;
        let period = 2 * len;
        let c = c.rem_euclid(period);
        if c < len { c } else { period - c - 1 }
    };
    plane.at(fold(x, plane.width), fold(y, plane.height))
}

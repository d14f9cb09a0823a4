//! Planned 2-D complex FFTs over row-major buffers (row transforms, a transpose,
//! column transforms), shared by enhancement and saliency.

use std::fmt;
use std::sync::Arc;

use rustfft::num_complex::Complex32;
use rustfft::{Fft, FftPlanner};

/// Forward and inverse plans for `width` × `height` transforms.
pub(crate) struct Fft2 {
    width: usize,
    height: usize,
    row_forward: Arc<dyn Fft<f32>>,
    col_forward: Arc<dyn Fft<f32>>,
    row_inverse: Arc<dyn Fft<f32>>,
    col_inverse: Arc<dyn Fft<f32>>,
}

impl fmt::Debug for Fft2 {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Fft2")
            .field("width", &self.width)
            .field("height", &self.height)
            .finish()
    }
}

impl Fft2 {
    pub(crate) fn new(width: usize, height: usize) -> Self {
        assert!(width > 0 && height > 0, "empty FFT size {width}x{height}");
        let mut planner = FftPlanner::new();
        Self {
            width,
            height,
            row_forward: planner.plan_fft_forward(width),
            col_forward: planner.plan_fft_forward(height),
            row_inverse: planner.plan_fft_inverse(width),
            col_inverse: planner.plan_fft_inverse(height),
        }
    }

    /// In-place unnormalised forward transform; `scratch` is resized as needed.
    pub(crate) fn forward(&self, data: &mut [Complex32], scratch: &mut Vec<Complex32>) {
        self.run(data, scratch, false);
    }

    /// In-place inverse transform, normalised by `1 / (width * height)` so that
    /// `inverse(forward(x)) == x`.
    pub(crate) fn inverse(&self, data: &mut [Complex32], scratch: &mut Vec<Complex32>) {
        self.run(data, scratch, true);
        let scale = 1.0 / (self.width * self.height) as f32;
        data.iter_mut().for_each(|v| *v *= scale);
    }

    fn run(&self, data: &mut [Complex32], scratch: &mut Vec<Complex32>, inverse: bool) {
        let (w, h) = (self.width, self.height);
        assert_eq!(data.len(), w * h, "FFT buffer length");
        let (row, col) = if inverse {
            (&self.row_inverse, &self.col_inverse)
        } else {
            (&self.row_forward, &self.col_forward)
        };
        // rustfft transforms every `len`-sized chunk of the buffer in one call.
        row.process(data);
        scratch.resize(w * h, Complex32::default());
        transpose(data, scratch, w, h);
        col.process(scratch);
        transpose(scratch, data, h, w);
    }
}

/// Writes the `h` × `w` row-major `src` transposed into `dst` (`w` × `h`).
fn transpose(src: &[Complex32], dst: &mut [Complex32], w: usize, h: usize) {
    for y in 0..h {
        for x in 0..w {
            dst[x * h + y] = src[y * w + x];
        }
    }
}

/// Signed frequency index of bin `k` of an `n`-point transform, in `[-n/2, n/2)`.
pub(crate) fn signed_frequency(k: usize, n: usize) -> f32 {
    if k < n.div_ceil(2) {
        k as f32
    } else {
        k as f32 - n as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forward_then_inverse_round_trips_and_dc_is_the_sum() {
        let (w, h) = (6, 5);
        let input: Vec<Complex32> = (0..w * h)
            .map(|i| Complex32::new(((i * 7) % 11) as f32 / 11.0, 0.0))
            .collect();
        let fft = Fft2::new(w, h);
        let mut buf = input.clone();
        let mut scratch = Vec::new();
        fft.forward(&mut buf, &mut scratch);
        let sum: f32 = input.iter().map(|c| c.re).sum();
        assert!((buf[0].re - sum).abs() < 1e-4);
        fft.inverse(&mut buf, &mut scratch);
        for (a, b) in buf.iter().zip(&input) {
            assert!((a - b).norm() < 1e-5);
        }
    }

    #[test]
    fn signed_frequency_wraps_the_upper_half() {
        assert_eq!(signed_frequency(0, 8), 0.0);
        assert_eq!(signed_frequency(3, 8), 3.0);
        assert_eq!(signed_frequency(4, 8), -4.0);
        assert_eq!(signed_frequency(2, 5), 2.0);
        assert_eq!(signed_frequency(3, 5), -2.0);
    }
}

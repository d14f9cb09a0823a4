//! Peak signal-to-noise ratio of a rendered image against a photograph.

use crate::freq::ImageF32;

/// `10 · log10(1 / MSE)` over every channel of every pixel of two images in
/// `[0, 1]`; infinite for identical (or empty) images. Panics on a shape mismatch.
pub fn psnr(a: &ImageF32, b: &ImageF32) -> f64 {
    psnr_masked(a, b, &vec![true; a.pixel_count()]).unwrap_or(f64::INFINITY)
}

/// PSNR over the pixels where `mask` is true; `None` when it selects none.
pub fn psnr_masked(a: &ImageF32, b: &ImageF32, mask: &[bool]) -> Option<f64> {
    assert_eq!(
        (a.width, a.height, a.channels),
        (b.width, b.height, b.channels),
        "image shapes differ"
    );
    assert_eq!(mask.len(), a.pixel_count(), "mask length");
    let channels = a.channels.max(1);
    let (mut sum, mut count) = (0.0f64, 0usize);
    for ((pa, pb), _) in a
        .data
        .chunks_exact(channels)
        .zip(b.data.chunks_exact(channels))
        .zip(mask)
        .filter(|(_, valid)| **valid)
    {
        sum += pa
            .iter()
            .zip(pb)
            .map(|(&x, &y)| f64::from(x - y).powi(2))
            .sum::<f64>();
        count += channels;
    }
    (count > 0).then(|| -10.0 * (sum / count as f64).log10())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_uniform_error_of_a_tenth_is_twenty_decibels() {
        let a = ImageF32::filled(10, 8, 3, 0.5);
        let b = ImageF32::filled(10, 8, 3, 0.6);
        assert!((psnr(&a, &b) - 20.0).abs() < 1e-4);
    }

    #[test]
    fn identical_images_are_infinite_and_masked_errors_are_ignored() {
        let a = ImageF32::filled(4, 4, 1, 0.2);
        assert_eq!(psnr(&a, &a), f64::INFINITY);
        let mut b = a.clone();
        b.data[0] = 1.0;
        let mut mask = vec![true; 16];
        mask[0] = false;
        assert_eq!(psnr_masked(&a, &b, &mask), Some(f64::INFINITY));
        assert!(psnr(&a, &b).is_finite());
        assert_eq!(psnr_masked(&a, &b, &[false; 16]), None);
    }
}

//! Tests of the frequency-domain enhancement.

use super::*;
use crate::freq::test_images::{low_contrast_texture, noise, square_rgb};

#[test]
fn constant_image_comes_back_unchanged() {
    let img = ImageF32::filled(17, 12, 3, 0.37);
    assert_eq!(enhance(&img, &EnhanceConfig::default()), img);
}

#[test]
fn mean_of_every_channel_is_preserved_even_when_clamping() {
    let img = noise(40, 30, 3, 0.0, 1.0, 7);
    let out = enhance(
        &img,
        &EnhanceConfig {
            lambda_base: 3.0,
            ..EnhanceConfig::default()
        },
    );
    assert!(
        out.data.iter().any(|&v| v == 0.0 || v == 1.0),
        "the boost should clip some pixels"
    );
    for c in 0..3 {
        assert!(
            (out.channel_mean(c) - img.channel_mean(c)).abs() < 1e-4,
            "channel {c}"
        );
    }
    assert!(out.data.iter().all(|v| (0.0..=1.0).contains(v)));
}

#[test]
fn low_contrast_texture_gains_high_frequency_energy() {
    let img = low_contrast_texture(64, 48, 3);
    let config = EnhanceConfig::default();
    let before = subband_energy(&img, config.subbands);
    let after = subband_energy(&enhance(&img, &config), config.subbands);
    let top = config.subbands - 1;
    assert!(
        after[top] > 1.5 * before[top],
        "top band {} -> {}",
        before[top],
        after[top]
    );
    // The weak bands gain more, relatively, than the dominant one.
    let ratio = |s: usize| after[s] / before[s];
    let dominant = (0..config.subbands)
        .max_by(|&a, &b| before[a].total_cmp(&before[b]))
        .unwrap();
    assert!(ratio(top) > ratio(dominant));
}

#[test]
fn gains_fall_as_energy_share_grows() {
    let config = EnhanceConfig::default();
    let gains = subband_gains(&[0.0, 0.1, 0.5, 1.0], &config);
    assert!((gains[0] - config.lambda_base).abs() < 1e-6);
    assert!(gains.windows(2).all(|w| w[0] > w[1]));
}

#[test]
fn subband_map_excludes_dc_and_uses_every_band() {
    let map = subband_map(16, 12, 4);
    assert_eq!(map[0], None);
    for s in 0..4 {
        assert!(map.contains(&Some(s)), "band {s} empty");
    }
    // The highest frequency bin (the spectrum's corner) is in the last band.
    assert_eq!(map[6 * 16 + 8], Some(3));
}

#[test]
fn enhancement_is_deterministic_and_keeps_shape() {
    let img = square_rgb(33, 21);
    let a = enhance(&img, &EnhanceConfig::default());
    let b = enhance(&img, &EnhanceConfig::default());
    assert_eq!(a, b);
    assert_eq!((a.width, a.height, a.channels), (33, 21, 3));
    assert_ne!(a, img);
}

#[test]
fn clamp_keeping_mean_hits_the_target() {
    let values = [-0.5, 0.2, 0.9, 1.4];
    let out = clamp_keeping_mean(&values, 0.5);
    let mean = out.iter().map(|&v| f64::from(v)).sum::<f64>() / 4.0;
    assert!((mean - 0.5).abs() < 1e-6);
    assert!(out.windows(2).all(|w| w[0] <= w[1]));
}
